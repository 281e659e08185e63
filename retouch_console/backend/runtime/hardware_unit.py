"""A real arm as one of the rig's units: the plant, plus what the runtime shows of it.

A :class:`HardwareUnit` wraps a :class:`HardwareArm` so the engine drives it like a simulated
arm, and gives the published state what a simulated arm gives: link poses and the hand site,
here from forward kinematics of the measured angles on a MuJoCo model of the bare arm
(``mj_kinematics``, only when the state is published). It has no virtual hand: the operator
moves the real arm.

Torque off is sticky here: after :meth:`torque_off` the arm stays limp (torques are not sent)
until :meth:`resume`, so a safe stop's "off" phase never lets the servos catch the arm again.
After the arm stopped itself (a bus fault), :meth:`read` repeats its last reading so the rest
of the rig keeps running through the safe stop; the arm cannot resume without re-opening.
"""

from __future__ import annotations

from collections.abc import Mapping

import mujoco
import numpy as np

from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.plants.base import Plant
from retouch_console.backend.plants.hardware_arm import HardwareArm, open_hardware_units
from retouch_console.errors import HardwareError, RefusedError
from retouch_console.robot.description import build_arm_spec


class HardwareUnit(Plant):
    """The unit ``arm.name`` on the real arm ``arm`` (already started, holding its pose)."""

    def __init__(self, arm: HardwareArm) -> None:
        config = arm.config
        self.arm, self.config, self.n_joints, self.name = arm, config, config.n_joints, arm.name
        self.port = arm.driver.port_name
        self.model = build_arm_spec(config).compile()
        self._data = mujoco.MjData(self.model)

        def lookup(kind: mujoco.mjtObj, name: str) -> int:
            return int(mujoco.mj_name2id(self.model, kind, name))

        joint = mujoco.mjtObj.mjOBJ_JOINT
        self.qpos_adr = np.array([self.model.jnt_qposadr[lookup(joint, n)] for n in config.joint_names])
        self._mimics = [
            (
                self.model.jnt_qposadr[lookup(joint, j.name)],
                self.model.jnt_qposadr[lookup(joint, j.mimic.joint)],
                j.mimic.multiplier,
                j.mimic.offset,
            )
            for j in config.all_joints
            if j.mimic is not None
        ]
        self.hand_site = lookup(mujoco.mjtObj.mjOBJ_SITE, "hand")
        self.link_bodies = np.array([lookup(mujoco.mjtObj.mjOBJ_BODY, link.name) for link in config.links])
        self.link_names = tuple(link.name for link in config.links)
        self._last: UnitReading = arm.read()
        self._posed: np.ndarray | None = None
        self.off = False
        self.fault: str | None = None

    @property
    def backend(self) -> str:
        """'hardware PORT', for the status line."""
        return f"hardware {self.port}"

    # ------------------------------------------------------------------ Plant interface

    def read(self) -> UnitReading:
        """The arm's reading; after the arm stopped itself, its last one (raises once, then repeats)."""
        if self.fault is not None:
            return self._last
        try:
            self._last = self.arm.read()
        except HardwareError as exc:
            self.fault = str(exc)
            raise
        return self._last

    def apply(self, torque_ref: np.ndarray) -> None:
        """Send joint torques [N·m]; nothing while torque is off or after a fault."""
        if self.off or self.fault is not None:
            return
        try:
            self.arm.apply(torque_ref)
        except HardwareError as exc:
            self.fault = str(exc)
            raise

    def torque_off(self) -> None:
        """Torque off on every servo; it stays off until :meth:`resume`."""
        self.off = True
        self.arm.torque_off()

    def resume(self) -> None:
        """Drive the arm again after a torque off (it holds its pose first); refused after a fault."""
        if self.fault is not None:
            raise RefusedError(f"{self.fault}; restart to open the arm again")
        self.off = False

    def close(self) -> None:
        """Torque off and release the port."""
        self.off = True
        self.arm.close()

    # ------------------------------------------------------------------ what the state shows

    @property
    def angle(self) -> np.ndarray:
        """The last measured joint angles [rad]."""
        return np.array(self._last.angle, dtype=float)

    @property
    def data(self) -> mujoco.MjData:
        """The kinematic model posed at the last measured angles (link poses, the hand site)."""
        angle = self._last.angle
        if self._posed is None or not np.array_equal(angle, self._posed):
            self._data.qpos[self.qpos_adr] = angle
            for qpos, source, multiplier, offset in self._mimics:
                self._data.qpos[qpos] = multiplier * self._data.qpos[source] + offset
            mujoco.mj_kinematics(self.model, self._data)
            self._posed = np.array(angle, dtype=float)
        return self._data

    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The hand site's position [m] (3,) and rotation matrix (3, 3), from the measured angles."""
        data = self.data
        return data.site_xpos[self.hand_site].copy(), data.site_xmat[self.hand_site].reshape(3, 3).copy()

    def link_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every link's position [m] (n_links, 3) and quaternion (w, x, y, z) (n_links, 4)."""
        data = self.data
        return data.xpos[self.link_bodies].copy(), data.xquat[self.link_bodies].copy()


def open_units(config, ports: Mapping[str, str | None], **kwargs) -> dict[str, HardwareUnit]:
    """A started :class:`HardwareUnit` per unit given a port ({"follower": "/dev/ttyUSB1"}).

    kwargs go to :class:`HardwareArm` (e.g. latency_timer_ms). If one fails, those opened are
    closed again (torque off) and the error names the failing arm.
    """
    arms = open_hardware_units(config, dict(ports), **kwargs)
    units: dict[str, HardwareUnit] = {}
    try:
        for unit, arm in arms.items():
            units[unit] = HardwareUnit(arm)
    except BaseException:
        for arm in arms.values():
            arm.close()
        raise
    return units
