"""Unilateral control (PD + DOB) tracking a trajectory, and easing into a pose."""

import numpy as np
import pytest
from control_plants import POSE, NominalPlant

from retouch_console.backend.control import UnilateralController
from retouch_console.backend.control.trajectory import ease


def test_tracks_a_sinusoid_on_a_plant_with_gravity_and_friction(paper_params):
    period = paper_params.period
    plant = NominalPlant(paper_params.model, period, POSE)
    controller = UnilateralController(paper_params)
    controller.reset({"follower": plant.read()})
    w, amp, errors = 2 * np.pi * 0.2, 0.2, []
    for k in range(int(5 / period)):
        t = k * period
        controller.set_target(
            POSE + amp * np.sin(w * t), amp * w * np.cos(w * t), -amp * w * w * np.sin(w * t)
        )
        result = controller.step({"follower": plant.read()})
        plant.apply(result.torque_ref["follower"])
        errors.append(plant.angle - result.command.angle)
    assert np.abs(np.array(errors[int(2 / period) :])).max() < 0.01


def test_ease_moves_smoothly_from_start_to_goal_and_stops(paper_params):
    start, goal = POSE, POSE + np.linspace(-0.5, 0.5, 8)
    angle, velocity, acceleration = ease(start, goal, 2.0, paper_params.period)
    np.testing.assert_allclose(angle[0], start)
    np.testing.assert_allclose(angle[-1], goal)
    np.testing.assert_allclose(velocity[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(acceleration[[0, -1]], 0.0, atol=1e-9)
    assert len(angle) == round(2.0 / paper_params.period) + 1
    # the velocity is the derivative of the angle
    np.testing.assert_allclose(np.gradient(angle, paper_params.period, axis=0), velocity, atol=1e-3)


def test_ease_refuses_a_non_positive_duration(paper_params):
    with pytest.raises(Exception, match="duration"):
        ease(POSE, POSE, 0.0, paper_params.period)


def test_a_target_set_again_takes_effect_even_as_the_same_arrays_and_a_held_one_stays(paper_params):
    """A held target's rows stay in the tick's inputs from tick to tick; any set_target (even of
    the same arrays, written in place meanwhile) is the next tick's target: the same torques, to
    the bit, as a controller given fresh copies of its target at every tick."""
    plant = NominalPlant(paper_params.model, paper_params.period, POSE)
    held, fresh = UnilateralController(paper_params), UnilateralController(paper_params)
    for controller in (held, fresh):
        controller.reset({"follower": plant.read()})
    goal, zero = POSE + 0.05, np.zeros(8)
    held.set_target(goal, zero)
    for k in range(40):
        if k == 20:
            goal[:] = POSE - 0.05  # the same array, another target, set again
            held.set_target(goal, zero)
        fresh.set_target(goal.copy(), zero.copy())
        reading = plant.read()
        a, b = held.step({"follower": reading}), fresh.step({"follower": reading})
        assert np.array_equal(a.torque_ref["follower"], b.torque_ref["follower"]), k
        np.testing.assert_array_equal(a.command.angle, goal)
        plant.apply(a.torque_ref["follower"])
