"""Identification: the regressors, the fit on a known plant, and the shipped simulated-arm profile."""

import math

import mujoco
import numpy as np
import pytest
from control_plants import NominalPlant

from retouch_console.backend.control import ControlParams, NominalModel, jit
from retouch_console.backend.control.nominal import ChainGravity, chain_regressor
from retouch_console.backend.identify.identification import (
    chain_joint_count,
    derivatives,
    excitation_trajectory,
    fit_profile,
    paper_gravity_mapping,
    random_poses,
    rfob_trace,
    run_excitation,
)
from retouch_console.backend.plants.sim_arm import SimArm


@pytest.fixture(scope="module")
def sim_gravity(config):
    """MuJoCo's gravity torques (qfrc_bias at rest) at 400 random poses within the limits."""
    arm = SimArm(config)
    poses = random_poses(config, 400, seed=7)
    torques = []
    for q in poses:
        arm.set_angles(q)
        torques.append(arm.data.qfrc_bias[arm.dof_adr].copy())
    return poses, np.array(torques)


def test_chain_regressor_matches_the_chain_gravity(config):
    count = chain_joint_count(config)
    assert config.joints[count - 1].child == config.hand_link
    axes, signs = ChainGravity.principal_axes(config, count)
    moments = np.random.default_rng(0).normal(scale=0.05, size=(count, 3))
    chain = ChainGravity(axes, signs, moments, 9.81)
    poses = random_poses(config, 20)[:, :count]
    x = chain_regressor(axes, signs, poses, 9.81)
    for q, rows in zip(poses, x):
        np.testing.assert_allclose(rows @ moments.ravel(), chain.torques(q.tolist()), atol=1e-12)


def test_compiled_chain_gravity_equals_its_uncompiled_twin(config, monkeypatch):
    model = NominalModel.from_profile(config, "sim")
    poses = random_poses(config, 20)[:, : len(model.chain.axes)]
    compiled = [model.chain.torques(q) for q in poses]
    monkeypatch.setenv(jit.ENV_SWITCH, "1")
    for q, fast in zip(poses, compiled):
        np.testing.assert_allclose(fast, model.chain.torques(q), rtol=1e-12, atol=1e-14)


def test_derivatives_of_a_polynomial_are_exact_at_mid_tick():
    period = 0.002
    t = np.arange(500) * period
    angle = np.stack([0.3 * t**3 - t**2 + 0.5 * t, -0.2 * t**2], 1)
    smooth, velocity, acceleration, index = derivatives(angle, period)
    mid = t[index] + period / 2
    np.testing.assert_allclose(smooth[:, 0], 0.3 * mid**3 - mid**2 + 0.5 * mid, atol=1e-9)
    np.testing.assert_allclose(velocity[:, 0], 0.9 * mid**2 - 2 * mid + 0.5, atol=1e-7)
    np.testing.assert_allclose(acceleration[:, 0], 1.8 * mid - 2, atol=1e-5)
    np.testing.assert_allclose(acceleration[:, 1], -0.4, atol=1e-6)


def test_fit_recovers_a_nominal_plant_of_the_same_structure(config):
    """The plant *is* the sim profile's model (diagonal J, friction, chain gravity): the fit must
    give back its gravity and inertia."""
    truth = NominalModel.from_profile(config, "sim")
    params = ControlParams.from_config(config, "paper")
    plant = NominalPlant(truth, params.period, 0.5 * (config.lower + config.upper))
    trajectory = excitation_trajectory(config, 12.0, params.period, seed=3, band=(0.05, 0.4))
    fit = fit_profile(config, run_excitation(plant, params, trajectory, ease_seconds=0.5))
    poses = random_poses(config, 50)
    gravity_error = np.array([fit.model.gravity(q) - truth.gravity(q) for q in poses])
    assert np.sqrt((gravity_error**2).mean(axis=0)).max() < 5e-3
    inertia_error = np.array([fit.model.inertia(q) / truth.inertia(q) - 1 for q in poses])
    assert np.abs(inertia_error).mean(axis=0).max() < 0.10  # J3 is the least excited (12 s)
    np.testing.assert_allclose(fit.model.viscous, truth.viscous, atol=5e-3)


def test_shipped_sim_profile_inertia_is_near_the_simulators_own(config):
    """The diagonal of MuJoCo's mass matrix against the identified J_i(θ), 200 random poses."""
    arm = SimArm(config)
    model = NominalModel.from_profile(config, "sim")
    full = np.zeros((arm.model.nv, arm.model.nv))
    errors = []
    for q in random_poses(config, 200, seed=5):
        arm.set_angles(q)
        mujoco.mj_fullM(arm.model, arm.data, full)
        errors.append(model.inertia(q) / np.diag(full)[arm.dof_adr] - 1)
    mean_error = np.abs(np.array(errors)).mean(axis=0)
    assert np.all(mean_error < 0.25), mean_error


def test_shipped_sim_profile_fits_the_simulators_gravity_on_every_joint(config, sim_gravity):
    poses, torques = sim_gravity
    model = NominalModel.from_profile(config, "sim")
    residual = torques - np.array([model.gravity(q) for q in poses])
    rms = np.sqrt((residual**2).mean(axis=0))
    assert np.all(rms <= 0.05), rms
    # while the paper's own values leave a fake force of the order of newton-metres on joint 2
    paper = NominalModel.from_profile(config, "paper")
    paper_rms = np.sqrt(((torques - np.array([paper.gravity(q) for q in poses])) ** 2).mean(axis=0))
    assert paper_rms[1] > 1.0


def test_sign_convention_of_the_papers_gravity_against_the_simulator(sim_gravity):
    """Recorded in identification.py: the paper's g2..g4 fit only with θ4 offset by π, and then
    with both coefficients negative (the paper's g is the torque gravity exerts, in our signs)."""
    poses, torques = sim_gravity
    results = paper_gravity_mapping(poses, torques)
    worst, flips, offset, (a, b), rms = results[0]
    assert worst < 0.05
    assert offset == pytest.approx(math.pi)
    assert a < 0 and b < 0
    # without the offset the best fit needs A and B of opposite signs (the paper has both positive)
    best_plain = next(r for r in results if r[2] == 0.0)
    assert np.sign(best_plain[3][0]) != np.sign(best_plain[3][1])


@pytest.mark.slow
def test_rfob_of_a_free_arm_moved_slowly_is_honest(config):
    """0.3 rad at 0.05 Hz on every joint, quantized angles, identified profile: ≤ 0.1 N·m rms."""
    model = NominalModel.from_profile(config, "sim")
    rms = rfob_trace(config, model, 0.05).rms
    assert np.all(rms <= 0.1), rms
