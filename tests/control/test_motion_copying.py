"""Motion copying on a nominal plant: the follower lags the recording as the PD gains predict."""

import numpy as np
from control_plants import NominalPlant, recording_row, run, track

from retouch_console.backend.control import MotionCopyingController

POSE = np.array([0.2, 0.4, 0.3, -1.2, 0.1, -0.4, 0.2, 0.3])


def ideal_plant(params):
    """A nominal double integrator J θ̈ = τ per joint (the model has no friction, no gravity)."""
    return NominalPlant(params.model, params.period, POSE)


def test_constant_acceleration_lags_as_the_gains_predict(integrator_params, period):
    """θ̈_f = ½(K_p e + K_d ė) with the recorded velocity fed forward: a constant acceleration a
    leaves e = (2 − K_d/g_v) a / K_p, from the pseudo-differentiator's lag 1/g_v on a ramp."""
    params = integrator_params
    a = np.linspace(-0.4, 0.4, 8) + 0.05
    zero = np.zeros(8)

    def recording(k):
        t = k * period
        return recording_row(POSE + 0.5 * a * t * t, a * t, zero)

    ticks = int(3.0 / period)
    results = run(MotionCopyingController(params), {"follower": ideal_plant(params)}, ticks, recording)
    error = track(results, "leader") - track(results, "follower")
    np.testing.assert_allclose(error[-1], (2 - params.kd / params.velocity_cutoff) * a / params.kp, rtol=0.01)


def test_sinusoid_is_tracked_with_the_predicted_amplitude(integrator_params, period):
    """Frequency response of PD + observers on a nominal plant (derived in docs/control.md):
    θ/θ_cmd = ½(K_p + K_d s) / (s²(1 − βL + βL L_v) + ½K_p + ½K_d s L_v), L = g/(s+g) (observer),
    L_v = g_v/(s+g_v) (pseudo-differentiator), β = 1 − K_f/2 (the DOB's estimate during motion,
    (L − L L_v)τ, is partly fed back by the force controller)."""
    params = integrator_params
    w, amp, zero = 2 * np.pi * 0.5, 0.2, np.zeros(8)

    def recording(k):
        t = k * period
        return recording_row(POSE + amp * np.sin(w * t), amp * w * np.cos(w * t), zero)

    ticks = int(5.0 / period)
    results = run(MotionCopyingController(params), {"follower": ideal_plant(params)}, ticks, recording)
    t = np.arange(ticks) * period
    error = (track(results, "leader") - track(results, "follower"))[t > 3.0]
    s, g, kp, kd, beta = 1j * w, params.cutoff, params.kp, params.kd, 1 - params.kf / 2
    lp, lv = g / (s + g), params.velocity_cutoff / (s + params.velocity_cutoff)
    follow = 0.5 * (kp + kd * s) / (s * s * (1 - beta * lp + beta * lp * lv) + 0.5 * kp + 0.5 * kd * s * lv)
    predicted = amp * np.abs(1 - follow)  # amplitude of the tracking error per joint
    measured = (error.max(axis=0) - error.min(axis=0)) / 2
    np.testing.assert_allclose(measured, predicted, rtol=0.05)


def test_recorded_force_drives_the_follower_like_the_leader_was_driven(config, paper_params):
    """With τ_l = −h recorded and a spring wall, the follower presses the wall with h."""
    period = paper_params.period
    follower = NominalPlant(paper_params.model, period, POSE)
    gap, stiffness = 0.03, 20.0
    follower.wall = (np.ones(8, bool), POSE + gap, np.full(8, stiffness), np.full(8, 0.5))
    hand = np.full(8, 0.2)
    target = POSE + gap + hand / stiffness  # where the original follower was, pressing with h

    def recording(k):
        return recording_row(target, np.zeros(8), -hand)

    results = run(MotionCopyingController(paper_params), {"follower": follower}, int(6 / period), recording)
    np.testing.assert_allclose(results[-1].responses["follower"].reaction_torque, hand, atol=1e-3)
    np.testing.assert_allclose(follower.angle, target, atol=1e-3)
    np.testing.assert_array_equal(results[-1].command.torque, -hand)
