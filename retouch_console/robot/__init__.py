"""The robot's description and configuration, read from ``robots/<name>/``."""

from retouch_console.robot.config import JointConfig, RobotConfig, load_robot
from retouch_console.robot.paths import robot_dir

__all__ = ["JointConfig", "RobotConfig", "load_robot", "robot_dir"]
