"""Every injected fault trips the safety monitor with the right reason, then a safe stop."""

import math
from dataclasses import replace

import numpy as np
import pytest
from runtime_helpers import make_engine, run, start_take

from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.safety import OFF, OK, STOPPING, SafetyMonitor, check_start_poses
from retouch_console.errors import RefusedError


def nan_reading(arm):
    original = arm.read

    def read():
        reading = original()
        angle = reading.angle.copy()
        angle[2] = np.nan
        return UnitReading(angle=angle)

    arm.read = read


def beyond_limit(engine, config):
    q = engine.arms["follower"].angle
    q[3] = config.upper[3] + config.safety.joint_limit_margin + math.radians(3)
    engine.arms["follower"].set_angles(q)


def too_fast(engine, config):
    def spin(arm):  # something drags the joint round at three times the limit
        arm.data.qvel[arm.dof_adr[0]] = 3 * config.safety.velocity_limit

    engine.arms["follower"].add_hook(spin)


def strong_torque(engine, config):
    tracker = engine.trackers["follower"]
    control = tracker.control

    def strong(reading, angle, velocity):
        step = control(reading, angle, velocity)
        torque = step.torque_ref["follower"].copy()
        torque[1] = 2 * config.torque_limit[1]
        return replace(step, torque_ref={"follower": torque})

    tracker.control = strong


FAULTS = {
    "nan": (lambda e, cfg: nan_reading(e.arms["follower"]), "non-finite"),
    "joint limit": (beyond_limit, "beyond its joint limit"),
    "velocity": (too_fast, "over the limit of"),
    "torque": (strong_torque, "N·m at shoulder_tilt is over the limit"),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_injected_fault_trips_with_its_reason(fault, config, params, store):
    engine = make_engine(config, params, store, units=("follower",))
    run(engine, 0.02)
    inject, reason = FAULTS[fault]
    inject(engine, config)
    run(engine, 0.1)
    assert engine.safety.state in (STOPPING, OFF)
    assert reason in engine.safety.reason
    assert "follower" in engine.safety.reason and engine.message.startswith("safe stop")


def test_overrun_watchdog_trips_after_consecutive_misses(config, params, store):
    engine = make_engine(config, params, store, units=("follower",))
    trip = config.safety.missed_deadlines_trip
    engine.tick(consecutive_misses=trip - 1)
    assert engine.safety.state == OK
    engine.tick(consecutive_misses=trip)
    assert engine.safety.state == STOPPING and "overrun watchdog" in engine.safety.reason


def test_safe_stop_damps_then_switches_torque_off_and_keeps_the_reason(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    start_take(engine)
    run(engine, 0.1)
    engine.handle(c.EmergencyStop())
    assert engine.safety.state == STOPPING and engine.safety.reason == "emergency stop"
    assert engine.mode == Mode.IDLE and engine.last_saved is not None  # the take so far is kept
    run(engine, 0.1)
    follower = engine.arms["follower"]
    assert engine.safety.state == STOPPING
    # Damping: the torque opposes the motion and is small, not a hold against gravity.
    assert np.all(np.abs(follower.read().motor_torque) <= config.safety.damping_gain * 10)
    run(engine, config.safety.damping_seconds)
    assert engine.safety.state == OFF and engine.safety.reason == "emergency stop"
    assert np.all(follower.data.ctrl[follower.actuator_ids] == 0.0)
    with pytest.raises(RefusedError, match="reset safety"):
        engine.handle(c.SetMode(Mode.RECORD))
    engine.handle(c.ResetSafety())
    assert engine.safety.state == OK and engine.safety.reason is None
    run(engine, 0.05)
    assert engine.safety.state == OK


def test_a_stopped_arm_is_switched_off_once_not_at_every_tick(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    calls = {u: 0 for u in engine.arms}
    for unit, arm in engine.arms.items():
        original = arm.torque_off

        def counted(unit=unit, original=original):
            calls[unit] += 1
            original()

        arm.torque_off = counted
    for stop in range(2):
        engine.handle(c.EmergencyStop())
        run(engine, config.safety.damping_seconds + 0.2)  # damping, then 0.2 s limp
        assert engine.safety.state == OFF
        assert calls == {u: stop + 1 for u in engine.arms}  # a real arm's off is one bus write
        engine.handle(c.ResetSafety())
        run(engine, 0.02)


def test_emergency_stop_works_in_every_mode(take_name_store, config, params):
    store, name = take_name_store
    for mode, units in ((Mode.IDLE, ("follower",)), (Mode.HOME, ("follower",)), (Mode.PLAY, ("follower",))):
        engine = make_engine(config, params, store, units=units)
        engine.handle(c.SelectRecording(name))
        if mode != Mode.IDLE:
            engine.handle(c.SetMode(mode))
        run(engine, 0.05)
        engine.handle(c.EmergencyStop())
        assert engine.safety.state == STOPPING, mode


@pytest.fixture
def take_name_store(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    start_take(engine)
    run(engine, 0.2)
    engine.handle(c.Stop())
    return store, engine.last_saved


def test_monitor_checks_in_isolation(config):
    monitor = SafetyMonitor(config, config.control.period)
    zero = np.zeros(config.n_joints)
    assert monitor.check("u", zero, zero, zero) is None
    assert "non-finite velocity" in monitor.check("u", zero, np.full(config.n_joints, np.inf), zero)
    assert monitor.check_overruns(config.safety.missed_deadlines_trip - 1) is None
    monitor.trip("first")
    monitor.trip("second")
    assert monitor.reason == "first"
    with pytest.raises(RefusedError, match="still damping"):
        monitor.reset()


def test_start_pose_check_names_the_joint(config):
    a = np.zeros(config.n_joints)
    b = a.copy()
    b[3] = config.safety.start_pose_margin * 2
    check_start_poses(
        {"leader": a, "follower": a + 0.5 * config.safety.start_pose_margin},
        config.safety.start_pose_margin,
        config.joint_names,
    )
    with pytest.raises(RefusedError, match="elbow"):
        check_start_poses({"leader": a, "follower": b}, config.safety.start_pose_margin, config.joint_names)


def test_a_take_cut_by_a_safe_stop_is_saved_marked_with_the_reason(config, params, store):
    from retouch_console.backend.store.info import list_line

    engine = make_engine(config, params, store, units=("leader", "follower"))
    start_take(engine)
    run(engine, 0.2)
    engine.handle(c.EmergencyStop("operator pressed stop"))
    rec = store.load(engine.last_saved)
    assert rec.n_samples == 100
    assert rec.meta.incomplete and rec.meta.outcome == "safe stop: operator pressed stop"
    (info,) = store.list()
    assert "incomplete: safe stop: operator pressed stop" in list_line(info)
