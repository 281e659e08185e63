"""Motion ReTouch on nominal double integrators: the paper's properties, and α."""

import dataclasses

import numpy as np
import pytest
from control_plants import POSE, NominalPlant, recording_row, run, track

from retouch_console.backend.control import MotionCopyingController, RetouchController
from retouch_console.errors import RefusedError

W, AMP = 2 * np.pi * 0.1, 0.15  # a slow edit; the gap to motion copying grows as AMP·W² (a lag)
OFFSET = np.linspace(-0.08, 0.08, 8) + 0.01  # where a hand holds the editor, relative to the leader


def moving_leader(period):
    zero = np.zeros(8)
    return lambda k: recording_row(
        POSE + AMP * (1 - np.cos(W * k * period)), AMP * W * np.sin(W * k * period), zero
    )


def still_leader(k):
    return recording_row(POSE, np.zeros(8), np.zeros(8))


def held_editor(params, position):
    editor = NominalPlant(params.model, params.period, POSE)
    editor.hold(position, 200.0, 2.0)
    return editor


def test_untouched_editor_leaves_the_follower_within_1e_3_of_motion_copying(integrator_params, period):
    params, ticks = integrator_params, int(4.0 / period)
    copied = NominalPlant(params.model, period, POSE)
    results_copy = run(MotionCopyingController(params), {"follower": copied}, ticks, moving_leader(period))
    copy_angles = track(results_copy, "follower")
    follower = NominalPlant(params.model, period, POSE)
    editor = NominalPlant(params.model, period, POSE)
    results = run(
        RetouchController(params, 0.5), {"follower": follower, "editor": editor}, ticks, moving_leader(period)
    )
    retouched = track(results, "follower")
    assert np.abs(retouched - copy_angles).max() < 1e-3
    # the editor rides along with them (it lags a little more than a motion-copied follower)
    assert np.abs(track(results, "editor") - track(results, "leader")).max() < 2e-3


@pytest.mark.parametrize("alpha", [0.0, 0.5, 1.0])
def test_editor_held_at_an_offset(integrator_params, period, alpha):
    """At rest the follower joins the editor, and the recording pulls back with
    Σ τ = (3 / (2 K_f)) J K_p (1 − α)(θ_l − θ_e) (derived in retouch.py): zero at α = 1."""
    params = integrator_params
    follower, editor = NominalPlant(params.model, period, POSE), held_editor(params, POSE + OFFSET)
    results = run(
        RetouchController(params, alpha),
        {"follower": follower, "editor": editor},
        int(3 / period),
        still_leader,
    )
    r = results[-1].responses
    total = r["leader"].reaction_torque + r["follower"].reaction_torque + r["editor"].reaction_torque
    np.testing.assert_allclose(r["follower"].angle, r["editor"].angle, atol=1e-4)
    j = params.model.inertia(POSE)
    expected = 3 / (2 * params.kf) * j * params.kp * (1 - alpha) * (POSE - r["editor"].angle)
    np.testing.assert_allclose(total, expected, atol=1e-4, rtol=1e-3)
    if alpha == 1.0:
        assert np.abs(total).max() < 1e-3  # τ_l + τ_f + τ_e → 0
    # what the session records: the internal division and the sum of the leader's and editor's forces
    c = results[-1].command
    np.testing.assert_allclose(c.angle, alpha * r["editor"].angle + (1 - alpha) * POSE)
    np.testing.assert_allclose(c.torque, r["leader"].reaction_torque + r["editor"].reaction_torque)


def test_without_force_control_the_follower_settles_at_the_internal_division(integrator_params, period):
    params = dataclasses.replace(integrator_params, kf=np.zeros(8))
    alpha = 0.3
    follower, editor = NominalPlant(params.model, period, POSE), held_editor(params, POSE + OFFSET)
    results = run(
        RetouchController(params, alpha),
        {"follower": follower, "editor": editor},
        int(3 / period),
        still_leader,
    )
    r = results[-1].responses
    np.testing.assert_allclose(r["follower"].angle, alpha * r["editor"].angle + (1 - alpha) * POSE, atol=1e-4)


def test_follower_pressed_by_the_editor_against_a_wall_takes_the_editors_force(integrator_params, period):
    """The paper's second case at α = 1: the follower's force approaches −τ_l − τ_e."""
    params = integrator_params
    follower, editor = NominalPlant(params.model, period, POSE), NominalPlant(params.model, period, POSE)
    follower.wall = (np.ones(8, bool), POSE + 0.02, np.full(8, 30.0), np.full(8, 0.5))
    push = np.full(8, 0.25)
    editor.external = -push  # a hand pushes the editor's joints in + direction
    results = run(
        RetouchController(params, 1.0),
        {"follower": follower, "editor": editor},
        int(3 / period),
        still_leader,
    )
    r = results[-1].responses
    np.testing.assert_allclose(
        r["follower"].reaction_torque, -(r["leader"].reaction_torque - push), atol=1e-3
    )


def test_alpha_zero_and_one_pick_the_recording_or_the_editor(integrator_params):
    params = integrator_params
    for alpha, expect in ((0.0, "leader"), (1.0, "editor")):
        follower = NominalPlant(params.model, params.period, POSE)
        editor = NominalPlant(params.model, params.period, POSE + 0.05)
        results = run(
            RetouchController(params, alpha), {"follower": follower, "editor": editor}, 20, still_leader
        )
        for res in results:
            np.testing.assert_allclose(res.command.angle, res.responses[expect].angle)


def test_alpha_change_lands_at_the_next_tick(integrator_params):
    params = integrator_params
    follower = NominalPlant(params.model, params.period, POSE)
    editor = NominalPlant(params.model, params.period, POSE + 0.05)
    controller = RetouchController(params, 0.5)
    alphas = {}

    def change(k):
        if k == 10:
            controller.set_alpha(0.9)
        alphas[k] = controller.alpha

    results = run(controller, {"follower": follower, "editor": editor}, 12, still_leader, change)
    for k in (9, 10, 11):
        r = results[k]
        a = 0.5 if k < 10 else 0.9
        np.testing.assert_allclose(r.command.angle, a * r.responses["editor"].angle + (1 - a) * POSE)


@pytest.mark.parametrize("bad", [-0.1, 1.01, float("nan"), "half"])
def test_alpha_outside_zero_one_is_refused(integrator_params, bad):
    controller = RetouchController(integrator_params, 0.5)
    with pytest.raises(RefusedError):
        controller.set_alpha(bad)
    assert controller.alpha == 0.5
    with pytest.raises(RefusedError):
        RetouchController(integrator_params, bad)
