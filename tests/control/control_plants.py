"""Simple nominal plants for the control tests: one double integrator per joint.

``J θ̈ = τ − τ_ext − D θ̇ − g(θ)`` advanced exactly over one period with the torque held (zero-order
hold); J, D and g come from a :class:`NominalModel` (the model *is* the plant: a nominal plant).
A spring wall per joint can be added: ``τ_ext += k (θ − θ_wall)`` where θ is past the wall.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control.nominal import NominalModel
from retouch_console.backend.plants.base import UnitReading


class NominalPlant:
    """One arm as nominal double integrators. angle [rad], velocity [rad/s], external [N·m]."""

    def __init__(
        self,
        model: NominalModel,
        period: float,
        angle=None,
        *,
        friction=True,
        gravity=True,
        fixed_inertia=False,
    ):
        self.model, self.period = model, period
        n = model.n_joints
        self.angle = np.zeros(n) if angle is None else np.array(angle, dtype=float)
        self.velocity = np.zeros(n)
        self.external = np.zeros(n)
        self.friction, self.gravity = friction, gravity
        # fixed_inertia: J frozen at the start pose (a linear plant, for block-level tests)
        self.fixed = model.inertia(self.angle) if fixed_inertia else None
        self.wall: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None  # (mask, position, stiffness)

    def inertia(self, angle: np.ndarray) -> np.ndarray:
        """The plant's J [kg·m²] at ``angle``."""
        return self.fixed if self.fixed is not None else self.model.inertia(angle)

    def reaction(self) -> np.ndarray:
        """τ_res: the external torque plus a wall's push-back [N·m]."""
        tau = self.external.copy()
        if self.wall is not None:
            mask, position, stiffness = self.wall
            tau += np.where(mask & (self.angle > position), stiffness * (self.angle - position), 0.0)
        return tau

    def read(self) -> UnitReading:
        return UnitReading(angle=self.angle.copy())

    def apply(self, torque: np.ndarray) -> None:
        m, t = self.model, self.period
        rest = torque - self.reaction()
        if self.friction:
            rest = rest - m.friction(self.velocity)
        if self.gravity:
            rest = rest - m.gravity(self.angle)
        acc = rest / self.inertia(self.angle)
        self.angle = self.angle + self.velocity * t + 0.5 * acc * t * t
        self.velocity = self.velocity + acc * t
