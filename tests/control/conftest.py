"""Shared fixtures of the control tests: the robot configuration and the paper's parameters."""

import pytest

from retouch_console.backend.control import ControlParams
from retouch_console.robot import load_robot


@pytest.fixture(scope="session")
def config():
    return load_robot()


@pytest.fixture(scope="session")
def paper_params(config):
    return ControlParams.from_config(config, "paper")


@pytest.fixture(params=[0.002, 0.0005], ids=["T=2ms", "T=0.5ms"])
def period(request):
    return request.param
