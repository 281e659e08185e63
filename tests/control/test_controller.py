"""Controller-side safety: non-finite input, the torque clamp, missing or malformed units."""

import numpy as np
import pytest
from control_plants import POSE, NominalPlant, recording_row

from retouch_console.backend.control import (
    BilateralController,
    MotionCopyingController,
    RetouchController,
)
from retouch_console.backend.control.types import UnitReading
from retouch_console.errors import RefusedError


def readings(*pairs):
    return {name: value for name, value in pairs}


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_angle_gives_zero_torque_and_a_fault(paper_params, bad):
    controller = BilateralController(paper_params)
    good = UnitReading(angle=POSE.copy())
    controller.reset(readings(("leader", good), ("follower", good)))
    angle = POSE.copy()
    angle[3] = bad
    result = controller.step(readings(("leader", good), ("follower", UnitReading(angle=angle))))
    assert result.fault is not None and "angle" in result.fault
    for torque in result.torque_ref.values():
        np.testing.assert_array_equal(torque, 0.0)
    # the next good tick works again
    result = controller.step(readings(("leader", good), ("follower", good)))
    assert result.fault is None and all(np.all(np.isfinite(t)) for t in result.torque_ref.values())


def test_non_finite_recording_gives_a_fault(paper_params):
    controller = MotionCopyingController(paper_params)
    follower = UnitReading(angle=POSE.copy())
    row = recording_row(POSE, np.zeros(8), np.full(8, np.nan))
    controller.reset(readings(("leader", row), ("follower", follower)))
    result = controller.step(readings(("leader", row), ("follower", follower)))
    assert "leader reaction torque" in result.fault
    np.testing.assert_array_equal(result.torque_ref["follower"], 0.0)


def test_torque_is_clamped_to_the_configured_limit(paper_params):
    controller = MotionCopyingController(paper_params)
    follower = UnitReading(angle=POSE.copy())
    far = recording_row(POSE + 3.0, np.full(8, 50.0), np.full(8, -100.0))
    controller.reset(readings(("leader", far), ("follower", follower)))
    torque = controller.step(readings(("leader", far), ("follower", follower))).torque_ref["follower"]
    np.testing.assert_allclose(np.abs(torque), paper_params.torque_limit)


def test_missing_unit_and_live_leader_are_faults_not_crashes(paper_params):
    controller = RetouchController(paper_params, 0.5)
    unit = UnitReading(angle=POSE.copy())
    result = controller.step(readings(("follower", unit), ("editor", unit)))
    assert "leader" in result.fault
    result = controller.step(readings(("leader", unit), ("follower", unit), ("editor", unit)))
    assert "recording" in result.fault
    with pytest.raises(RefusedError):
        controller.reset(readings(("follower", unit)))


def test_reset_refuses_a_non_finite_start(paper_params):
    controller = BilateralController(paper_params)
    bad = UnitReading(angle=np.full(8, np.nan))
    with pytest.raises(RefusedError):
        controller.reset(readings(("leader", bad), ("follower", bad)))


def test_reset_holds_the_arm_against_gravity_and_the_rfob_reads_zero(paper_params):
    """On a plant with the model's gravity, the first ticks hold the pose (no drop at start)."""
    plant = NominalPlant(paper_params.model, paper_params.period, POSE)
    controller = MotionCopyingController(paper_params)
    hold = recording_row(POSE, np.zeros(8), np.zeros(8))
    controller.reset(readings(("leader", hold), ("follower", plant.read())))
    for _ in range(100):
        result = controller.step(readings(("leader", hold), ("follower", plant.read())))
        plant.apply(result.torque_ref["follower"])
    assert np.abs(plant.angle - POSE).max() < 1e-6
    assert np.abs(result.responses["follower"].reaction_torque).max() < 1e-6


def test_results_of_earlier_ticks_are_not_overwritten(paper_params):
    plant = NominalPlant(paper_params.model, paper_params.period, POSE)
    controller = MotionCopyingController(paper_params)
    moving = [recording_row(POSE + 0.01 * k, np.full(8, 5.0), np.zeros(8)) for k in range(3)]
    controller.reset(readings(("leader", moving[0]), ("follower", plant.read())))
    kept = []
    for row in moving:
        result = controller.step(readings(("leader", row), ("follower", plant.read())))
        plant.apply(result.torque_ref["follower"])
        kept.append(
            (result, result.torque_ref["follower"].copy(), result.responses["follower"].velocity.copy())
        )
    for result, torque, velocity in kept:
        np.testing.assert_array_equal(result.torque_ref["follower"], torque)
        np.testing.assert_array_equal(result.responses["follower"].velocity, velocity)
