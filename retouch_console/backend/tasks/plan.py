"""The scripted transfer: key poses of the grasp point over time, and the hand poses they imply.

The grasp point is where the tube's axis sits between the fingers (its depth along the gripper's
z follows from the finger angle, :mod:`.grasp`). The gripper holds the tube with its hinge axis
vertical (gripper y = world z) and approaches each rack along the line from the arm's base to
the hole (gripper z = that direction, horizontal). Positions [m], angles [rad], times [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from retouch_console.backend.tasks.grasp import FingerGeometry
from retouch_console.backend.tasks.task_config import TASK_FILE, TubeTask
from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig, read_toml

PHASES = ("approach", "reach", "grasp", "lift", "carry", "align", "insert", "release", "retreat", "home")


@dataclass(frozen=True)
class KeyPose:
    """Grasp point (3,) [m], approach yaw [rad] and finger angle [rad], reached at ``time`` [s]."""

    time: float
    point: np.ndarray
    yaw: float
    finger: float
    phase: str


def hand_rotation(yaw: float) -> np.ndarray:
    """Gripper rotation (columns x, y, z in the world): z horizontal at ``yaw``, y up."""
    z = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    y = np.array([0.0, 0.0, 1.0])
    return np.column_stack([np.cross(y, z), y, z])


def min_jerk(s: float) -> float:
    """Minimum-jerk easing of s ∈ [0, 1]: zero velocity and acceleration at both ends."""
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


class TransferPlan:
    """The demonstration's key poses (from ``[demonstration]`` of the task file) and sampling."""

    def __init__(self, config: RobotConfig, task: TubeTask, raw: dict | None = None) -> None:
        demo = (raw if raw is not None else read_toml(TASK_FILE)).get("demonstration")
        if not isinstance(demo, dict):
            raise ConfigError(f"{TASK_FILE}: lacks the [demonstration] table")
        self.task = task
        self.fingers = FingerGeometry.from_config(config)
        self.depth = self.fingers.tube_depth(float(demo["finger_grasp"]), task.tube_radius)
        times = [float(t) for t in demo["times"]]
        if len(times) != len(PHASES) or any(b <= a for a, b in zip([0.0, *times], times)):
            raise ConfigError(f"{TASK_FILE}: [demonstration] times must be {len(PHASES)} increasing values")
        start, target = task.start_xy(), task.target_xy()
        yaw_a = math.atan2(start[1] - task.base_pos[1], start[0] - task.base_pos[0])
        yaw_b = math.atan2(target[1] - task.base_pos[1], target[0] - task.base_pos[0])
        home = np.array([float(v) for v in demo["home"]])
        grasp_h, carry_h = float(demo["grasp_height"]), float(demo["carry_height"])
        # The tube stands on the desk (z = 0), so while held its bottom is this far below the point.
        above_bottom = grasp_h
        align_h = task.rack_height + float(demo["align_clearance"]) + above_bottom
        seat_h = float(demo["seat_clearance"]) + above_bottom
        back = float(demo["approach_distance"])
        f_open, f_squeeze = float(demo["finger_open"]), float(demo["finger_squeeze"])

        def at(xy, yaw, h, retreat=0.0):
            u = np.array([math.cos(yaw), math.sin(yaw)])
            p = np.asarray(xy) - retreat * u
            return np.array([p[0], p[1], h])

        poses = [
            (home, 0.0, f_open),
            (at(start, yaw_a, grasp_h, back), yaw_a, f_open),  # approach
            (at(start, yaw_a, grasp_h), yaw_a, f_open),  # reach
            (at(start, yaw_a, grasp_h), yaw_a, f_squeeze),  # grasp
            (at(start, yaw_a, carry_h), yaw_a, f_squeeze),  # lift
            (at(target, yaw_b, carry_h), yaw_b, f_squeeze),  # carry
            (at(target, yaw_b, align_h), yaw_b, f_squeeze),  # align
            (at(target, yaw_b, seat_h), yaw_b, f_squeeze),  # insert
            (at(target, yaw_b, seat_h), yaw_b, f_open),  # release
            (at(target, yaw_b, seat_h, back), yaw_b, f_open),  # retreat
            (home, 0.0, f_open),  # home
        ]
        self.keys = [KeyPose(0.0, poses[0][0], poses[0][1], poses[0][2], "start")] + [
            KeyPose(t, p, y, f, name) for t, (p, y, f), name in zip(times, poses[1:], PHASES)
        ]
        self.duration = times[-1]

    def sample(self, t: float) -> tuple[np.ndarray, float, float, str]:
        """Grasp point [m], yaw [rad], finger angle [rad] and the phase's name at time ``t`` [s]."""
        keys = self.keys
        if t >= keys[-1].time:
            k = keys[-1]
            return k.point.copy(), k.yaw, k.finger, k.phase
        i = next(i for i in range(1, len(keys)) if t < keys[i].time)
        a, b = keys[i - 1], keys[i]
        s = min_jerk((t - a.time) / (b.time - a.time))
        return (
            a.point + s * (b.point - a.point),
            a.yaw + s * (b.yaw - a.yaw),
            a.finger + s * (b.finger - a.finger),
            b.phase,
        )

    def hand_target(self, t: float) -> tuple[np.ndarray, np.ndarray, float, str]:
        """The hand site's position [m], rotation (3, 3), finger angle [rad] and phase at ``t`` [s]."""
        point, yaw, finger, phase = self.sample(t)
        rotation = hand_rotation(yaw)
        return point - self.depth * rotation[:, 2], rotation, finger, phase
