"""The demonstration's key poses and the inverse kinematics that reaches them."""

import mujoco
import numpy as np
import pytest

from retouch_console.backend.tasks.demonstrator import demonstration_waypoints, home_hand_pose, key_postures
from retouch_console.backend.tasks.ik import SiteIK
from retouch_console.backend.tasks.plan import PHASES
from retouch_console.errors import RefusedError
from retouch_console.robot.description import arm_model


def test_waypoints_go_from_home_and_back(config, task):
    w = demonstration_waypoints(config, task)
    home, _ = home_hand_pose(config)
    assert w.phases == ("start", *PHASES)
    assert np.all(np.diff(w.times) > 0)
    assert 20.0 <= w.duration <= 30.0  # the paper's take lasted 24 s
    assert w.positions[0] == pytest.approx(home)
    assert w.positions[-1] == pytest.approx(home)


def test_hinge_axis_is_vertical_while_holding(config, task):
    w = demonstration_waypoints(config, task)
    for k in range(1, len(w.times) - 1):
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, w.quaternions[k])
        assert rotation.reshape(3, 3)[:, 1] == pytest.approx([0.0, 0.0, 1.0], abs=1e-9)


def test_every_key_pose_is_reachable_within_limits(config, task):
    w = demonstration_waypoints(config, task)
    postures = key_postures(config, task, w)
    assert postures.shape == (len(w.times), config.n_joints - 1)
    assert np.all(postures >= config.lower[:-1] - 1e-9) and np.all(postures <= config.upper[:-1] + 1e-9)


def test_ik_refuses_a_pose_out_of_reach(config):
    model = arm_model(config)
    ik = SiteIK.for_arm(model, config)
    with pytest.raises(RefusedError, match="out of reach"):
        ik.solve(np.array([2.0, 0.0, 0.3]), np.eye(3), np.zeros(len(ik.qpos_adr)), iterations=50)
