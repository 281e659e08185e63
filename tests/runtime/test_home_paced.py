"""Home after a safe stop: the arms come up from wherever they fell, never tripping the limit."""

import numpy as np
import pytest
from runtime_helpers import make_engine, run

from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime import engine as engine_module
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.engine import (
    EASE_IN,
    HOME_VELOCITY_FRACTION,
    MIN_JERK_PEAK,
    paced_seconds,
)
from retouch_console.backend.runtime.safety import OFF, OK


def test_paced_seconds_keeps_the_peak_within_the_fraction():
    start, goal = np.zeros(3), np.array([0.1, -2.6, 0.4])
    seconds = paced_seconds(start, goal, 4.8, 2.0)
    assert MIN_JERK_PEAK * 2.6 / seconds == pytest.approx(HOME_VELOCITY_FRACTION * 4.8)
    assert paced_seconds(start, np.full(3, 0.01), 4.8, 2.0) == 2.0  # a short move keeps the configured time


def fallen_then_home(config, params, store):
    """E-stop, torque off (the arm falls), the arm put far from home, Reset safety, Home: the
    engine, and the largest joint speed [rad/s] seen during Home's move to the home pose."""
    engine = make_engine(config, params, store, units=("follower",))
    run(engine, 0.05)
    engine.handle(c.EmergencyStop())
    for _ in range(int(5.0 / engine.period)):
        engine.tick()
        if engine.safety.state == OFF:
            break
    assert engine.safety.state == OFF
    arm = engine.arms["follower"]
    lying = engine.rig.home.copy()
    pan = 0  # shoulder_pan: as far from home as its range allows, as a fallen arm may be
    lower, upper = config.lower, config.upper
    middle = 0.5 * (lower[pan] + upper[pan])
    lying[pan] = lower[pan] + 0.05 if engine.rig.home[pan] > middle else upper[pan] - 0.05
    lying[1] = engine.rig.home[1] + 1.2  # shoulder_tilt down towards the desk
    arm.set_angles(np.clip(lying, lower + 0.05, upper - 0.05))
    assert engine.handle(c.ResetSafety())
    engine.handle(c.SetMode(Mode.HOME))
    fastest = 0.0
    for _ in range(int(30.0 / engine.period)):
        engine.tick()
        if engine.phase == EASE_IN:  # the arm's move (the release before it opens the gripper only)
            fastest = max(fastest, float(np.max(np.abs(engine.values["follower"].velocity))))
        if engine.mode == Mode.IDLE or engine.safety.state != OK:
            break
    return engine, fastest


def test_home_from_a_fallen_pose_stays_well_inside_the_velocity_limit(config, params, store):
    engine, fastest = fallen_then_home(config, params, store)
    assert engine.safety.state == OK, engine.safety.reason
    assert engine.mode == Mode.IDLE and engine.message == "home"
    assert np.allclose(engine.values["follower"].angle, engine.rig.home, atol=0.05)
    # the reference peaks at the fraction; the arm's own speed follows it closely
    assert fastest < 1.2 * HOME_VELOCITY_FRACTION * config.safety.velocity_limit


def test_the_fixed_time_home_this_replaces_moved_too_fast(config, params, store, monkeypatch):
    monkeypatch.setattr(engine_module, "HOME_VELOCITY_FRACTION", 1e9)  # Home's fixed 2 s, as before
    _, fastest = fallen_then_home(config, params, store)
    assert fastest > 1.2 * HOME_VELOCITY_FRACTION * config.safety.velocity_limit
