"""Shared fixtures of the task tests: the robot and the task, loaded once."""

import numpy as np
import pytest

from retouch_console.backend.runtime.rig import home_pose
from retouch_console.backend.store import CommandTrack, Recording, RecordingMeta, UnitTrack
from retouch_console.backend.tasks.task_config import load_task
from retouch_console.robot import load_robot


@pytest.fixture(scope="session")
def config():
    return load_robot()


@pytest.fixture(scope="session")
def task():
    return load_task()


@pytest.fixture(scope="session")
def hold_recording():
    """A function (config, seconds) -> a recording that holds the home pose."""

    def hold_recording(config, seconds=0.3):
        n = int(round(seconds / config.control.period))
        angle = np.tile(home_pose(config), (n, 1))
        zeros = np.zeros_like(angle)
        track = UnitTrack(angle, zeros, zeros, zeros)
        meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral", name="hold")
        time = np.arange(n) * config.control.period
        return Recording(
            time,
            1.0 / config.control.period,
            tuple(config.joint_names),
            {"leader": track, "follower": track},
            CommandTrack(angle, zeros, zeros),
            meta,
        )

    return hold_recording
