"""The simulated arm: quantized angles, seeded noise, substeps, scenes with a prefix, wrenches."""

import math

import mujoco
import numpy as np
import pytest

from retouch_console.backend.plants.sim_arm import SimArm, quantize
from retouch_console.errors import ConfigError
from retouch_console.robot import load_robot
from retouch_console.robot.description import build_arm_spec


@pytest.fixture(scope="module")
def config():
    return load_robot()


def test_quantize_rounds_to_encoder_ticks():
    step = 2 * math.pi / 4096
    q = np.array([0.0, 0.4 * step, 0.6 * step, -1.6 * step])
    assert np.allclose(quantize(q, 4096), [0.0, 0.0, step, -2 * step])


def test_read_is_quantized_to_the_configured_ticks(config):
    arm = SimArm(config)
    q = np.linspace(-0.3, 0.3, config.n_joints)
    q[3] = -0.5
    arm.set_angles(q)
    angle = arm.read().angle
    step = 2 * math.pi / config.simulation.encoder_ticks
    assert np.allclose(angle / step, np.round(angle / step))
    assert np.all(np.abs(angle - q) <= step / 2 + 1e-12)


def test_noise_is_seeded(config):
    a, b, c = (SimArm(config, seed=s, noise_std=0.01) for s in (1, 1, 2))
    ra, rb, rc = a.read().angle, b.read().angle, c.read().angle
    assert np.array_equal(ra, rb)
    assert not np.array_equal(ra, rc)
    assert np.any(np.abs(ra) > 0)


def test_the_sample_taken_at_the_step_s_end_is_what_a_read_then_takes(config):
    """A step ends with the encoders' sample of its state: the next read hands it out (once),
    the same to the bit as a sample taken at the read; a state changed since is read anew."""
    arm = SimArm(config)
    torque = np.full(config.n_joints, 0.2)
    for _ in range(5):
        arm.apply(torque)
    prepared = arm._sample
    reading = arm.read()
    assert reading is prepared  # the step's sample
    again = arm.read()  # handed out once: this one is taken now, of the same state
    assert again is not reading and np.array_equal(again.angle, reading.angle)
    np.testing.assert_array_equal(reading.motor_torque, np.minimum(torque, config.torque_limit))
    arm.apply(torque)
    arm.set_angles(np.full(config.n_joints, 0.1))  # the arm placed after its step
    step = 2 * math.pi / config.simulation.encoder_ticks
    assert np.all(np.abs(arm.read().angle - 0.1) <= step / 2 + 1e-12)
    arm.apply(torque)
    mujoco.mj_step(arm.model, arm.data)  # stepped past the arm (a bus emulator's holding servos)
    assert np.array_equal(arm.read().angle, quantize(arm.angle, config.simulation.encoder_ticks))
    arm.torque_off()
    assert np.all(arm.read().motor_torque == 0.0)


def test_apply_advances_one_period_in_substeps(config):
    arm = SimArm(config)
    assert arm.substeps == round(config.control.period / config.simulation.timestep)
    arm.apply(np.zeros(config.n_joints))
    assert arm.time == pytest.approx(config.control.period)


def test_torque_turns_the_joint_its_way_and_is_clipped(config):
    arm = SimArm(config)
    torque = np.zeros(config.n_joints)
    torque[0] = 1.0
    for _ in range(50):
        arm.apply(torque)
    assert arm.angle[0] > 0.01
    arm.apply(np.full(config.n_joints, 1e6))
    assert np.allclose(arm.read().motor_torque, config.torque_limit)


def test_torque_off_lets_the_arm_fall(config):
    arm = SimArm(config)
    q = np.zeros(config.n_joints)
    q[1] = 0.5
    arm.set_angles(q)
    arm.torque_off()
    for _ in range(100):
        arm.apply(np.zeros(config.n_joints))
    assert abs(arm.angle[1]) > 0.6


def test_set_angles_moves_the_mimic_finger_and_rejects_bad_input(config):
    arm = SimArm(config)
    q = np.zeros(config.n_joints)
    q[-1] = 0.4
    arm.set_angles(q)
    finger_b = arm.model.jnt_qposadr[arm.model.joint("gripper_finger_b").id]
    assert arm.data.qpos[finger_b] == pytest.approx(0.4)
    with pytest.raises(ConfigError):
        arm.set_angles(np.full(config.n_joints, np.nan))


def test_arm_inside_a_scene_with_a_prefix(config):
    scene = mujoco.MjSpec()
    scene.option.timestep = config.simulation.timestep
    scene.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    scene.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[1, 1, 0.01])
    frame = scene.worldbody.add_frame(pos=[0.1, 0.0, 0.0])
    frame.attach_body(build_arm_spec(config).worldbody.first_body(), "follower/", "")
    arm = SimArm(config, scene, prefix="follower/")
    position, _ = arm.hand_pose()
    assert position[0] == pytest.approx(0.1, abs=1e-6)
    with pytest.raises(ConfigError):
        SimArm(config, scene, prefix="nobody/")


def test_hand_wrench_pushes_the_hand_along_the_force(config):
    arm = SimArm(config)
    q = np.zeros(config.n_joints)
    q[3] = -1.0
    arm.set_angles(q)
    start, _ = arm.hand_pose()
    arm.add_hook(lambda a: a.add_hand_wrench(np.array([0.0, 2.0, 0.0]), np.zeros(3)))
    for _ in range(20):
        arm.apply(np.zeros(config.n_joints))
    end, _ = arm.hand_pose()
    assert end[1] - start[1] > 1e-3


def test_link_poses_cover_every_link(config):
    arm = SimArm(config)
    pos, quat = arm.link_poses()
    assert pos.shape == (len(config.links), 3) and quat.shape == (len(config.links), 4)
    assert np.allclose(np.linalg.norm(quat, axis=1), 1.0)


def test_free_arm_timestep_splits_the_period(config):
    """The period is split into the fewest equal substeps no longer than the configured bound
    (the loader refuses a bound that is not a positive number: tests/robot/test_config.py)."""
    from dataclasses import replace

    from retouch_console.backend.plants.sim_arm import free_arm_timestep

    def with_bound(value):
        return replace(config, simulation=replace(config.simulation, free_arm_timestep=value))

    assert free_arm_timestep(with_bound(0.002), 0.002) == 0.002
    assert free_arm_timestep(with_bound(0.002), 0.001) == 0.001  # never longer than the tick
    assert free_arm_timestep(with_bound(0.0015), 0.004) == 0.004 / 3  # fewest steps ≤ the bound
