"""A real CRANE-X7 arm on a Dynamixel bus behind the :class:`Plant` interface.

Any unit (leader, follower, editor) can be this or a :class:`SimArm`; the runtime cannot tell
them apart. One tick is :meth:`HardwareArm.read` (one sync read of present current, velocity and
position) then :meth:`HardwareArm.apply` (one sync write of goal currents); time passes in the
world, so the caller keeps the 500 Hz clock.

Stale state never becomes torque: every :meth:`apply` must follow a fresh :meth:`read`. When a
tick's read fails (after the driver's one retry), :meth:`read` repeats the last good reading so
the caller's observers keep running, and the following :meth:`apply` sends zero current
whatever it is given; a second failed tick in a row, a hardware error or a joint beyond its
limits switches torque off and raises :class:`HardwareError` naming the servo. Torque also goes
off on :meth:`close`, when a ``with`` block ends by an exception or Ctrl-C, and at interpreter
exit for an arm left open.
"""

from __future__ import annotations

import atexit
import weakref

import numpy as np

from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.dynamixel.driver import ServoArm, StartupReport
from retouch_console.backend.plants.base import Plant
from retouch_console.errors import HardwareError
from retouch_console.robot.config import RobotConfig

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
        self._last: UnitReading | None = None
        self._fresh = False
        try:
            self.read()  # a first good reading, so a failed first tick has something to repeat
        except BaseException:
            self.close()
            raise
        self._fresh = False

    # ------------------------------------------------------------------ Plant interface

    def read(self) -> UnitReading:
        """Present angles [rad], velocities [rad/s] and motor torques [N·m] (current × K_t)."""
        state = self.driver.read_tick()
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
        """Send joint torques [N·m] as goal currents; zero current unless the last read was fresh."""
        torque = np.asarray(torque_ref, dtype=float)
        if torque.shape != (self.n_joints,):
            raise HardwareError(
                f"{self.name}: torque must have {self.n_joints} values, got shape {torque.shape}"
            )
        self.driver.write_tick(torque if self._fresh else None)
        self._fresh = False

    def torque_off(self) -> None:
        """Torque off on every servo (the arm goes limp: support it)."""
        self.driver.torque_off()

    def close(self) -> None:
        """Torque off and release the port."""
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


UNITS = ("leader", "follower", "editor")


def open_hardware_units(
    config: RobotConfig, ports: dict[str, str | None], **kwargs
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
