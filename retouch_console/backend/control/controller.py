"""What the controllers share: reading the units, the observers, safety, building the result.

A controller has ``units`` (every unit it reads, in order) and ``driven`` (the units it sends a
torque to). A unit whose :class:`UnitReading` has ``reaction_torque`` set is a recording: its
angle, velocity and reaction torque are used as they are, without observers. Every driven unit
gets the pseudo-differentiator, DOB and RFOB of an :class:`ObserverBank` row.

Subclasses implement :meth:`Controller._law`: the torque references (m, n) of the driven units
(before the clamp) and the follower's command values, from the responses of this tick.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from retouch_console.backend.control.observer_bank import ObserverBank
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.safety import clamp, first_non_finite
from retouch_console.backend.control.types import CommandValues, TickResult, UnitResponse
from retouch_console.backend.plants.base import UnitReading
from retouch_console.errors import RefusedError


class Controller:
    """Base of the bilateral, motion-copying, ReTouch and unilateral controllers."""

    units: tuple[str, ...] = ()
    driven: tuple[str, ...] = ()

    def __init__(self, params: ControlParams) -> None:
        self.params = params
        self.n = params.n_joints
        self.bank = ObserverBank(params, len(self.driven))
        self._zero = np.zeros(self.n)
        self._recorded_units = tuple(u for u in self.units if u not in self.driven)
        self.ticks = 0

    # ------------------------------------------------------------------ public

    def reset(self, readings: Mapping[str, UnitReading]) -> None:
        """Initialise the observers at the driven units' current state (at rest unless a
        velocity is given); raises :class:`RefusedError` when a unit is missing or not finite."""
        self._check_units(readings)
        angle = np.array([readings[u].angle for u in self.driven], dtype=float)
        velocities = [readings[u].velocity for u in self.driven]
        velocity = None if any(v is None for v in velocities) else np.array(velocities, dtype=float)
        bad = first_non_finite({"angle": angle, "velocity": velocity})
        if bad is not None:
            raise RefusedError(f"cannot start the controller: a driven unit's {bad} is not finite")
        self.bank.reset(angle, velocity)
        self.ticks = 0

    def step(self, readings: Mapping[str, UnitReading]) -> TickResult:
        """One tick: observers, the control law, the clamp. Never raises on bad numbers."""
        missing = [u for u in self.units if u not in readings]
        if missing:
            return self._fault(readings, f"no reading from unit '{missing[0]}'")
        driven_angle = np.array([readings[u].angle for u in self.driven], dtype=float)
        recorded = {}
        for unit in self._recorded_units:
            r = readings[unit]
            if r.reaction_torque is None or r.velocity is None:
                return self._fault(
                    readings, f"unit '{unit}' must be a recording (velocity and reaction torque)"
                )
            recorded[unit] = r
        # one cheap test for the common case: a sum is finite only if every term is
        total = float(driven_angle.sum())
        for r in recorded.values():
            total += float(r.angle.sum()) + float(r.velocity.sum()) + float(r.reaction_torque.sum())
        extra = self._extra_inputs()
        for value in extra.values():
            total += float(np.sum(value))
        if not math.isfinite(total):
            checks: dict[str, np.ndarray | None] = {"driven angle": driven_angle}
            for unit, r in recorded.items():
                checks[f"{unit} angle"], checks[f"{unit} velocity"] = r.angle, r.velocity
                checks[f"{unit} reaction torque"] = r.reaction_torque
            checks.update(extra)
            bad = first_non_finite(checks) or "input out of range"
            return self._fault(readings, f"non-finite input: {bad}")
        bank = self.bank
        if not bank.ready:
            bank.reset(driven_angle)
        bank.update(driven_angle)
        torque, command = self._law(bank, recorded)
        if not np.isfinite(torque).all():
            return self._fault(readings, "non-finite torque reference (model or input out of range)")
        clamp(torque, self.params.torque_limit)
        bank.record_applied(torque)
        self.ticks += 1
        responses = {
            u: UnitResponse(bank.angle[i], bank.velocity[i], bank.reaction[i])
            for i, u in enumerate(self.driven)
        }
        for unit, r in recorded.items():
            responses[unit] = UnitResponse(r.angle, r.velocity, r.reaction_torque)
        return TickResult({u: torque[i] for i, u in enumerate(self.driven)}, responses, command)

    # ------------------------------------------------------------------ subclass hooks

    def _law(
        self, bank: ObserverBank, recorded: dict[str, UnitReading]
    ) -> tuple[np.ndarray, CommandValues]:  # pragma: no cover - abstract
        raise NotImplementedError

    def _extra_inputs(self) -> dict[str, np.ndarray | None]:
        """Further inputs to check for NaN/inf (a unilateral controller's target)."""
        return {}

    # ------------------------------------------------------------------ helpers

    def _check_units(self, readings: Mapping[str, UnitReading]) -> None:
        for unit in self.units:
            if unit not in readings:
                raise RefusedError(f"controller needs a reading from unit '{unit}'")

    def _fault(self, readings: Mapping[str, UnitReading], reason: str) -> TickResult:
        """Zero torque on every driven unit, and the reason. The observers keep their state."""
        torque = np.zeros((len(self.driven), self.n))
        self.bank.record_applied(torque)
        responses = {}
        for unit in self.units:
            r = readings.get(unit)
            angle = np.asarray(r.angle, dtype=float) if r is not None else self._zero
            velocity = r.velocity if r is not None and r.velocity is not None else self._zero
            reaction = r.reaction_torque if r is not None and r.reaction_torque is not None else self._zero
            responses[unit] = UnitResponse(
                angle, np.asarray(velocity, dtype=float), np.asarray(reaction, dtype=float)
            )
        command = CommandValues(self._zero.copy(), self._zero.copy(), self._zero.copy())
        return TickResult({u: torque[i] for i, u in enumerate(self.driven)}, responses, command, fault=reason)
