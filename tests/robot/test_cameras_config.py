"""``[cameras]`` of robot.toml is read by the robot's typed loader: a bad entry is one line."""

import shutil

import pytest

from retouch_console.errors import ConfigError
from retouch_console.robot import load_robot, robot_dir
from retouch_console.robot.cameras import NO_CAMERAS, load_cameras


def _robot_with(tmp_path, old: str, new: str):
    folder = tmp_path / "robot"
    shutil.copytree(robot_dir("crane_x7"), folder)
    toml = folder / "robot.toml"
    text = toml.read_text()
    assert old in text
    toml.write_text(text.replace(old, new, 1))
    return folder


def test_the_loader_reads_the_cameras():
    config = load_robot()
    assert config.cameras.names == ("scene", "wrist") and load_cameras(config) is config.cameras
    assert (config.cameras.rate, config.cameras.width, config.cameras.height) == (30.0, 320, 240)


@pytest.mark.parametrize(
    ("old", "new", "problem"),
    [
        ('mount = "world"', 'mount = "ceiling"', "'scene': mount must be world or hand"),
        ("rate = 30.0                    # Hz", "rate = -1.0 # Hz", "needs rate > 0 Hz"),
        ('name = "wrist"\nmount', 'name = "scene"\nmount', "names must be distinct identifiers"),
        ("fovy_deg = 45.0", 'fovy_deg = "wide"', "[cameras.camera[0]] 'fovy_deg' must be float"),
    ],
)
def test_a_bad_camera_is_one_line(tmp_path, old, new, problem):
    with pytest.raises(ConfigError) as caught:
        load_robot(directory=_robot_with(tmp_path, old, new))
    message = str(caught.value)
    assert problem in message and "robot.toml" in message and "\n" not in message


def test_no_table_no_cameras(tmp_path):
    folder = _robot_with(tmp_path, "[cameras]", "[unused_cameras]")
    text = (folder / "robot.toml").read_text().replace("[[cameras.camera]]", "[[unused_cameras.camera]]")
    (folder / "robot.toml").write_text(text)
    assert load_robot(directory=folder).cameras == NO_CAMERAS
