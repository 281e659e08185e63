"""The observers of the driven units, stacked: pseudo-differentiator, DOB and RFOB of m units.

One :class:`ObserverBank` holds the state of every driven unit of a controller as (m, n) arrays
so that one tick costs a handful of numpy operations however many units are driven. Each
:meth:`ObserverBank.update` makes *new* arrays (velocity, inertia, disturbance, reaction), so
rows handed out in a :class:`TickResult` are never overwritten by a later tick.

Speed (the tick runs at 500 Hz, often many times faster than real time in headless runs): every
constant is stored already broadcast to (m, n), because a numpy operation between an (m, n) and an
(n,) array costs about three times one between equal shapes; the nominal model's J(θ) and g(θ)
are evaluated on Python floats and converted to arrays once. The arithmetic is the equations'
own, in the same order (pinned by ``tests/control/test_reference_ticks.py``).
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control.filters import lowpass_pole
from retouch_console.backend.control.observers import feed_gain
from retouch_console.backend.control.params import ControlParams


class ObserverBank:
    """Observer state of ``count`` driven units. All arrays (count, n); units rad, rad/s, N·m."""

    def __init__(self, params: ControlParams, count: int) -> None:
        n = params.n_joints
        self.params, self.count, self.model = params, count, params.model
        shape = (count, n)

        def full(value) -> np.ndarray:
            return np.ascontiguousarray(np.broadcast_to(np.asarray(value, dtype=float), shape))

        self.pole = full(lowpass_pole(params.cutoff, params.period))
        self.rest = 1.0 - self.pole
        velocity_pole = lowpass_pole(params.velocity_cutoff, params.period)
        self.velocity_pole = full(velocity_pole)
        self.velocity_rest_over_period = full((1.0 - velocity_pole) / params.period)
        self.gain = full(feed_gain(lowpass_pole(params.cutoff, params.period), params.period))
        model = self.model
        self._viscous = full(model.viscous)
        self._coulomb = full(model.coulomb) if model.has_coulomb else None
        self._coulomb_velocity = full(model.coulomb_velocity)
        self.angle = np.zeros(shape)
        self.velocity = np.zeros(shape)
        self.state = np.zeros(shape)
        self.applied = np.zeros(shape)
        self.inertia = np.ones(shape)
        self.gravity = np.zeros(shape)
        self.disturbance = np.zeros(shape)
        self.reaction = np.zeros(shape)
        self.modelled = np.zeros(shape)
        self.ready = False

    def model_terms(self, angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """J_n(θ) [kg·m²] and g(θ) [N·m] of every unit, (count, n) each (new arrays)."""
        model = self.model
        rows = angle.tolist()
        # one conversion of one flat list for both (a flat list converts twice as fast as nested)
        flat: list[float] = []
        for r in rows:
            flat += model.inertia_list(r)
        for r in rows:
            flat += model.gravity_list(r)
        both = np.array(flat).reshape(2, len(rows), -1)
        return both[0], both[1]

    def friction(self, velocity: np.ndarray) -> np.ndarray:
        """The model's friction D θ̇ + F_c tanh(θ̇/v_c) [N·m] at ``velocity`` (count, n) [rad/s]."""
        out = self._viscous * velocity
        if self._coulomb is not None:
            out += self._coulomb * np.tanh(velocity / self._coulomb_velocity)
        return out

    def reset(self, angle: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Start at ``angle`` (count, n) with ``velocity`` (or at rest): the RFOB reads zero.

        The disturbance estimate starts at the modelled friction + gravity, and so does the
        "last applied torque": the first tick then holds the arm against gravity.
        """
        angle = np.array(angle, dtype=float)
        velocity = np.zeros_like(angle) if velocity is None else np.array(velocity, dtype=float)
        inertia, gravity = self.model_terms(angle)
        self.angle, self.velocity, self.inertia, self.gravity = angle, velocity, inertia, gravity
        self.disturbance = self.model.friction(velocity) + gravity
        self.state = self.disturbance + inertia * self.gain * velocity
        self.applied = self.disturbance.copy()
        self.modelled = self.disturbance.copy()  # low-passed friction + gravity (the RFOB's)
        self.reaction = np.zeros_like(angle)
        self.ready = True

    def update(self, angle: np.ndarray) -> None:
        """One tick with the new sensor angles (count, n): velocity, J, g, τ̂_dis and τ̂_res."""
        velocity = self.velocity_pole * self.velocity + self.velocity_rest_over_period * (angle - self.angle)
        inertia, gravity = self.model_terms(angle)
        feed = inertia * self.gain * velocity
        pole, rest = self.pole, self.rest
        state = pole * self.state + rest * (self.applied + feed)
        disturbance = state - feed
        # RFOB: the modelled friction and gravity pass the observer's own low-pass before they are
        # removed, so that the DOB's lag on them is not read as a force while the arm moves
        # (observers.rfob_step, inlined)
        modelled = pole * self.modelled + rest * (self.friction(velocity) + gravity)
        self.modelled, self.reaction = modelled, disturbance - modelled
        self.angle, self.velocity, self.state = angle, velocity, state
        self.inertia, self.gravity, self.disturbance = inertia, gravity, disturbance

    def record_applied(self, torque: np.ndarray) -> None:
        """The torque (count, n) [N·m] applied over the coming period (the DOB's next input)."""
        self.applied = torque
