"""Unilateral control: one driven unit tracks a given trajectory by position PD + DOB.

    τ_ref = J (K_p (θ_cmd − θ) + K_d (θ̇_cmd − θ̇) + θ̈_cmd) + τ̂_dis

The full PD (no 1/2: there is no second unit) on the DOB's acceleration-controlled joint, with an
optional acceleration feed-forward. Used to excite a plant for identification and to ease a unit
into a recording's first pose. Set the target of each tick with :meth:`set_target` before
:meth:`step`; until then the unit holds the pose it had at :meth:`reset`.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control import tick as kernels
from retouch_console.backend.control.controller import Controller
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.types import CommandValues, UnitReading


class UnilateralController(Controller):
    """Position PD + DOB for one unit (default name "follower"; the law: :func:`.laws.unilateral_law`)."""

    kind = kernels.UNILATERAL
    extra_rows = 3  # target angle, velocity, acceleration

    def __init__(self, params: ControlParams, unit: str = "follower") -> None:
        self.units = (unit,)
        self.driven = (unit,)
        super().__init__(params)
        self.target_angle: np.ndarray | None = None
        self.target_velocity = self._zero
        self.target_acceleration = self._zero
        self._written: tuple | None = None  # the target whose rows the tick's inputs hold

    def reset(self, readings) -> None:
        super().reset(readings)
        self.target_angle = self.bank.angle[0].copy()
        self.target_velocity = self._zero
        self.target_acceleration = self._zero

    def set_target(
        self, angle: np.ndarray, velocity: np.ndarray | None = None, acceleration: np.ndarray | None = None
    ) -> None:
        """The trajectory's point for the next tick: θ [rad], θ̇ [rad/s], θ̈ [rad/s²] (n,) each."""
        self.target_angle = np.asarray(angle, dtype=float)
        self.target_velocity = self._zero if velocity is None else np.asarray(velocity, dtype=float)
        self.target_acceleration = (
            self._zero if acceleration is None else np.asarray(acceleration, dtype=float)
        )
        self._written = None  # written at the next tick, even if the same arrays were set again

    def _extra_inputs(self) -> dict[str, np.ndarray | None]:
        return {
            "target angle": self.target_angle,
            "target velocity": self.target_velocity,
            "target acceleration": self.target_acceleration,
        }

    def _fill_extra(self, inputs: np.ndarray, row: int) -> str | None:
        # the rows of _extra_inputs, written without building its dict, and only for a new
        # target: a held unit's stays in its rows from tick to tick
        angle, velocity, acceleration = self.target_angle, self.target_velocity, self.target_acceleration
        written = self._written
        if (
            written is not None
            and angle is written[0]
            and velocity is written[1]
            and acceleration is written[2]
        ):
            return None
        try:
            inputs[row] = inputs[0] if angle is None else angle  # no target yet: hold (_held)
        except (TypeError, ValueError):
            return "target angle"
        try:
            inputs[row + 1] = velocity
        except (TypeError, ValueError):
            return "target velocity"
        try:
            inputs[row + 2] = acceleration
        except (TypeError, ValueError):
            return "target acceleration"
        if angle is not None:
            self._written = (angle, velocity, acceleration)
        return None

    def _held(self):
        if self.target_angle is None:  # stepped before reset and without a target: it held this angle
            self.target_angle = self.bank.angle[0].copy()
        return self.target_angle, self.target_velocity

    def _command(self, views: list[np.ndarray], recorded: dict[str, UnitReading], held) -> CommandValues:
        angle, velocity = held
        return CommandValues(angle, velocity, self._zero)
