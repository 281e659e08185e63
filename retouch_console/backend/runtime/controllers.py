"""The controllers the runtime runs, by name, and the unilateral tracker that holds or eases a unit.

The control laws live in :mod:`retouch_console.backend.control`; this module only picks them by
mode name and feeds the unilateral controller one reference per tick.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control import ControlParams, ControlStep, TickResult, UnilateralController
from retouch_console.backend.control.types import UnitReading
from retouch_console.errors import ConfigError

KINDS = ("bilateral", "motion-copying", "retouch")


def make_controller(kind: str, params: ControlParams, *, alpha: float | None = None):
    """A fresh controller of the control core: "bilateral", "motion-copying" or "retouch"."""
    from retouch_console.backend import control

    if kind == "bilateral":
        return control.BilateralController(params)
    if kind == "motion-copying":
        return control.MotionCopyingController(params)
    if kind == "retouch":
        return control.RetouchController(params, params.alpha if alpha is None else alpha)
    raise ConfigError(f"unknown controller '{kind}' (known: {', '.join(KINDS)})")


class Tracker:
    """A unilateral controller (position PD + DOB) of one unit, fed one reference per tick.

    Holds the unit's pose, or eases it along a path, against gravity and friction; its RFOB
    still estimates what pushes the unit (the virtual hand on a held leader).
    """

    def __init__(self, params: ControlParams, unit: str) -> None:
        self.unit = unit
        self.controller = UnilateralController(params, unit)
        self._readings: dict[str, UnitReading] = {}  # the one reading of a tick (never kept)

    def reset(self, reading: UnitReading) -> None:
        """Start the observers at the unit's current angle (raises RefusedError if not finite)."""
        self.controller.reset({self.unit: reading})

    def step(self, reading: UnitReading, angle_ref: np.ndarray, velocity_ref: np.ndarray) -> TickResult:
        """One tick towards the reference angle [rad] and velocity [rad/s]."""
        return self.controller.result(self.control(reading, angle_ref, velocity_ref))

    def control(self, reading: UnitReading, angle_ref: np.ndarray, velocity_ref: np.ndarray) -> ControlStep:
        """The control path of :meth:`step` (its result: ``self.controller.result``). The
        references are the engine's own arrays, never written in place: a held unit's, the
        same two every tick, are not set again."""
        controller = self.controller
        if angle_ref is not controller.target_angle or velocity_ref is not controller.target_velocity:
            controller.set_target(angle_ref, velocity_ref)  # float arrays: kept as they are
        readings = self._readings
        readings[self.unit] = reading
        return controller.control(readings)


def load_params(
    config, profile: str | None = None, period: float | None = None
) -> tuple[ControlParams, str | None]:
    """The controllers' parameters, and a note when the default profile had to be replaced.

    profile None means [control].profile; when that profile's file does not exist yet (the
    simulated plant's profile is made by identification), the paper's profile is used instead
    and the note says so. A profile named explicitly must exist.
    """
    if profile is None and not config.profile_path(None).exists():
        note = (
            f"plant profile '{config.control.profile}' not found; using the paper's nominal model "
            "(run 'retouch-console identify --sim' for a better fit)"
        )
        return ControlParams.from_config(config, "paper", period=period), note
    return ControlParams.from_config(config, profile, period=period), None
