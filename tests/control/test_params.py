"""Controller parameters from the configuration, and why the velocity has its own cutoff."""

import dataclasses

import numpy as np
import pytest
from control_plants import POSE, NominalPlant, double_integrator_params, recording_row, run, track

from retouch_console.backend.control import ControlParams, RetouchController
from retouch_console.errors import ConfigError


def test_params_come_from_the_configuration(config):
    params = ControlParams.from_config(config, "paper")
    assert params.period == config.control.period
    np.testing.assert_array_equal(params.cutoff, config.control.cutoff)
    np.testing.assert_array_equal(params.velocity_cutoff, config.raw["control"]["velocity_cutoff"])
    np.testing.assert_array_equal(params.torque_limit, config.torque_limit)
    assert np.all(params.kp == config.control.kp) and np.all(params.kf == config.control.kf)


def test_without_velocity_cutoff_the_paper_shares_one_cutoff(config, tmp_path):
    from retouch_console.robot import load_robot

    text = (config.directory / "robot.toml").read_text(encoding="utf-8")
    lines = [line for line in text.splitlines() if not line.startswith("velocity_cutoff =")]
    (tmp_path / "robot.toml").write_text("\n".join(lines), encoding="utf-8")
    bare = dataclasses.replace(load_robot(directory=tmp_path), directory=config.directory)  # its profiles
    np.testing.assert_array_equal(
        ControlParams.from_config(bare, "paper").velocity_cutoff, config.control.cutoff
    )


def test_bad_period_is_a_config_error(config):
    with pytest.raises(ConfigError):
        ControlParams.from_config(config, "paper", period=0.0)


def test_the_papers_shared_cutoff_lets_the_retouch_loop_diverge(config):
    """Linear analysis (docs/control.md): with the pseudo-differentiator at f_C = 10 rad/s the
    follower–editor differential mode has poles at +1.3 ± 26j (α = 1). Measured: it grows."""
    integrator_params = double_integrator_params(config, 0.002)
    shared = dataclasses.replace(integrator_params, velocity_cutoff=integrator_params.cutoff.copy())
    period = shared.period

    def offsets(params):
        follower = NominalPlant(params.model, period, POSE)
        editor = NominalPlant(params.model, period, POSE + 0.01)

        def still(k):
            return recording_row(POSE, np.zeros(8), np.zeros(8))

        controller = RetouchController(params, 1.0)
        results = run(controller, {"follower": follower, "editor": editor}, int(3 / period), still)
        gap = np.abs(track(results, "follower") - track(results, "editor"))
        return gap[: int(0.5 / period)].max(axis=0), gap[-int(0.5 / period) :].max(axis=0)

    early, late = offsets(shared)
    assert late[0] > 3 * early[0]  # joint 1 (f_C = 10 rad/s) rings up
    early, late = offsets(integrator_params)
    assert np.all(late < 1e-3 * early + 1e-6)  # with the configured velocity cutoff it dies out
