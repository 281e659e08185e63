"""Fixtures of the identification tests: the robot configuration; the control tests' plants."""

import pathlib
import sys

import pytest

from retouch_console.robot import load_robot

# control_plants (the nominal plant the fit must recover) is shared with the control tests
sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1] / "control"))


@pytest.fixture(scope="session")
def config():
    return load_robot()
