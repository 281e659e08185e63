"""Shared fixtures of the task tests: the robot and the task, loaded once."""

import pytest

from retouch_console.backend.tasks.task_config import load_task
from retouch_console.robot import load_robot


@pytest.fixture(scope="session")
def config():
    return load_robot()


@pytest.fixture(scope="session")
def task():
    return load_task()
