"""The generated URDF and MuJoCo model: loading, joint order, limits, kinematics, mass, gravity."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import yourdfpy

from retouch_console.robot import load_robot
from retouch_console.robot.description import arm_model, rpy_to_quat, urdf_string


@pytest.fixture(scope="module")
def config():
    return load_robot()


@pytest.fixture(scope="module")
def model(config):
    return arm_model(config)


@pytest.fixture(scope="module")
def urdf(config):
    return yourdfpy.URDF.load(str(config.urdf_path))


def test_committed_urdf_is_generated_from_robot_toml(config):
    assert config.urdf_path.read_text() == urdf_string(config)


def test_urdf_loads_in_yourdfpy_with_the_spec_joint_order(config, urdf):
    assert urdf.actuated_joint_names == config.joint_names
    assert config.joint_names == [
        "shoulder_pan",
        "shoulder_tilt",
        "upper_arm_twist",
        "elbow",
        "lower_arm_twist",
        "wrist_tilt",
        "wrist_twist",
        "gripper_finger_a",
    ]


def test_limits_are_the_spec_limits(config, urdf, model):
    expected_deg = [
        (-157, 157),
        (-90, 90),
        (-157, 157),
        (-159, 0),
        (-157, 157),
        (-90, 90),
        (-167, 167),
        (-5, 90),
    ]
    np.testing.assert_allclose(np.degrees(config.lower), [lo for lo, _ in expected_deg])
    np.testing.assert_allclose(np.degrees(config.upper), [hi for _, hi in expected_deg])
    for i, name in enumerate(config.joint_names):
        limit = urdf.joint_map[name].limit
        np.testing.assert_allclose([limit.lower, limit.upper], [config.lower[i], config.upper[i]], atol=1e-8)
        np.testing.assert_allclose(model.jnt_range[model.joint(name).id], [config.lower[i], config.upper[i]])
        assert model.actuator(name).trnid[0] == model.joint(name).id


def test_urdf_loads_in_viser(config, urdf):
    viser = pytest.importorskip("viser")
    from viser.extras import ViserUrdf

    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        arm = ViserUrdf(server, urdf, root_node_name="/arm")
        arm.update_cfg(np.zeros(len(config.joint_names)))
        assert len(arm.get_actuated_joint_names()) == 8
    finally:
        server.stop()


def _mujoco_pose(model, data, body: str) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = data.xmat[model.body(body).id].reshape(3, 3)
    pose[:3, 3] = data.xpos[model.body(body).id]
    return pose


def test_urdf_and_mujoco_forward_kinematics_agree(config, model, urdf):
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    links = [link.name for link in config.links]
    worst = 0.0
    for _ in range(120):
        q = rng.uniform(config.lower, config.upper)
        urdf.update_cfg(q)
        for name, value in zip(config.joint_names, q):
            data.qpos[model.joint(name).qposadr[0]] = value
        data.qpos[model.joint("gripper_finger_b").qposadr[0]] = q[-1]  # the mimic joint
        mujoco.mj_kinematics(model, data)
        for link in links:
            expected = urdf.get_transform(link, "base_link")
            actual = _mujoco_pose(model, data, link)
            worst = max(worst, np.abs(expected[:3, 3] - actual[:3, 3]).max())
            np.testing.assert_allclose(actual[:3, :3], expected[:3, :3], atol=1e-6)
    assert worst < 1e-6


def test_gripper_base_is_0_624_m_above_the_mounting_plate_at_zero_pose(model):
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    height = data.xpos[model.body("gripper_base").id][2] - data.xpos[model.body("mounting_plate").id][2]
    assert height == pytest.approx(0.624, abs=1e-9)


def test_total_mass_is_the_spec_mass(model):
    assert model.body_subtreemass[0] == pytest.approx(1.8177, abs=1e-3)


def test_finger_b_mimics_finger_a(model):
    data = mujoco.MjData(model)
    data.ctrl[model.actuator("gripper_finger_a").id] = 0.3
    for _ in range(400):
        mujoco.mj_step(model, data)
    a = data.qpos[model.joint("gripper_finger_a").qposadr[0]]
    b = data.qpos[model.joint("gripper_finger_b").qposadr[0]]
    assert a > 0.2
    assert b == pytest.approx(a, abs=5e-3)  # a soft equality constraint


def _potential_energy(model, data, q: np.ndarray) -> float:
    data.qpos[:] = q
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)
    g = -model.opt.gravity[2]
    return float(sum(model.body_mass[b] * g * data.xipos[b][2] for b in range(model.nbody)))


def test_gravity_torques_are_finite_and_point_the_way_gravity_pulls(config, model):
    """qfrc_bias at rest is the torque that holds the arm: the gradient of potential energy."""
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    for _ in range(6):
        q = np.zeros(model.nq)
        q[:8] = rng.uniform(config.lower, config.upper) * 0.8
        q[8] = q[7]
        data.qpos[:] = q
        data.qvel[:] = 0
        mujoco.mj_forward(model, data)
        bias = data.qfrc_bias.copy()
        assert np.all(np.isfinite(bias))
        for j in range(7):
            step = np.zeros(model.nq)
            step[j] = 1e-6
            gradient = (
                _potential_energy(model, data, q + step) - _potential_energy(model, data, q - step)
            ) / 2e-6
            assert bias[j] == pytest.approx(gradient, abs=1e-5)
    # A positive shoulder tilt (about −y) leans the arm toward −x; gravity pulls it further over,
    # so the generalized gravity force (−qfrc_bias at rest) is positive and the hand sinks.
    for tilt in (0.5, -0.5):
        data.qpos[:] = 0
        data.qvel[:] = 0
        data.qpos[model.joint("shoulder_tilt").qposadr[0]] = tilt
        mujoco.mj_forward(model, data)
        assert -data.qfrc_bias[model.joint("shoulder_tilt").dofadr[0]] * np.sign(tilt) > 0.5
        assert data.qacc[model.joint("shoulder_tilt").dofadr[0]] * np.sign(tilt) > 0


def test_rpy_to_quat_matches_mujoco_euler():
    for rpy in [(0.3, 0.0, 0.0), (0.0, -0.7, 0.0), (0.0, 0.0, 1.2), (0.2, -0.4, 0.9)]:
        expected = np.zeros(4)
        mujoco.mju_euler2Quat(expected, np.array(rpy), "XYZ")
        np.testing.assert_allclose(rpy_to_quat(rpy), expected, atol=1e-12)
