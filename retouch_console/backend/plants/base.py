"""The one interface every unit implements: a simulated arm, a Dynamixel arm, a recording.

A tick, from the runtime's side::

    reading = plant.read()          # what the unit's sensors say now
    ...controller computes torque_ref from the readings of all units...
    plant.apply(torque_ref)         # command the motors and advance one control period

A simulated plant steps its physics inside :meth:`Plant.apply`; a hardware plant writes goal
currents (time passes in the real world); a recorded leader ignores the torque and moves to its
next row. Arrays have shape ``(n_joints,)`` in the robot's joint order.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Protocol

import mujoco
import numpy as np

from retouch_console.backend.control.types import UnitReading


class Plant(ABC):
    """A unit of the multilateral system. Subclasses implement :meth:`read` and :meth:`apply`."""

    #: Number of controlled joints.
    n_joints: int = 8
    #: Control period [s] this plant advances per :meth:`apply`.
    period: float = 0.002
    #: Why the unit cannot go on (a leader whose prediction is unusable), else None: the
    #: engine turns it into a safe stop after the tick.
    fault: str | None = None

    @abstractmethod
    def read(self) -> UnitReading:
        """The unit's sensor values now."""

    @abstractmethod
    def apply(self, torque_ref: np.ndarray) -> None:
        """Command joint torques [N·m] for the next control period, and advance by it."""

    def torque_off(self) -> None:
        """Remove all motor torque (safe stop, exit). Default: nothing to switch off."""
        return None

    def resume(self) -> None:
        """Take torque commands again after :meth:`torque_off`. Default: nothing to switch on."""
        return None

    def close(self) -> None:
        """Release the device. Default: switch torque off."""
        self.torque_off()


class RigArm(Protocol):
    """What the rig and the loop call on a unit's arm, simulated (``SimArm``) or real (``HardwareArm``).

    simulated: the arm is physics (it has a virtual hand and a scene; nothing real moves);
    backend: "simulation" or "hardware PORT", for the status line. ``data`` is a MuJoCo state
    posed where the arm is (link poses at ``link_bodies``, in the order of ``link_names``; the
    hand site at ``hand_site``).
    """

    simulated: bool
    n_joints: int
    link_names: tuple[str, ...]

    @property
    def backend(self) -> str: ...
    @property
    def angle(self) -> np.ndarray: ...
    @property
    def data(self) -> mujoco.MjData: ...
    @property
    def link_bodies(self) -> np.ndarray: ...
    @property
    def hand_site(self) -> int: ...

    def read(self) -> UnitReading: ...
    def apply(self, torque_ref: np.ndarray) -> None: ...
    def torque_off(self) -> None: ...
    def resume(self) -> None: ...
    def close(self) -> None: ...
    def hand_pose(self) -> tuple[np.ndarray, np.ndarray]: ...
    def link_poses(self) -> tuple[np.ndarray, np.ndarray]: ...
