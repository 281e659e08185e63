"""The hardware arm's ticks and fault reactions through the real SDK on a pty.

Every injected fault must get its reaction within two ticks, and no tick may send a torque made
from stale state (or a NaN): a failed tick sends zero current.
"""


import numpy as np
import pytest
from conftest import LATENCY_MS, POSE, quiet, settle

from retouch_console.backend.dynamixel import conversions as cv
from retouch_console.backend.plants import hardware_arm
from retouch_console.backend.plants.hardware_arm import HardwareArm
from retouch_console.errors import HardwareError

TORQUE = np.array([0.2, -0.9, 0.05, 0.3, -0.02, 0.04, 0.01, -0.03])  # N·m


def tick(arm, torque=TORQUE):
    reading = arm.read()
    arm.apply(torque)
    return reading


def test_one_tick_is_one_read_and_one_write_transaction(running, registers, emulator, bus):
    for _ in range(10):
        tick(running)
    assert running.driver.retries_used == 0
    assert registers.counts() == {"fast_sync_read": 10, "sync_write": 10}
    assert np.array_equal(registers.goal_current(), cv.torque_to_goal_units(TORQUE, bus))


def test_status_poll_adds_one_read_every_n_ticks(running, registers, emulator, bus):
    poll = bus.status_poll_ticks
    left = poll - running.driver.ticks % poll
    for _ in range(left):
        tick(running)
    assert registers.counts() == {"fast_sync_read": left + 1, "sync_write": left}


def test_reading_is_the_servo_state_in_si_units(running, registers, emulator, bus):
    reading = running.read()
    servo = emulator.ordered
    ticks = np.array([s.get("present_position", signed=True) for s in servo])
    current = np.array([s.get("present_current", signed=True) for s in servo])
    velocity = np.array([s.get("present_velocity", signed=True) for s in servo])
    assert np.array_equal(reading.angle, cv.ticks_to_angle(ticks, bus))
    assert np.array_equal(reading.motor_torque, cv.units_to_torque(current, bus))
    assert np.array_equal(reading.velocity, cv.units_to_velocity(velocity, bus))


@pytest.mark.parametrize(
    "fault",
    [{"drop_replies": 1}, {"corrupt_replies": 1}, {"corrupt_replies": 1, "corrupt_slot": 3}],
    ids=["dropped", "corrupt-crc", "corrupt-servo-crc"],
)
def test_one_bad_reply_is_retried_inside_the_tick(running, registers, emulator, bus, fault):
    emulator.inject(**fault)
    tick(running)
    assert registers.counts() == {"fast_sync_read": 2, "sync_write": 1}
    assert running.driver.failed_ticks == 0
    assert np.array_equal(registers.goal_current(), cv.torque_to_goal_units(TORQUE, bus))


def test_a_failed_tick_sends_zero_current_and_no_stale_state(running, registers, emulator):
    before = tick(running)
    emulator.inject(drop_replies=2)  # the read and its retry
    reading = tick(running)
    assert reading is before  # the last good reading, repeated for the observers ...
    assert np.array_equal(registers.goal_current(), np.zeros(8))  # ... but never made torque
    assert all(np.isfinite(a).all() for a in (reading.angle, reading.velocity, reading.motor_torque))
    fresh = tick(running)  # the bus is back: normal ticks again
    assert fresh is not before and running.driver.failed_ticks == 0
    assert registers.goal_current().any()


def test_apply_without_a_fresh_read_sends_zero(running, registers, emulator):
    tick(running)
    running.apply(TORQUE)  # no read in between: that torque would come from old state
    assert np.array_equal(registers.goal_current(), np.zeros(8))


def _stops_within_two_ticks(arm, registers, match):
    tick(arm)
    assert np.array_equal(registers.goal_current(), np.zeros(8))
    with pytest.raises(HardwareError, match=match):
        tick(arm)
    assert arm.driver.state == "stopped"


def test_bus_gone_stops_in_two_ticks(running, registers, emulator):
    emulator.inject(drop_replies=-1)
    _stops_within_two_ticks(
        running, registers, "follower: safe stop, torque off: no servo answered for 2 ticks"
    )
    emulator.clear_faults()
    assert not any(registers.torque())


def test_corrupt_replies_stop_in_two_ticks(running, registers, emulator):
    emulator.inject(corrupt_replies=-1)
    _stops_within_two_ticks(running, registers, "sent bad replies")
    assert not any(registers.torque())


def test_slow_replies_beyond_the_allowance_stop_in_two_ticks(running, registers, emulator):
    emulator.inject(slow_delay=3 * LATENCY_MS / 1e3, slow_replies=-1)
    _stops_within_two_ticks(running, registers, "for 2 ticks in a row")


def test_slow_replies_within_the_allowance_are_fine(running, registers, emulator):
    emulator.inject(slow_delay=0.005, slow_replies=-1)
    for _ in range(3):
        tick(running)
    assert running.driver.failed_ticks == 0 and running.driver.state == "current"


def test_silent_servo_is_named_and_the_watchdog_stops_it(running, registers, emulator, bus):
    emulator.inject(silent={5})
    tick(running)
    hearing = np.arange(8) != 3
    assert np.array_equal(registers.goal_current()[hearing], np.zeros(7))
    with pytest.raises(HardwareError, match=r"servo ID 5 \(elbow\) stopped answering"):
        tick(running)
    torque = registers.torque()
    assert torque[3] and not any(torque[:3] + torque[4:])  # it cannot hear the torque-off ...
    with emulator.lock:  # it last heard the host 1.5 watchdog periods ago (no waiting for it)
        emulator.servos[5].last_heard -= 1.5 * bus.bus_watchdog_ms / 1e3
    emulator.advance(bus.period)
    assert emulator.servos[5].watchdog_tripped  # ... so its bus watchdog stops it
    assert emulator.physics.torque[3] == 0.0


def test_a_pulled_adapter_is_a_hardware_error_naming_the_arm_and_port(running, emulator, pty):
    pty.unplug()  # the line's far end closes: the host's port fails (EIO), as a pulled U2D2
    with pytest.raises(HardwareError, match=rf"follower: the port {pty.port} failed .*unplugged"):
        tick(running)
    assert running.fault and not running.driver.link.is_open  # closed: nothing more is sent on it
    assert running.read().angle is not None  # the arm repeats its last reading
    running.apply(TORQUE)  # and sends nothing
    running.torque_off()
    running.close()  # neither raises: the port is gone, the servos' bus watchdog stops them


@pytest.mark.parametrize("bits, text", [(0x20, "overload"), (0x01, "input voltage")])
def test_hardware_error_stops_at_once_with_the_servo_and_error_named(
    running, registers, emulator, bits, text
):
    emulator.hardware_error(7, bits)
    with pytest.raises(
        HardwareError, match=rf"servo ID 7 \(wrist_tilt\) reports a hardware error \({text}\)"
    ):
        tick(running)
    assert not any(registers.torque())
    with pytest.raises(HardwareError, match="stopped"):
        running.driver.read_tick()
    assert running.read().angle is not None and running.fault  # the arm repeats its last reading


def test_joint_beyond_its_tick_limits_stops(running, registers, emulator):
    with emulator.lock:
        beyond = POSE.copy()
        beyond[3] = 0.2  # elbow limit is 0 rad (+2° margin)
        emulator.physics.arm.set_angles(beyond)
        emulator.physics.publish(emulator.ordered)
    with pytest.raises(HardwareError, match=r"servo ID 5 \(elbow\) at tick .* beyond its limits"):
        running.read()
    assert not any(registers.torque())


def test_non_finite_torque_stops(running, registers, emulator):
    running.read()
    bad = TORQUE.copy()
    bad[2] = np.nan
    with pytest.raises(HardwareError, match="non-finite torque"):
        running.apply(bad)
    assert not any(registers.torque())


def test_torque_off_then_resume_holds_first(running, registers, emulator, bus):
    running.torque_off()
    assert not any(registers.torque())
    tick(running)  # torque off is sticky: nothing is sent until resume
    assert not any(registers.torque())
    running.resume()
    tick(running)  # holds the arm where it is, no torque from the controller yet
    assert all(s.mode == bus.operating_mode["position"] and s.torque_on for s in emulator.ordered)
    tick(running)
    assert running.driver.state == "current"


def test_torque_off_on_close_exception_interrupt_and_exit(config, emulator, pty):
    arms = []

    def torque():
        settle(pty, *arms)
        return [s.torque_on for s in emulator.ordered]

    arm = HardwareArm(config, pty.port, latency_timer_ms=LATENCY_MS)
    arms.append(arm)
    tick(arm)
    arm.close()
    assert not any(torque())
    for error in (RuntimeError, KeyboardInterrupt):
        with pytest.raises(error):
            with HardwareArm(config, pty.port, latency_timer_ms=LATENCY_MS) as arm:
                arms.append(arm)
                tick(arm)
                assert all(torque())
                arm.driver.link.port.is_using = True  # as if Ctrl-C hit inside the SDK
                raise error
        assert not any(torque())
    arm = HardwareArm(config, pty.port, latency_timer_ms=LATENCY_MS)
    arms.append(arm)
    tick(arm)
    hardware_arm._torque_off_at_exit()  # what interpreter exit runs for arms left open
    assert not any(torque())


def test_units_on_ports_open_together_or_not_at_all(config, emulator, pty):
    import argparse

    from retouch_console.commands.hw import add_unit_ports, unit_ports

    parser = argparse.ArgumentParser()
    add_unit_ports(parser)
    ports = unit_ports(parser.parse_args(["--follower", pty.port]))
    assert ports == {"leader": None, "follower": pty.port, "editor": None}
    units = hardware_arm.open_hardware_units(config, ports, latency_timer_ms=LATENCY_MS)
    assert list(units) == ["follower"] and units["follower"].name == "follower"
    units["follower"].close()
    with pytest.raises(HardwareError, match="cannot open /nonexistent/tty"):
        hardware_arm.open_hardware_units(
            config, {"follower": pty.port, "editor": "/nonexistent/tty"}, latency_timer_ms=LATENCY_MS
        )
    quiet(pty)
    assert not any(s.torque_on for s in emulator.ordered)  # the follower opened first was closed again
