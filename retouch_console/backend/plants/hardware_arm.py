"""A real CRANE-X7 arm on a Dynamixel bus behind the :class:`Plant` interface.

Any unit (leader, follower, editor) can be this or a :class:`SimArm`: both are what the rig
calls on an arm (:class:`~retouch_console.backend.plants.base.RigArm`). One tick is
:meth:`HardwareArm.read` (one sync read of present current, velocity and position) then
:meth:`HardwareArm.apply` (one sync write of goal currents); time passes in the world, so the
caller keeps the 500 Hz clock.

Stale state never becomes torque: every :meth:`apply` must follow a fresh :meth:`read`. When a
tick's read fails (after the driver's one retry), :meth:`read` repeats the last good reading so
the caller's observers keep running, and the following :meth:`apply` sends zero current
whatever it is given; a second failed tick in a row, a hardware error or a joint beyond its
limits switches torque off and raises :class:`HardwareError` naming the servo (once: from then
on the arm repeats its last reading and stays limp, so the rest of the rig keeps running through
the safe stop; it cannot resume without re-opening). Torque also goes off on :meth:`close`, when
a ``with`` block ends by an exception or Ctrl-C, and at interpreter exit for an arm left open.

Torque off is sticky: after :meth:`torque_off` no torque is sent until :meth:`resume`, so a safe
stop's "off" phase never lets the servos catch the arm again. For the published state the arm
also gives what a simulated arm gives, link poses and the hand site, from forward kinematics of
the measured angles on a MuJoCo model of the bare arm (only when asked).
"""

from __future__ import annotations

import atexit
import weakref
from collections.abc import Mapping

import mujoco
import numpy as np

from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.dynamixel.driver import ServoArm, StartupReport
from retouch_console.backend.plants.base import Plant
from retouch_console.errors import HardwareError, RefusedError
from retouch_console.robot.config import RobotConfig
from retouch_console.robot.description import build_arm_spec

_OPEN: weakref.WeakSet[HardwareArm] = weakref.WeakSet()


@atexit.register
def _torque_off_at_exit() -> None:
    for arm in list(_OPEN):
        try:
            arm.close()
        except Exception:  # exiting: nothing left to tell
            pass


class HardwareArm(Plant):
    """The arm on serial ``port`` (a U2D2, or the bus emulator's pseudo-terminal).

    name: the unit's name in messages ('follower'); latency_timer_ms: the SDK's latency
    allowance [ms] (None = the adapter's own latency timer, else robot.toml's);
    report_velocity: put the servos' Present Velocity [rad/s] into readings (else None, and the
    controller differentiates the angle). Construction runs the start-up checks (raising
    :class:`HardwareError` with the fix) and holds the arm where it is.
    """

    simulated = False

    def __init__(
        self,
        config: RobotConfig,
        port: str,
        *,
        name: str = "arm",
        latency_timer_ms: float | None = None,
        report_velocity: bool = True,
        sysfs_root=None,
    ) -> None:
        self.config = config
        self.n_joints = config.n_joints
        self.period = config.control.period
        self.name = name
        self.report_velocity = report_velocity
        extra = {} if sysfs_root is None else {"sysfs_root": sysfs_root}
        self.driver = ServoArm(config, port, name=name, latency_timer_ms=latency_timer_ms, **extra)
        self.report: StartupReport = self.driver.start()
        _OPEN.add(self)
        self.port = port
        self.link_names = tuple(link.name for link in config.links)
        self._last: UnitReading | None = None
        self._fresh = False
        self.off = False  # torque off until resume()
        self.fault: str | None = None  # why the arm stopped itself (it repeats its last reading)
        self._kinematics: _Kinematics | None = None
        try:
            self.read()  # a first good reading, so a failed first tick has something to repeat
        except BaseException:
            self.close()
            raise
        self._fresh = False

    # ------------------------------------------------------------------ Plant interface

    @property
    def backend(self) -> str:
        """'hardware PORT', for the status line."""
        return f"hardware {self.port}"

    def read(self) -> UnitReading:
        """Present angles [rad], velocities [rad/s] and motor torques [N·m] (current × K_t).

        After the arm stopped itself: its last reading (the fault raised once, then repeats).
        """
        if self.fault is not None and self._last is not None:
            return self._last
        try:
            state = self.driver.read_tick()
        except HardwareError as exc:
            self.fault = str(exc)
            raise
        if state is None:
            self._fresh = False
            if self._last is None:
                raise HardwareError(f"{self.name}: the first read of the arm failed")
            return self._last
        self._last = UnitReading(
            angle=state.angle,
            velocity=state.velocity if self.report_velocity else None,
            motor_torque=state.torque,
        )
        self._fresh = True
        return self._last

    def apply(self, torque_ref: np.ndarray) -> None:
        """Send joint torques [N·m] as goal currents; zero current unless the last read was fresh.

        Nothing is sent while torque is off (until :meth:`resume`) or after the arm stopped itself.
        """
        if self.off or self.fault is not None:
            return
        torque = np.asarray(torque_ref, dtype=float)
        if torque.shape != (self.n_joints,):
            raise HardwareError(
                f"{self.name}: torque must have {self.n_joints} values, got shape {torque.shape}"
            )
        fresh, self._fresh = self._fresh, False
        try:
            self.driver.write_tick(torque if fresh else None)
        except HardwareError as exc:
            self.fault = str(exc)
            raise

    def torque_off(self) -> None:
        """Torque off on every servo (the arm goes limp: support it); it stays off until :meth:`resume`."""
        self.off = True
        self.driver.torque_off()

    def resume(self) -> None:
        """Drive the arm again after a torque off (it holds its pose first); refused after a fault."""
        if self.fault is not None:
            raise RefusedError(f"{self.fault}; restart to open the arm again")
        self.off = False

    def close(self) -> None:
        """Torque off and release the port."""
        self.off = True
        _OPEN.discard(self)
        self.driver.close()

    def __enter__(self) -> HardwareArm:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------------ extras

    @property
    def stop_reason(self) -> str | None:
        """Why the arm stopped itself (None while running)."""
        return self.driver.stop_reason

    # ------------------------------------------------------------------ what the state shows

    @property
    def angle(self) -> np.ndarray:
        """The last measured joint angles [rad]."""
        return np.array(self._last.angle, dtype=float)

    @property
    def _posed(self) -> _Kinematics:
        if self._kinematics is None:
            self._kinematics = _Kinematics(self.config)
        self._kinematics.pose(self._last.angle)
        return self._kinematics

    @property
    def data(self) -> mujoco.MjData:
        """The kinematic model posed at the last measured angles (link poses, the hand site)."""
        return self._posed.data

    @property
    def link_bodies(self) -> np.ndarray:
        """The links' body ids in :attr:`data`, in the robot's link order."""
        return self._posed.link_bodies

    @property
    def hand_site(self) -> int:
        """The hand site's id in :attr:`data`."""
        return self._posed.hand_site

    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The hand site's position [m] (3,) and rotation matrix (3, 3), from the measured angles."""
        k = self._posed
        return k.data.site_xpos[k.hand_site].copy(), k.data.site_xmat[k.hand_site].reshape(3, 3).copy()

    def link_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Every link's position [m] (n_links, 3) and quaternion (w, x, y, z) (n_links, 4)."""
        k = self._posed
        return k.data.xpos[k.link_bodies].copy(), k.data.xquat[k.link_bodies].copy()


class _Kinematics:
    """A MuJoCo model of the bare arm, posed at measured angles (``mj_kinematics`` only)."""

    def __init__(self, config: RobotConfig) -> None:
        self.model = build_arm_spec(config).compile()
        self.data = mujoco.MjData(self.model)

        def lookup(kind: mujoco.mjtObj, name: str) -> int:
            return int(mujoco.mj_name2id(self.model, kind, name))

        joint = mujoco.mjtObj.mjOBJ_JOINT
        self.qpos_adr = np.array([self.model.jnt_qposadr[lookup(joint, n)] for n in config.joint_names])
        self.mimics = [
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
        self.posed: np.ndarray | None = None

    def pose(self, angle: np.ndarray) -> None:
        """Pose the model at ``angle`` [rad] (n_joints,), unless it is posed there already."""
        if self.posed is not None and np.array_equal(angle, self.posed):
            return
        self.data.qpos[self.qpos_adr] = angle
        for qpos, source, multiplier, offset in self.mimics:
            self.data.qpos[qpos] = multiplier * self.data.qpos[source] + offset
        mujoco.mj_kinematics(self.model, self.data)
        self.posed = np.array(angle, dtype=float)


UNITS = ("leader", "follower", "editor")


def open_hardware_units(
    config: RobotConfig, ports: Mapping[str, str | None], **kwargs
) -> dict[str, HardwareArm]:
    """A started :class:`HardwareArm` per unit given a port (``{"follower": "/dev/ttyUSB1"}``);
    units without one are left to the simulation. If one arm fails its checks, the arms
    already opened are closed again and the error names the failing one."""
    opened: dict[str, HardwareArm] = {}
    try:
        for unit, port in ports.items():
            if unit not in UNITS:
                raise HardwareError(f"unknown unit '{unit}' (known: {', '.join(UNITS)})")
            if port:
                opened[unit] = HardwareArm(config, port, name=unit, **kwargs)
    except BaseException:
        for arm in opened.values():
            arm.close()
        raise
    return opened
