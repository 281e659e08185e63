"""robot.toml: typed loading, and one-line errors naming the file for bad input."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from retouch_console.errors import ConfigError
from retouch_console.robot import load_robot, robot_dir


@pytest.fixture()
def robot_copy(tmp_path: Path) -> Path:
    target = tmp_path / "crane_x7"
    shutil.copytree(robot_dir("crane_x7"), target)
    return target


def test_configuration_has_servos_gains_and_limits():
    config = load_robot()
    assert [j.servo.id for j in config.joints] == [2, 3, 4, 5, 6, 7, 8, 9]
    assert config.joints[1].servo.model == "XM540-W270"
    assert config.control.kp == 256.0 and config.control.kd == 32.0 and config.control.kf == 0.7
    np.testing.assert_allclose(config.control.cutoff, [10, 15, 10, 15, 90, 90, 90, 90])
    # The torque the controller may ask for is capped by the servo's current limit.
    joint1 = config.joints[0]
    assert config.torque_limit[0] == pytest.approx(joint1.servo.torque_constant * joint1.servo.current_limit)
    assert config.load_profile("paper")["model"]["m4"] == 0.4505
    # The sections other rooms read are typed here too (nothing reads the file raw).
    np.testing.assert_allclose(np.degrees(config.runtime.home), [0, 10, 0, -130, 0, -60, 0, 0])
    hand = config.virtual_hand
    assert hand.max_force == 30.0 and hand.gripper_open == pytest.approx(np.pi / 4)
    np.testing.assert_allclose(config.control.velocity_cutoff, [50, 50, 50, 50, 90, 90, 90, 90])
    bus = config.dynamixel
    assert bus.baudrate == 3_000_000 and bus.models["XM540-W270"].model_number == 1120
    assert bus.address["present_position"] == (132, 4) and bus.operating_mode["current"] == 0
    assert bus.velocity_unit == pytest.approx(0.229 * 2 * np.pi / 60) and bus.emulator.read_only[0] == (0, 8)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda t: t.replace("kp = 256.0", "kp = 'fast'"), "'kp' must be float"),
        (lambda t: t.replace("[control]", "[controll]"), "lacks 'control'"),
        (lambda t: t.replace('name = "elbow"\n', 'name = "elbow"\nlower_deg = 3\n', 1), "not valid TOML"),
        (lambda t: t.replace('child = "wrist"', 'child = "wirst"'), "unknown link 'wirst'"),
        (
            lambda t: t.replace("cutoff = [10.0, 15.0,", "cutoff = [15.0,"),
            "'cutoff' must be 8 finite numbers",
        ),
        (lambda t: t.replace("lower_deg = -159.0", "lower_deg = 10.0"), "lower_deg must be below upper_deg"),
        (lambda t: t.replace("free_arm_timestep = 0.002", "free_arm_timestep = 0.0"), "must be positive"),
        (lambda t: t.replace("free_arm_timestep = 0.002", "free_arm_timestep = 'x'"), "must be float"),
        (lambda t: t.replace("stiffness = 300.0", "stiffness = 'x'"), "[virtual_hand] 'stiffness' must be"),
        (
            lambda t: t.replace("velocity_cutoff = [50.0, 50.0,", "velocity_cutoff = [50.0,"),
            "'velocity_cutoff' must be 8 finite numbers",
        ),
        (
            lambda t: t.replace("baudrate = 3000000", "baudrate = 'fast'"),
            "[dynamixel] 'baudrate' must be int",
        ),
        (
            lambda t: t.replace("goal_current = [102, 2]", "goal_current = [102]"),
            "[dynamixel.address] 'goal_current' must be [address, size]",
        ),
        (lambda t: t.replace("position = 3\n", ""), "[dynamixel.operating_mode] lacks 'position'"),
        (
            lambda t: t.replace("table_size = 700", "table_size = 7.5"),
            "[dynamixel.emulator] 'table_size' must be int",
        ),
    ],
)
def test_malformed_configuration_gives_one_line_naming_the_file(robot_copy, edit, message):
    toml = robot_copy / "robot.toml"
    toml.write_text(edit(toml.read_text()))
    with pytest.raises(ConfigError) as info:
        load_robot(directory=robot_copy)
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(str(toml))
    assert message in text


def test_missing_configuration_file_names_it(robot_copy):
    (robot_copy / "robot.toml").unlink()
    with pytest.raises(ConfigError, match="robot.toml: file not found"):
        load_robot(directory=robot_copy)


def test_missing_profile_names_it():
    with pytest.raises(ConfigError, match="nonexistent.toml: file not found"):
        load_robot().load_profile("nonexistent")
