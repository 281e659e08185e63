"""Shared fixtures of the control tests: the robot configuration and the paper's parameters."""

import pytest
from control_plants import double_integrator_params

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


@pytest.fixture
def integrator_params(config, period):
    return double_integrator_params(config, period)
