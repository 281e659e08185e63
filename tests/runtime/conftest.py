"""Fixtures of the runtime tests: the robot, its parameters, a fresh store."""

import pytest
from runtime_helpers import weightless_params

from retouch_console.backend.runtime.controllers import load_params
from retouch_console.backend.store import RecordingStore
from retouch_console.robot import load_robot


@pytest.fixture(scope="session")
def config():
    return load_robot()


@pytest.fixture(scope="session")
def params(config):
    params, note = load_params(config)
    return weightless_params(config) if note else params


@pytest.fixture
def store(tmp_path):
    return RecordingStore(tmp_path / "recordings")
