"""Start-up through the real SDK: checks, their fix messages, holding, entering current mode."""

import numpy as np
import pytest
from conftest import LATENCY_MS, POSE, make_emulator
from dynamixel_sdk import port_handler

from retouch_console.backend.dynamixel.driver import ServoArm
from retouch_console.backend.emulator.pty_bus import PtyBus
from retouch_console.backend.plants.hardware_arm import HardwareArm
from retouch_console.cli import main
from retouch_console.errors import HardwareError


def arm_on(config, pty, **kwargs):
    return ServoArm(config, pty.port, name="follower", latency_timer_ms=LATENCY_MS, **kwargs)


def test_startup_pings_every_id_reads_the_registers_and_holds(config, bus, emulator, pty):
    arm = arm_on(config, pty)
    report = arm.start()
    try:
        assert report.ok and report.fast_sync_read
        assert [s.model_number for s in report.servos] == [s.model_number for s in bus.servos]
        assert [s.firmware for s in report.servos] == [bus.emulator.firmware_version] * bus.n
        pings = [target for name, target, _ in emulator.log if name == "ping"]
        assert pings == bus.ids
        assert emulator.log[0][0] == "ping"
        assert {s.voltage for s in report.servos} == {bus.emulator.input_voltage}
        # holding: Position mode, torque on, goal = where the arm is
        assert all(s.torque_on and s.mode == bus.operating_mode["position"] for s in emulator.ordered)
        assert arm.state == "holding"
    finally:
        arm.close()


def test_holding_and_entering_current_mode_do_not_drop_the_arm(config, bus, emulator, pty):
    with HardwareArm(config, pty.port, latency_timer_ms=LATENCY_MS) as arm:
        emulator.advance(0.3)  # the host is busy elsewhere: the servos hold the arm up
        np.testing.assert_allclose(emulator.physics.arm.angle, POSE, atol=0.01)
        emulator.reset_counts()
        reading = arm.read()
        arm.apply(reading.motor_torque)  # the controller takes over with the holding torque
        engage = [(name, address) for name, _, address in emulator.log if name == "sync_write"]
        reg = bus.reg
        # Goal Current first (while still holding), then torque off -> mode -> watchdog -> torque on
        assert [a for _, a in engage[:5]] == [
            reg("goal_current").address,
            reg("torque_enable").address,
            reg("operating_mode").address,
            reg("bus_watchdog").address,
            reg("torque_enable").address,
        ]
        assert all(s.mode == bus.operating_mode["current"] and s.torque_on for s in emulator.ordered)
        assert all(s.get("bus_watchdog") == bus.bus_watchdog_units for s in emulator.ordered)
        for _ in range(10):
            reading = arm.read()
            arm.apply(reading.motor_torque)
        np.testing.assert_allclose(emulator.physics.arm.angle, POSE, atol=0.01)


def test_model_mismatch_is_refused_with_the_servo_named(config, bus):
    emulator = make_emulator(config)
    emulator.ordered[1].set_present("model_number", bus.servos[0].model_number)
    with (
        PtyBus(emulator) as pty,
        pytest.raises(HardwareError, match=r"servo ID 3 \(shoulder_tilt\) is model number"),
    ):
        arm_on(config, pty).start()
    assert not any(s.torque_on for s in emulator.ordered)


def test_missing_servo_is_named(config, emulator, pty):
    emulator.inject(silent={6})
    with pytest.raises(HardwareError, match=r"servo ID 6 \(lower_arm_twist\) does not answer"):
        arm_on(config, pty).start()


def test_return_delay_time_is_checked_and_fixed(config, bus, emulator, pty):
    emulator.ordered[4].set_present("return_delay_time", 250)
    arm = arm_on(config, pty)
    report = arm.check()
    assert len(report.problems) == 1 and "Return Delay Time 250 (500 µs" in report.problems[0]
    assert "--fix" in report.problems[0]
    assert arm.fix_registers() == ["servo ID 6 (lower_arm_twist): return delay time 250 -> 0"]
    assert arm.check().ok
    arm.close()


def test_latency_timer_from_sysfs_sets_the_sdk_and_a_slow_one_is_refused(config, emulator, pty, tmp_path):
    folder = tmp_path / pty.port.rsplit("/", 1)[1]
    folder.mkdir()
    (folder / "latency_timer").write_text("1\n")
    arm = ServoArm(config, pty.port, sysfs_root=tmp_path)
    arm._open()
    assert port_handler.LATENCY_TIMER == 1 and arm.link.latency_timer_ms == 1
    arm.close()
    (folder / "latency_timer").write_text("16\n")
    report = arm_on(config, pty, sysfs_root=tmp_path).check()
    assert report.latency_timer_ms == 16
    assert "latency timer is 16 ms, the 500 Hz loop needs 1 ms" in report.problems[0]
    assert "udev" in report.problems[0] and "latency_timer" in report.problems[0]


def test_old_firmware_uses_plain_sync_read(config, bus, emulator, pty):
    for servo in emulator.ordered:
        servo.set_present("firmware_version", bus.fast_sync_read_firmware - 1)
    with HardwareArm(config, pty.port, latency_timer_ms=LATENCY_MS) as arm:
        assert not arm.driver.fast
        assert "plain Sync Read" in " ".join(arm.report.notes)
        emulator.reset_counts()
        arm.apply(arm.read().motor_torque)
        arm.apply(arm.read().motor_torque)
        assert emulator.counts["sync_read"] >= 2 and emulator.counts["fast_sync_read"] == 0


def test_hw_check_prints_the_bus(config, emulator, pty, capsys):
    assert main(["hw", "check", "--port", pty.port, "--cycles", "5", "--latency-ms", str(LATENCY_MS)]) == 0
    out = capsys.readouterr().out
    assert "XM540-W270" in out and "Fast Sync Read" in out
    assert "5 read+write cycles: median" in out and "wire time 0.600 ms" in out
    assert out.strip().endswith(f"hw check: ok (8 of 8 servos answer on {pty.port})")
    assert not any(s.torque_on for s in emulator.ordered)  # check changes nothing


@pytest.mark.slow
def test_hw_emulate_serves_a_port_users_can_check(capsys):
    import subprocess
    import sys

    process = subprocess.Popen(
        [sys.executable, "-m", "retouch_console.cli", "hw", "emulate", "--print-port"],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        port = process.stdout.readline().strip()
        assert port.startswith("/dev/")
        assert main(["hw", "check", "--port", port, "--cycles", "3", "--latency-ms", str(LATENCY_MS)]) == 0
        assert "hw check: ok (8 of 8 servos answer" in capsys.readouterr().out
    finally:
        process.terminate()
        process.wait(timeout=10)
