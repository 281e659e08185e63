"""The bus settings come from robot.toml: servos per joint and the [dynamixel] table."""

import dataclasses
import shutil

import pytest

from retouch_console.backend.dynamixel.settings import bus_settings
from retouch_console.errors import ConfigError
from retouch_console.robot import load_robot, robot_dir


def test_servos_follow_the_joints(config, bus):
    assert bus.ids == [j.servo.id for j in config.joints]
    assert [s.joint for s in bus.servos] == config.joint_names
    numbers = {m: facts.model_number for m, facts in config.dynamixel.models.items()}
    assert [s.model_number for s in bus.servos] == [numbers[j.servo.model] for j in config.joints]
    assert bus.reg("present_current").address + 10 == bus.reg("present_position").address + 4
    assert bus.name(5) == "servo ID 5 (elbow)"


def test_watchdog_in_units_of_20_ms(bus):
    assert bus.bus_watchdog_units * 20 == pytest.approx(bus.bus_watchdog_ms, abs=10)


def _loaded_without(robot_copy, line):
    """The robot of ``robot_copy`` with the first line starting with ``line`` left out."""
    toml = robot_copy / "robot.toml"
    text = toml.read_text()
    start = text.index("\n" + line) + 1
    toml.write_text(text[:start] + text[text.index("\n", start) + 1 :])
    return load_robot(directory=robot_copy)


def test_missing_table_and_keys_are_one_line_errors(config, tmp_path):
    with pytest.raises(ConfigError, match=r"lacks the \[dynamixel\] table"):
        bus_settings(dataclasses.replace(config, dynamixel=None))
    # the robot's loader reads [dynamixel]: a missing key is its one line naming the file
    for line, message in (("baudrate = ", "lacks 'baudrate'"), ("XM540-W270 = ", "XM540-W270' not in")):
        robot_copy = tmp_path / line.split()[0] / "crane_x7"
        shutil.copytree(robot_dir("crane_x7"), robot_copy)
        with pytest.raises(ConfigError, match=message) as info:
            _loaded_without(robot_copy, line)
        assert str(info.value).startswith(str(robot_copy / "robot.toml")) and "\n" not in str(info.value)
