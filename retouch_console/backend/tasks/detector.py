"""The success detector of the test-tube transfer, with the paper's failure classes.

Judged on the tube's final pose (after the motion and a settling time) and on what happened on
the way (was it ever lifted out of the start rack?). The thresholds are in ``[success]`` of the
task file and in docs/evaluation.md. Lengths [m], angles [rad].

Order of the checks, first match wins:
1. **missed**: the tube's bottom never rose ``lift_height`` above where it started.
2. **dropped**: the tube lies (tilt beyond ``lying_tilt``).
3. **wrong position**: upright, but its axis does not pass through the target hole's mouth (a
   circle of the hole's radius at the rack's top face): put down beside the hole, on the rack,
   on the desk, or into another hole.
4. **not inserted**: through the target's mouth, but its bottom above ``seat_height`` (it hangs
   in the top plate instead of standing in the base plate's seat).
5. **inserted at an angle**: seated, but tilted beyond ``max_tilt``.
6. otherwise **success**.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from retouch_console.backend.tasks.task_config import TubeTask

SUCCESS = "success"
MISSED = "missed"
DROPPED = "dropped"
WRONG_POSITION = "wrong position"
NOT_INSERTED = "not inserted"
AT_AN_ANGLE = "inserted at an angle"
OUTCOMES = (SUCCESS, MISSED, DROPPED, WRONG_POSITION, NOT_INSERTED, AT_AN_ANGLE)


@dataclass(frozen=True)
class TubePose:
    """The tube's centre (3,) [m] and axis (3,) (unit, either direction) in the world."""

    center: np.ndarray
    axis: np.ndarray

    @classmethod
    def from_matrix(cls, center: np.ndarray, rotation: np.ndarray) -> TubePose:
        """From the tube body's position and rotation matrix (its axis is the body's z)."""
        return cls(np.asarray(center, dtype=float), np.asarray(rotation, dtype=float).reshape(3, 3)[:, 2])


@dataclass(frozen=True)
class Verdict:
    """The outcome (one of :data:`OUTCOMES`) and the figures it was judged on."""

    outcome: str
    tilt: float  # rad, axis from vertical
    bottom_height: float  # m, lowest point of the tube above the desk
    offset: float  # m, axis from the target hole's centre at the rack's top face
    hole: str | None  # "A1"-style name of the hole whose mouth the axis passes, if any

    @property
    def success(self) -> bool:
        return self.outcome == SUCCESS


def tilt_of(axis: np.ndarray) -> float:
    """Angle [rad] of an axis from vertical (either direction)."""
    axis = np.asarray(axis, dtype=float)
    return math.acos(min(1.0, abs(axis[2]) / float(np.linalg.norm(axis))))


def bottom_height(task: TubeTask, pose: TubePose) -> float:
    """Height [m] of the tube's lowest point above the desk (a capsule: round ends)."""
    axis = pose.axis / np.linalg.norm(pose.axis)
    half = task.tube_length / 2.0 - task.tube_radius
    return float(pose.center[2] - abs(axis[2]) * half - task.tube_radius)


def top_height(task: TubeTask, pose: TubePose) -> float:
    """Height [m] of the tube's upper end's centre (the top of its axis) above the desk."""
    axis = pose.axis / np.linalg.norm(pose.axis)
    return float(pose.center[2] + abs(axis[2]) * (task.tube_length / 2.0 - task.tube_radius))


def axis_at_height(pose: TubePose, z: float) -> np.ndarray:
    """(x, y) [m] where the tube's axis (a line) crosses height ``z`` [m]."""
    axis = pose.axis / np.linalg.norm(pose.axis)
    if abs(axis[2]) < 1e-9:
        return pose.center[:2].copy()
    return pose.center[:2] + axis[:2] * (z - pose.center[2]) / axis[2]


def hole_at_mouth(task: TubeTask, pose: TubePose) -> tuple[str | None, float]:
    """The hole whose mouth (top face, hole radius) the tube's axis passes, and the axis' distance
    [m] from the target hole's centre there."""
    at_top = axis_at_height(pose, task.rack_height)
    offset = float(np.linalg.norm(at_top - task.target_xy()))
    for rack in task.racks:
        for index, xy in enumerate(task.hole_centers(rack)):
            if np.linalg.norm(at_top - xy) <= task.hole_diameter / 2.0:
                return f"{rack}{index}", offset
    return None, offset


def judge(task: TubeTask, pose: TubePose, *, lifted: bool) -> Verdict:
    """Classify a final tube pose; ``lifted``: the tube's bottom rose ``lift_height`` on the way."""
    tilt = tilt_of(pose.axis)
    bottom = bottom_height(task, pose)
    hole, offset = hole_at_mouth(task, pose)
    target = f"{task.target_rack}{task.target_hole}"
    if not lifted:
        outcome = MISSED
    elif tilt > task.lying_tilt:
        outcome = DROPPED
    elif hole != target:
        outcome = WRONG_POSITION
    elif bottom > task.seat_height:
        outcome = NOT_INSERTED
    elif tilt > task.max_tilt:
        outcome = AT_AN_ANGLE
    else:
        outcome = SUCCESS
    return Verdict(outcome, tilt, bottom, offset, hole)
