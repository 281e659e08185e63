"""What the controllers share: reading the units, the observers, safety, building the result.

A controller has ``units`` (every unit it reads, in order) and ``driven`` (the units it sends a
torque to). A unit whose :class:`UnitReading` has ``reaction_torque`` set is a recording: its
angle, velocity and reaction torque are used as they are, without observers. Every driven unit
gets the pseudo-differentiator, DOB and RFOB of an :class:`ObserverBank` row.

A tick is one call of the kernel :func:`.tick.tick` (observers, nominal model, law, clamp), which
runs compiled or as its uncompiled twin (:mod:`.jit`); a subclass names its law by ``kind`` and
builds its command values from the tick's output rows in :meth:`Controller._command`. Inputs are
checked here, once, for both: a missing unit, a row of the wrong length or a recording without
velocity and torque is a fault before the tick; a NaN or inf is found by the tick (one sum) and
named here.

:meth:`Controller.step` is two halves: :meth:`~Controller.control`, the control path (the
kernel, and each driven unit's torque and velocity: what is applied and checked now), and
:meth:`~Controller.result`, the whole :class:`TickResult` made from the same output rows, when
it is wanted (the runtime's loop makes it after the apply, while it sleeps).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from retouch_console.backend.control import tick as kernels
from retouch_console.backend.control.observer_bank import ObserverBank
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.safety import first_non_finite
from retouch_console.backend.control.types import (
    CommandValues,
    ControlStep,
    TickResult,
    UnitReading,
    UnitResponse,
)
from retouch_console.errors import RefusedError


class Controller:
    """Base of the bilateral, motion-copying, ReTouch and unilateral controllers."""

    units: tuple[str, ...] = ()
    driven: tuple[str, ...] = ()
    #: the tick's law (tick.BILATERAL, COPY, RETOUCH, UNILATERAL)
    kind: int = -1
    #: how many rows :meth:`_extra_inputs` gives (the tick's extra input rows)
    extra_rows: int = 0
    #: the ReTouch ratio α [-] handed to the tick (0 for the other laws)
    alpha: float = 0.0

    def __init__(self, params: ControlParams) -> None:
        self.params = params
        self.n = params.n_joints
        self._recorded_units = tuple(u for u in self.units if u not in self.driven)
        extra = 3 * len(self._recorded_units) + self.extra_rows
        self.bank = ObserverBank(params, len(self.driven), extra, self.kind)
        #: True when ticks run compiled (decided at construction: see :func:`.jit.enabled`)
        self.compiled = self.bank.compiled
        self._zero = np.zeros(self.n)
        self._zero.flags.writeable = False  # handed out in results (shared, never written)
        self._rows = tuple(enumerate(self.driven))
        self._count = len(self.driven)
        rows = self.bank.rows
        #: per driven unit: its name and its rows of the tick's output (torque, angle, velocity, reaction)
        self._out = tuple(
            (u, rows.torque[i], rows.angle[i], rows.velocity[i], rows.reaction[i]) for i, u in self._rows
        )
        self._out_shape = (rows.count, self.n)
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
        return self.result(self.control(readings))

    def control(self, readings: Mapping[str, UnitReading]) -> ControlStep:
        """The control path of :meth:`step`: what is applied and checked now. The rest of the
        tick's :class:`TickResult` is made from it by :meth:`result`, when it is wanted (the
        runtime makes it after the apply, while the loop sleeps). Never raises on bad numbers."""
        bank = self.bank
        inputs = bank.inputs
        try:
            for i, unit in self._rows:
                inputs[i] = readings[unit].angle
            recorded = {u: readings[u] for u in self._recorded_units} if self._recorded_units else {}
        except KeyError:
            missing = [u for u in self.units if u not in readings]
            return self._fault(readings, f"no reading from unit '{missing[0]}'")
        except (TypeError, ValueError):
            return self._fault(readings, f"a driven unit's angle is not {self.n} numbers")
        row = self._count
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
        if self.extra_rows:
            bad = self._fill_extra(inputs, row)
            if bad is not None:
                return self._fault(readings, f"{bad} is not {self.n} numbers")
        if not bank.ready and np.isfinite(inputs).all():
            bank.reset(inputs[: self._count].copy())
        out = np.empty(self._out_shape)  # new every tick: results are never overwritten
        status = bank.tick(self.alpha, out)
        if status != kernels.OK:
            if status == kernels.BAD_INPUT:
                driven_angle = np.array([readings[u].angle for u in self.driven], dtype=float)
                extra = self._extra_inputs() if self.extra_rows else {}
                return self._input_fault(readings, driven_angle, recorded, extra)
            return self._fault(readings, "non-finite torque reference (model or input out of range)")
        self.ticks += 1
        torque, velocity = {}, {}
        for unit, t, _, v, _ in self._out:
            torque[unit] = out[t]
            velocity[unit] = out[v]
        return ControlStep(torque, velocity, out, recorded, self._held())

    def result(self, step: ControlStep) -> TickResult:
        """The whole :class:`TickResult` of a :meth:`control` step (its fault's, for a fault)."""
        if step.faulted is not None:
            return step.faulted
        views = list(step.rows)
        responses, velocity = {}, step.velocity
        for unit, _, a, _, r in self._out:
            responses[unit] = UnitResponse(views[a], velocity[unit], views[r])
        recorded = step.recorded
        for unit, r in recorded.items():
            responses[unit] = UnitResponse(r.angle, r.velocity, r.reaction_torque)
        return TickResult(step.torque_ref, responses, self._command(views, recorded, step.held))

    def _input_fault(self, readings, driven_angle, recorded, extra) -> ControlStep:
        """The fault of a non-finite input, naming the first one that is not finite."""
        checks: dict[str, np.ndarray | None] = {"driven angle": driven_angle}
        for unit, r in recorded.items():
            checks[f"{unit} angle"], checks[f"{unit} velocity"] = r.angle, r.velocity
            checks[f"{unit} reaction torque"] = r.reaction_torque
        checks.update(extra)
        bad = first_non_finite(checks) or "input out of range"
        return self._fault(readings, f"non-finite input: {bad}")

    # ------------------------------------------------------------------ subclass hooks

    def _command(self, views: list[np.ndarray], recorded: dict[str, UnitReading], held) -> CommandValues:
        """The tick's command values from its output rows ``views`` (named by
        ``self.bank.rows``), the recorded units and what :meth:`_held` kept at the tick."""
        raise NotImplementedError  # pragma: no cover - abstract

    def _held(self):
        """What :meth:`_command` needs of this controller as it was at the tick (its result may
        be made later, once the controller has moved on): None unless a subclass keeps some."""
        return None

    def _extra_inputs(self) -> dict[str, np.ndarray | None]:
        """Further inputs to check for NaN/inf (a unilateral controller's target)."""
        return {}

    def _fill_extra(self, inputs: np.ndarray, row: int) -> str | None:
        """Write :meth:`_extra_inputs` into ``inputs`` from ``row`` on (None: hold the first driven
        angle); the name of one that does not fit a row, else None. A subclass may write its
        rows directly (the same rows, without the dict)."""
        for name, value in self._extra_inputs().items():
            try:
                inputs[row] = inputs[0] if value is None else value  # no target yet: hold (_command)
            except (TypeError, ValueError):
                return name
            row += 1
        return None

    # ------------------------------------------------------------------ helpers

    def _check_units(self, readings: Mapping[str, UnitReading]) -> None:
        for unit in self.units:
            if unit not in readings:
                raise RefusedError(f"controller needs a reading from unit '{unit}'")

    def _fault(self, readings: Mapping[str, UnitReading], reason: str) -> ControlStep:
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
        torque_ref = {u: torque[i] for i, u in enumerate(self.driven)}
        result = TickResult(torque_ref, responses, command, fault=reason)
        velocity = {u: responses[u].velocity for u in self.driven}
        return ControlStep(result.torque_ref, velocity, None, {}, None, faulted=result)
