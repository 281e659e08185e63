"""Shared fixtures of the control tests: the robot configuration and the paper's parameters."""

import dataclasses

import numpy as np
import pytest

from retouch_console.backend.control import ControlParams
from retouch_console.robot import load_robot


@pytest.fixture(scope="session")
def config():
    return load_robot()


@pytest.fixture(scope="session")
def paper_params(config):
    return ControlParams.from_config(config, "paper")


@pytest.fixture(params=[0.002, 0.004], ids=["T=2ms", "T=4ms"])
def period(request):
    return request.param


POSE = np.array([0.2, 0.4, 0.3, -1.2, 0.1, -0.4, 0.2, 0.3])


def double_integrator_params(config, period):
    """The paper's parameters with a model of constant inertia (the paper's J at POSE), no friction
    and no gravity: the nominal plant is then a double integrator J θ̈ = τ per joint."""
    params = ControlParams.from_config(config, "paper", period=period)
    j = params.model.inertia(POSE)
    model = dataclasses.replace(
        params.model,
        j1=np.array([j[0], 0, 0, 0, 0, 0]),
        j2=np.array([j[1], 0, 0]),
        j3=np.array([j[2], 0]),
        viscous=np.zeros(8),
        gravity_paper=np.zeros(6),
    )
    return dataclasses.replace(params, model=model)


@pytest.fixture
def integrator_params(config, period):
    return double_integrator_params(config, period)
