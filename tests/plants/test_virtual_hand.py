"""The virtual hand: pulls the hand to its target pose, squeezes the gripper, follows scripts."""

import math

import mujoco
import numpy as np
import pytest

from retouch_console.backend.plants.sim_arm import SimArm
from retouch_console.backend.plants.virtual_hand import (
    HandPush,
    VirtualHand,
    WaypointScript,
    min_jerk,
)
from retouch_console.errors import ConfigError
from retouch_console.robot import load_robot


@pytest.fixture(scope="module")
def config():
    return load_robot()


def weightless_arm(config):
    """An arm without gravity, bent at the elbow, so only the hand moves it."""
    arm = SimArm(config)
    arm.model.opt.gravity[:] = 0.0
    q = np.zeros(config.n_joints)
    q[1], q[3] = 0.3, -1.2
    arm.set_angles(q)
    return arm


def run(arm, seconds):
    for _ in range(int(seconds / arm.period)):
        arm.apply(np.zeros(arm.n_joints))


def test_gains_come_from_robot_toml(config):
    gains = config.virtual_hand
    assert gains.stiffness == config.raw["virtual_hand"]["stiffness"]
    assert gains.gripper_open == pytest.approx(math.radians(config.raw["virtual_hand"]["gripper_open_deg"]))


def test_hand_is_pulled_to_its_target_position_and_orientation(config):
    arm = weightless_arm(config)
    hand = VirtualHand(arm)
    start, rotation = arm.hand_pose()
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rotation.ravel())
    turn = np.array([math.cos(0.15), 0.0, 0.0, math.sin(0.15)])  # 0.3 rad about world z
    target_quat = np.zeros(4)
    mujoco.mju_mulQuat(target_quat, turn, quat)
    goal = start + np.array([0.03, 0.02, -0.02])
    hand.set_target(goal, target_quat)
    run(arm, 2.0)
    position, rotation = arm.hand_pose()
    assert np.linalg.norm(position - goal) < 0.005
    now = np.zeros(4)
    mujoco.mju_mat2Quat(now, rotation.ravel())
    assert abs(abs(float(np.dot(now, target_quat))) - 1.0) < 1e-3  # within ≈ 0.06 rad


def test_released_hand_pushes_nothing(config):
    arm = weightless_arm(config)
    hand = VirtualHand(arm)
    hand.set_target(arm.hand_pose()[0] + 0.05)
    run(arm, 0.1)
    assert np.linalg.norm(hand.force) > 0
    hand.release()
    run(arm, 0.01)
    assert np.all(hand.force == 0) and np.all(arm.data.xfrc_applied == 0)


def test_joint_torque_is_the_wrench_seen_by_the_joints(config):
    arm = weightless_arm(config)
    hand = VirtualHand(arm)
    hand.set_target(arm.hand_pose()[0] + np.array([0.0, 0.05, 0.0]))
    arm.apply(np.zeros(config.n_joints))
    # Recompute the hand's wrench at rest and map it to joint torques with MuJoCo itself.
    arm.data.qvel[:] = 0.0
    mujoco.mj_forward(arm.model, arm.data)
    hand._push(arm)
    qfrc = np.zeros(arm.model.nv)
    point = arm.data.site_xpos[arm.hand_site]
    mujoco.mj_applyFT(arm.model, arm.data, hand.force, hand.torque, point, arm.hand_body, qfrc)
    expected = qfrc[arm.dof_adr]
    assert np.allclose(hand.joint_torque[:-1], expected[:-1], atol=1e-9)


def test_gripper_opens_and_closes_on_command(config):
    arm = weightless_arm(config)
    hand = VirtualHand(arm)
    gains = hand.gains
    for command, goal in ((0.0, gains.gripper_open), (1.0, gains.gripper_closed)):
        hand.set_target(arm.hand_pose()[0], gripper=command)
        run(arm, 1.5)
        assert abs(arm.angle[-1] - goal) < math.radians(5)


def test_script_blends_by_minimum_jerk_and_holds_its_ends():
    script = WaypointScript([0.0, 1.0, 3.0], [[0, 0, 0], [1, 0, 0], [1, 2, 0]], grippers=[0.0, 1.0, 1.0])
    assert np.allclose(script.at(-1.0).position, [0, 0, 0])
    assert np.allclose(script.at(0.5).position, [0.5, 0, 0])
    assert np.allclose(script.at(0.25).position, [min_jerk(0.25), 0, 0])
    assert np.allclose(script.at(2.0).position, [1, 1, 0])
    assert np.allclose(script.at(9.0).position, [1, 2, 0])
    assert script.at(0.5).gripper == pytest.approx(0.5)
    assert script.at(0.5).rotation is None
    assert script.duration == 3.0


@pytest.mark.parametrize(
    "times, positions",
    [([0.0, 0.0], [[0, 0, 0], [1, 0, 0]]), ([0.0, 1.0], [[0, 0, 0]]), ([0.0], [[np.nan, 0, 0]])],
)
def test_script_rejects_bad_waypoints(times, positions):
    with pytest.raises(ConfigError):
        WaypointScript(times, positions)


def test_hand_follows_a_script_in_simulated_time(config):
    arm = weightless_arm(config)
    hand = VirtualHand(arm)
    start = arm.hand_pose()[0]
    goal = start + np.array([0.0, 0.04, 0.0])
    hand.follow(WaypointScript([0.0, 1.0], [start, goal]))
    run(arm, 0.5)
    assert not hand.script_done
    run(arm, 1.5)
    assert hand.script_done
    assert np.linalg.norm(arm.hand_pose()[0] - goal) < 0.005


def test_bad_targets_are_refused(config):
    hand = VirtualHand(weightless_arm(config))
    with pytest.raises(ConfigError):
        hand.set_target([0.0, np.inf, 0.0])
    with pytest.raises(ConfigError):
        hand.set_target([0.0, 0.0, 0.0], gripper=2.0)
    with pytest.raises(ConfigError):
        hand.set_target([0.0, 0.0, 0.0], rotation=[0.0, 0.0, 0.0, 0.0])


def test_hand_push_ramps_in_and_out_within_its_window(config):
    arm = weightless_arm(config)
    push = HandPush(arm, [0.0, 3.0, 0.0], 0.2, 0.6, lambda: arm.time, ramp=0.1)
    assert push.scale(0.1) == 0.0 and push.scale(0.4) == 1.0 and 0.0 < push.scale(0.25) < 1.0
    assert push.scale(0.6) == 0.0
    start = arm.hand_pose()[0]
    run(arm, 0.19)
    assert np.allclose(arm.hand_pose()[0], start, atol=1e-6)
    run(arm, 0.3)
    assert arm.hand_pose()[0][1] - start[1] > 1e-3
    with pytest.raises(ConfigError):
        HandPush(arm, [0.0, 1.0], 0.0, 1.0, lambda: 0.0)
