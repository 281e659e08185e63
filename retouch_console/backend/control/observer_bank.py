"""The observers of the driven units, stacked: pseudo-differentiator, DOB and RFOB of m units.

One :class:`ObserverBank` holds the state of every driven unit of a controller as (m, n) arrays
so that one tick costs a handful of numpy operations however many units are driven. Each
:meth:`ObserverBank.update` makes *new* arrays (velocity, inertia, disturbance, reaction), so
rows handed out in a :class:`TickResult` are never overwritten by a later tick.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control.filters import lowpass_pole
from retouch_console.backend.control.observers import feed_gain, rfob_step
from retouch_console.backend.control.params import ControlParams


class ObserverBank:
    """Observer state of ``count`` driven units. All arrays (count, n); units rad, rad/s, N·m."""

    def __init__(self, params: ControlParams, count: int) -> None:
        n = params.n_joints
        self.params, self.count, self.model = params, count, params.model
        self.pole = lowpass_pole(params.cutoff, params.period)
        self.rest = 1.0 - self.pole
        velocity_pole = lowpass_pole(params.velocity_cutoff, params.period)
        self.velocity_pole = velocity_pole
        self.velocity_rest_over_period = (1.0 - velocity_pole) / params.period
        self.gain = feed_gain(self.pole, params.period)
        self.angle = np.zeros((count, n))
        self.velocity = np.zeros((count, n))
        self.state = np.zeros((count, n))
        self.applied = np.zeros((count, n))
        self.inertia = np.ones((count, n))
        self.gravity = np.zeros((count, n))
        self.disturbance = np.zeros((count, n))
        self.reaction = np.zeros((count, n))
        self.modelled = np.zeros((count, n))
        self.ready = False

    def model_terms(self, angle: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """J_n(θ) [kg·m²] and g(θ) [N·m] of every unit, (count, n) each (new arrays)."""
        rows = angle.tolist()
        model = self.model
        return np.array([model.inertia_list(r) for r in rows]), np.array(
            [model.gravity_list(r) for r in rows]
        )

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
        state = self.pole * self.state + self.rest * (self.applied + feed)
        disturbance = state - feed
        # RFOB: the modelled friction and gravity pass the observer's own low-pass before they are
        # removed, so that the DOB's lag on them is not read as a force while the arm moves
        self.modelled, self.reaction = rfob_step(
            self.modelled, disturbance, self.model.friction(velocity), gravity, self.pole
        )
        self.angle, self.velocity, self.state = angle, velocity, state
        self.inertia, self.gravity, self.disturbance = inertia, gravity, disturbance

    def record_applied(self, torque: np.ndarray) -> None:
        """The torque (count, n) [N·m] applied over the coming period (the DOB's next input)."""
        self.applied = torque
