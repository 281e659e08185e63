"""Speed limits known before a run: a recording's peak velocity × k against the safety monitor's
velocity limit (``copy`` / ``retouch --speed k`` refuse, ``speed-up`` warns)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from retouch_console.backend.edits.speed_up import sped_up_peak, speed_limit_excess
from retouch_console.backend.store import RecordingMeta
from retouch_console.commands.edit import (
    refuse_over_speed_limit,
    speed_limit_problem,
    velocity_limits,
    warn_over_speed_limit,
)
from retouch_console.errors import RefusedError
from retouch_console.robot import load_robot
from retouch_console.tools.synthetic import synthetic_recording


def test_peak_is_the_played_rows_not_k_times_the_recorded_peak():
    velocity = np.zeros((9, 2))
    velocity[3, 0] = 2.0  # a one-row spike that ×2 (rows 0, 2, 4 …) never plays
    velocity[4, 1] = 1.0
    np.testing.assert_array_equal(sped_up_peak(velocity, 2), [0.0, 2.0])
    np.testing.assert_array_equal(sped_up_peak(velocity, 1), [2.0, 1.0])


def test_excess_names_the_joint_its_velocity_the_limit_and_a_factor_within():
    velocity = np.zeros((100, 3))
    velocity[:, 1] = np.linspace(-2.5, 2.5, 100)  # peak 2.5 rad/s at both ends
    limit = np.full(3, 4.8171)
    names = ("a", "b", "c")
    assert speed_limit_excess([velocity], 1.9, limit, names) is None  # 4.75 < 4.82
    message = speed_limit_excess([velocity], 2, limit, names, headroom=0.8)
    assert message == (
        "at ×2 b would move at 5.00 rad/s, over its limit of 4.82 rad/s (the safety stop);"
        " ×1.54 or less keeps every joint within 80 % of its limit"
    )
    plain = speed_limit_excess([velocity], 2, limit, names)
    assert "×1.92 or less keeps every joint within its limit" in plain
    # The furthest over its own limit is named, and every track counts (the follower's too).
    follower = np.zeros((100, 3))
    follower[50, 2] = 2.0
    tighter = np.array([4.8171, 4.8171, 3.0])
    both = speed_limit_excess([velocity, follower], 2, tighter, names)
    assert both.startswith("at ×2 c would move at 4.00")


def _take(peak: float, joint: int):
    """A recording of the robot's joints whose command velocity peaks at ``peak`` rad/s at ``joint``."""
    config = load_robot()
    meta = RecordingMeta(robot="crane_x7", backend="simulation", controller="bilateral")
    rec = synthetic_recording(1000, seed=3, meta=meta, joint_names=config.joint_names)
    zero = np.zeros_like(rec.command.velocity)
    velocity = zero.copy()
    velocity[500, joint] = -peak
    follower = dataclasses.replace(rec.units["follower"], velocity=zero)
    units = {**rec.units, "follower": follower}
    command = dataclasses.replace(rec.command, velocity=velocity)
    return config, dataclasses.replace(rec, command=command, units=units)


def test_runs_refuse_and_speed_up_warns_against_the_configured_limit():
    config, rec = _take(2.7, 1)
    limit = velocity_limits(config)
    assert limit[1] == min(config.joints[1].velocity, config.safety.velocity_limit)  # robot.toml's
    assert speed_limit_problem(rec, 1.0, config) is None
    assert speed_limit_problem(rec, 1.5, config) is None
    joint = config.joint_names[1]
    refusal = rf"--speed 2: 'A' at ×2 {joint} would move at 5.40 rad/s, over its limit of {limit[1]:.2f}"
    with pytest.raises(RefusedError, match=refusal + r" rad/s .*; nothing was run"):
        refuse_over_speed_limit(rec, 2.0, config, "A")
    refuse_over_speed_limit(rec, 1.5, config, "A")  # within: no refusal
    warning = warn_over_speed_limit(rec, 2.0, config, "A")
    assert warning.startswith(f"warning: 'A' at ×2 {joint} would move at 5.40 rad/s")
    assert warning.endswith("playing the sped-up recording would trip the safety stop")
    assert warn_over_speed_limit(rec, 1.5, config, "A") is None
