"""What the controllers share: reading the units, the observers, safety, building the result.

A controller has ``units`` (every unit it reads, in order) and ``driven`` (the units it sends a
torque to). A unit whose :class:`UnitReading` has ``reaction_torque`` set is a recording: its
angle, velocity and reaction torque are used as they are, without observers. Every driven unit
gets the pseudo-differentiator, DOB and RFOB of an :class:`ObserverBank` row.

Subclasses implement :meth:`Controller._law`: the torque references (m, n) of the driven units
(before the clamp) and the follower's command values, from the responses of this tick.

Two paths compute the same tick. Where numba imports (and ``RETOUCH_NO_JIT`` is not 1), one
compiled call does the observers, the nominal model, the law and the clamp
(:mod:`.compiled`; a subclass names its law by ``kind`` and builds its command values in
:meth:`Controller._command`); else the numpy path below runs, which is also the reference.

Per-tick cost of the numpy path: the gains are kept pre-scaled and broadcast to (m, n)
(:class:`Gains`), finiteness is tested on one Python-float sum per input (a NaN or inf anywhere
makes the sum non-finite; only then are the inputs searched), and the clamp is
``minimum(maximum(·))`` in place.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from retouch_console.backend.control import compiled
from retouch_console.backend.control.observer_bank import ObserverBank
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.safety import first_non_finite
from retouch_console.backend.control.types import CommandValues, TickResult, UnitReading, UnitResponse
from retouch_console.errors import RefusedError


def _total(value) -> float:
    """Sum of an input's values as a Python float (non-finite iff a value is NaN/inf, or the sum
    overflows). ``ndarray.sum`` costs several times more than ``sum(tolist())`` on 8 values."""
    if type(value) is np.ndarray and value.ndim == 1:
        return sum(value.tolist())
    return float(np.sum(value))


@dataclass(frozen=True)
class Gains:
    """The laws' gains for m driven units, pre-scaled and broadcast to (m, n) once.

    kp_half, kd_half [1/s², 1/s]: ½ K_p and ½ K_d (the position controller's J/2 share; scaling by
    ½ is exact, so J (½K_p e + ½K_d ė) equals ½J (K_p e + K_d ė) bit for bit); kp, kd: the full
    gains (unilateral control); kf [-] (n,); lower, upper [N·m]: the clamp's bounds.
    """

    kp: np.ndarray
    kd: np.ndarray
    kp_half: np.ndarray
    kd_half: np.ndarray
    kf: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    @classmethod
    def of(cls, params: ControlParams, count: int) -> Gains:
        shape = (count, params.n_joints)

        def full(value: np.ndarray) -> np.ndarray:
            return np.ascontiguousarray(np.broadcast_to(value, shape))

        return cls(
            kp=full(params.kp),
            kd=full(params.kd),
            kp_half=full(0.5 * params.kp),
            kd_half=full(0.5 * params.kd),
            kf=params.kf,
            lower=full(-params.torque_limit),
            upper=full(params.torque_limit),
        )


class Controller:
    """Base of the bilateral, motion-copying, ReTouch and unilateral controllers."""

    units: tuple[str, ...] = ()
    driven: tuple[str, ...] = ()
    #: the compiled kernel's law (compiled.BILATERAL, COPY, RETOUCH, UNILATERAL)
    kind: int = -1
    #: how many rows :meth:`_extra_inputs` gives (the compiled kernel's input rows)
    extra_rows: int = 0

    def __init__(self, params: ControlParams) -> None:
        self.params = params
        self.n = params.n_joints
        self._recorded_units = tuple(u for u in self.units if u not in self.driven)
        #: True when ticks run compiled (decided at construction: see :func:`compiled.enabled`)
        self.compiled = compiled.enabled()
        if self.compiled:
            extra = 3 * len(self._recorded_units) + self.extra_rows
            self.bank = compiled.CompiledBank(params, len(self.driven), extra, self.kind)
        else:
            self.bank = ObserverBank(params, len(self.driven))
        self.gains = Gains.of(params, len(self.driven))
        self._zero = np.zeros(self.n)
        self._zero.flags.writeable = False  # handed out in results (shared, never written)
        self._rows = tuple(enumerate(self.driven))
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
        if self.compiled:
            return self._step_compiled(readings)
        try:
            driven_angle = np.array([readings[u].angle for u in self.driven], dtype=float)
            recorded = {u: readings[u] for u in self._recorded_units}
        except KeyError:
            missing = [u for u in self.units if u not in readings]
            return self._fault(readings, f"no reading from unit '{missing[0]}'")
        # one cheap test for the common case: a sum is finite only if every term is
        total = sum(driven_angle.ravel().tolist())
        for unit, r in recorded.items():
            if r.reaction_torque is None or r.velocity is None:
                return self._fault(
                    readings, f"unit '{unit}' must be a recording (velocity and reaction torque)"
                )
            total += _total(r.angle) + _total(r.velocity) + _total(r.reaction_torque)
        extra = self._extra_inputs()
        for value in extra.values():
            if value is not None:  # a unilateral controller without a target yet holds (its _law)
                total += _total(value)
        if not math.isfinite(total):
            return self._input_fault(readings, driven_angle, recorded, extra)
        bank = self.bank
        if not bank.ready:
            bank.reset(driven_angle)
        bank.update(driven_angle)
        torque, command = self._law(bank, recorded)
        if not math.isfinite(sum(torque.ravel().tolist())) and not np.isfinite(torque).all():
            return self._fault(readings, "non-finite torque reference (model or input out of range)")
        g = self.gains
        np.minimum(np.maximum(torque, g.lower, out=torque), g.upper, out=torque)  # the clamp
        bank.record_applied(torque)
        self.ticks += 1
        angle, velocity, reaction = bank.angle, bank.velocity, bank.reaction
        responses = {u: UnitResponse(angle[i], velocity[i], reaction[i]) for i, u in self._rows}
        for unit, r in recorded.items():
            responses[unit] = UnitResponse(r.angle, r.velocity, r.reaction_torque)
        return TickResult({u: torque[i] for i, u in self._rows}, responses, command)

    def _step_compiled(self, readings: Mapping[str, UnitReading]) -> TickResult:
        """:meth:`step` as one compiled call (same checks, same faults, same numbers)."""
        bank = self.bank
        inputs = bank.inputs
        try:
            for i, unit in self._rows:
                inputs[i] = readings[unit].angle
            recorded = {u: readings[u] for u in self._recorded_units}
        except KeyError:
            missing = [u for u in self.units if u not in readings]
            return self._fault(readings, f"no reading from unit '{missing[0]}'")
        except (TypeError, ValueError):
            return self._fault(readings, f"a driven unit's angle is not {self.n} numbers")
        row = len(self._rows)
        for unit, r in recorded.items():
            if r.reaction_torque is None or r.velocity is None:
                return self._fault(
                    readings, f"unit '{unit}' must be a recording (velocity and reaction torque)"
                )
            try:
                inputs[row], inputs[row + 1], inputs[row + 2] = r.angle, r.velocity, r.reaction_torque
            except (TypeError, ValueError):
                return self._fault(readings, f"unit '{unit}': a recorded row is not {self.n} numbers")
            row += 3
        extra = self._extra_inputs()
        for name, value in extra.items():
            try:
                inputs[row] = inputs[0] if value is None else value  # no target yet: hold (_command)
            except (TypeError, ValueError):
                return self._fault(readings, f"{name} is not {self.n} numbers")
            row += 1
        if not bank.ready and np.isfinite(inputs).all():
            bank.reset(inputs[: len(self._rows)].copy())
        status, out = bank.step(self._alpha())
        if status != compiled.OK:
            if status == compiled.BAD_INPUT:
                driven_angle = np.array([readings[u].angle for u in self.driven], dtype=float)
                return self._input_fault(readings, driven_angle, recorded, extra)
            return self._fault(readings, "non-finite torque reference (model or input out of range)")
        self.ticks += 1
        m = len(self._rows)
        views = list(out)
        responses = {u: UnitResponse(views[m + i], views[2 * m + i], views[3 * m + i]) for i, u in self._rows}
        for unit, r in recorded.items():
            responses[unit] = UnitResponse(r.angle, r.velocity, r.reaction_torque)
        return TickResult({u: views[i] for i, u in self._rows}, responses, self._command(views, recorded))

    def _input_fault(self, readings, driven_angle, recorded, extra) -> TickResult:
        """The fault of a non-finite input, naming the first one that is not finite."""
        checks: dict[str, np.ndarray | None] = {"driven angle": driven_angle}
        for unit, r in recorded.items():
            checks[f"{unit} angle"], checks[f"{unit} velocity"] = r.angle, r.velocity
            checks[f"{unit} reaction torque"] = r.reaction_torque
        checks.update(extra)
        bad = first_non_finite(checks) or "input out of range"
        return self._fault(readings, f"non-finite input: {bad}")

    # ------------------------------------------------------------------ subclass hooks

    def _alpha(self) -> float:
        """The ReTouch ratio handed to the compiled kernel (0 for the other laws)."""
        return 0.0

    def _command(self, views: list[np.ndarray], recorded: dict[str, UnitReading]) -> CommandValues:
        """The compiled tick's command values from its output rows ``views`` (torque, angle,
        velocity, reaction: m rows each; then θ_cmd, θ̇_cmd, τ_cmd) and the recorded units."""
        raise NotImplementedError  # pragma: no cover - abstract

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
