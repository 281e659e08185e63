"""The runtime's benchmarks: the free arm's physics substeps, as ``bench free-arm`` measures them."""

import numpy as np
import pytest

from retouch_console.backend.plants.sim_arm import free_arm_timestep
from retouch_console.robot import load_robot
from retouch_console.tools.bench_runtime import free_arm_deviation


@pytest.fixture(scope="module")
def config():
    return load_robot()


def test_a_free_arm_with_the_configured_timestep_responds_within_an_encoder_tick(config):
    """One tick from the same state, with the free arms' substeps against the follower's:
    the angles agree to a small fraction of an encoder tick (``bench free-arm`` prints it)."""
    steps = int(round(config.control.period / free_arm_timestep(config)))
    reference = int(round(config.control.period / config.simulation.timestep))
    one_tick, closed = free_arm_deviation(config, steps, seconds=1.6, reference=reference)
    tick = 2 * np.pi / config.simulation.encoder_ticks
    assert one_tick < 0.1 * tick
    assert closed < tick
