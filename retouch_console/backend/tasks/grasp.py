"""Where a tube sits between the CRANE-X7's fingers: geometry read from the robot's description.

The arm grasps the tube with its hinge axis (the fingers' joint axis, the gripper's y) parallel to
the tube's axis: each finger's flat inner face then touches the tube along a line, and the two
faces form a V that holds the tube at a depth set by the finger angle. All lengths [m] and angles
[rad]; "depth" is the tube axis' distance from the hand along the gripper's z.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig


@dataclass(frozen=True)
class FingerGeometry:
    """Finger A in the gripper frame: pivot (x, z) [m]; inner face offset from the pivot along the
    finger's x [m] and the face's extent along the finger's z [m] (finger B is its mirror)."""

    pivot_x: float
    pivot_z: float
    face_x: float
    face_z_min: float
    face_z_max: float

    @classmethod
    def from_config(cls, config: RobotConfig) -> FingerGeometry:
        finger = config.joints[-1]
        link = next(link for link in config.links if link.name == finger.child)
        boxes = [g for g in link.geometry if g.shape == "box"]
        if not boxes or abs(finger.axis[1]) != 1.0:
            raise ConfigError(f"robot '{config.name}': finger '{link.name}' needs a box and a y hinge axis")
        box = boxes[0]
        inward = -math.copysign(1.0, finger.origin[0])
        return cls(
            pivot_x=finger.origin[0],
            pivot_z=finger.origin[2],
            face_x=box.xyz[0] + inward * box.size[0] / 2.0,
            face_z_min=box.xyz[2] - box.size[2] / 2.0,
            face_z_max=box.xyz[2] + box.size[2] / 2.0,
        )

    def tube_depth(self, angle: float, radius: float) -> float:
        """Depth [m] of a tube of ``radius`` [m] touching both faces at finger ``angle`` [rad] (> 0 open)."""
        s = math.sin(angle)
        if s <= 1e-6:
            raise ConfigError("finger angle must be open (> 0) to hold a tube")
        return self.pivot_z + (radius + abs(self.face_x) + self.pivot_x * math.cos(angle)) / s

    def contact_along_face(self, angle: float, radius: float) -> float:
        """Where [m] along the finger's z the face touches the tube (inside the face = a valid grasp)."""
        depth = self.tube_depth(angle, radius)
        c, s = math.cos(angle), math.sin(angle)
        px, pz = self.pivot_x + abs(self.face_x) * c, self.pivot_z + abs(self.face_x) * s
        qx, qz = -radius * c, depth - radius * s
        return (qx - px) * (-s) + (qz - pz) * c

    def angle_for_depth(self, depth: float, radius: float) -> float:
        """The finger angle [rad] at which a tube of ``radius`` at ``depth`` [m] touches both faces."""
        lo, hi = 1e-3, math.pi / 2.0
        if not self.tube_depth(hi, radius) <= depth <= self.tube_depth(lo, radius):
            raise ConfigError(f"no finger angle holds a tube at depth {depth:.3f} m")
        for _ in range(60):  # tube_depth decreases with the angle: bisection
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if self.tube_depth(mid, radius) > depth else (lo, mid)
        return 0.5 * (lo + hi)
