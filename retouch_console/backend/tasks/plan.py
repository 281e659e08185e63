"""The scripted transfer: key poses of the grasp point over time, and the hand poses they imply.

The grasp point is where the tube's axis sits between the fingers (its depth along the gripper's
z follows from the finger angle, :mod:`.grasp`). The gripper holds the tube with its hinge axis
vertical (gripper y = world z) and approaches each rack along the line from the arm's base to
the hole (gripper z = that direction, horizontal). Positions [m], angles [rad], times [s].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from retouch_console.backend.tasks.grasp import FingerGeometry
from retouch_console.backend.tasks.task_config import TASK_FILE, TubeTask
from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig, read_toml

PHASES = ("approach", "reach", "grasp", "lift", "carry", "align", "insert", "release", "retreat", "home")


@dataclass(frozen=True)
class Waypoints:
    """The hand's key poses: times (K,) [s], positions (K, 3) [m], quaternions (K, 4) (w, x, y, z),
    finger angles (K,) [rad] and the phase each key ends."""

    times: np.ndarray
    positions: np.ndarray
    quaternions: np.ndarray
    fingers: np.ndarray
    phases: tuple[str, ...]

    @property
    def duration(self) -> float:
        return float(self.times[-1])

    def phase_at(self, t: float) -> str:
        """The phase under way at time ``t`` [s]."""
        i = int(np.searchsorted(self.times, t, side="right"))
        return self.phases[min(i, len(self.phases) - 1)]


def hand_rotation(yaw: float) -> np.ndarray:
    """Gripper rotation (columns x, y, z in the world): z horizontal at ``yaw``, y up."""
    z = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    y = np.array([0.0, 0.0, 1.0])
    return np.column_stack([np.cross(y, z), y, z])


def _quat(rotation: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rotation).reshape(9))
    return q


class TransferPlan:
    """The demonstration's key poses (``[demonstration]`` of the task file), from and back to the
    hand's start pose (the robot's home)."""

    def __init__(self, config: RobotConfig, task: TubeTask, raw: dict | None = None) -> None:
        demo = (raw if raw is not None else read_toml(TASK_FILE)).get("demonstration")
        if not isinstance(demo, dict):
            raise ConfigError(f"{TASK_FILE}: lacks the [demonstration] table")
        self.task = task
        self.fingers = FingerGeometry.from_config(config)
        self.depth = self.fingers.tube_depth(float(demo["finger_grasp"]), task.tube_radius)
        self.times = [float(t) for t in demo["times"]]
        if len(self.times) != len(PHASES) or any(b <= a for a, b in zip([0.0, *self.times], self.times)):
            raise ConfigError(f"{TASK_FILE}: [demonstration] times must be {len(PHASES)} increasing values")
        start, target = task.start_xy(), task.target_xy()
        self.yaw_start = math.atan2(start[1] - task.base_pos[1], start[0] - task.base_pos[0])
        self.yaw_target = math.atan2(target[1] - task.base_pos[1], target[0] - task.base_pos[0])
        grasp_h, carry_h = float(demo["grasp_height"]), float(demo["carry_height"])
        # The tube stands on the desk (z = 0), so while held its bottom is grasp_h below the point.
        align_h = task.rack_height + float(demo["align_clearance"]) + grasp_h
        seat_h = float(demo["seat_clearance"]) + grasp_h
        back = float(demo["approach_distance"])
        self.finger_open, self.finger_squeeze = float(demo["finger_open"]), float(demo["finger_squeeze"])
        f_open, f_squeeze = self.finger_open, self.finger_squeeze
        ya, yb = self.yaw_start, self.yaw_target

        def at(xy, yaw, h, retreat=0.0):
            u = np.array([math.cos(yaw), math.sin(yaw)])
            p = np.asarray(xy) - retreat * u
            return np.array([p[0], p[1], h]), yaw

        # (grasp point, yaw), finger angle: the poses reached at the end of each phase but the last.
        self.keys = [
            (at(start, ya, grasp_h, back), f_open),  # approach
            (at(start, ya, grasp_h), f_open),  # reach
            (at(start, ya, grasp_h), f_squeeze),  # grasp
            (at(start, ya, carry_h), f_squeeze),  # lift
            (at(target, yb, carry_h), f_squeeze),  # carry
            (at(target, yb, align_h), f_squeeze),  # align
            (at(target, yb, seat_h), f_squeeze),  # insert
            (at(target, yb, seat_h), f_open),  # release
            (at(target, yb, seat_h, back), f_open),  # retreat
        ]

    @property
    def duration(self) -> float:
        return self.times[-1]

    def hand_pose(self, point: np.ndarray, yaw: float) -> tuple[np.ndarray, np.ndarray]:
        """Hand site position [m] and rotation that put the grasp point at ``point``."""
        rotation = hand_rotation(yaw)
        return point - self.depth * rotation[:, 2], rotation

    def waypoints(
        self, home_position: np.ndarray, home_rotation: np.ndarray, home_finger: float
    ) -> Waypoints:
        """The whole transfer from the hand's home pose back to it (time 0 = at home)."""
        positions, quats, fingers = [np.asarray(home_position, float)], [_quat(home_rotation)], [home_finger]
        for (point, yaw), finger in self.keys:
            pos, rot = self.hand_pose(point, yaw)
            positions.append(pos)
            quats.append(_quat(rot))
            fingers.append(finger)
        positions.append(np.asarray(home_position, float))
        quats.append(_quat(home_rotation))
        fingers.append(home_finger)
        return Waypoints(
            np.array([0.0, *self.times]),
            np.array(positions),
            np.array(quats),
            np.array(fingers),
            ("start", *PHASES),
        )
