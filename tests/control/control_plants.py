"""Simple nominal plants for the control tests: one double integrator per joint.

``J θ̈ = τ − τ_ext − D θ̇ − g(θ)`` advanced exactly over one period with the torque held (zero-order
hold); J, D and g come from a :class:`NominalModel` (the model *is* the plant: a nominal plant).
A spring-damper wall per joint can be added: ``τ_res += max(k (θ − θ_wall) + c θ̇, 0)`` past the wall.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from retouch_console.backend.control.nominal import NominalModel
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.types import UnitReading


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
        # a spring-damper wall: (mask, position [rad], stiffness [N·m/rad], damping [N·m·s/rad])
        self.wall: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.hand: tuple[np.ndarray, float, float] | None = None

    def hold(self, position: np.ndarray, stiffness: float, damping: float) -> None:
        """A hand holding the arm at ``position`` [rad] by a spring [N·m/rad] and damper [N·m·s/rad]."""
        self.hand = (np.asarray(position, dtype=float), stiffness, damping)

    def inertia(self, angle: np.ndarray) -> np.ndarray:
        """The plant's J [kg·m²] at ``angle``."""
        return self.fixed if self.fixed is not None else self.model.inertia(angle)

    def reaction(self) -> np.ndarray:
        """τ_res: the external torque plus a wall's push-back [N·m]."""
        tau = self.external.copy()
        if self.wall is not None:
            mask, position, stiffness, damping = self.wall
            push = stiffness * (self.angle - position) + damping * self.velocity
            tau += np.where(mask & (self.angle > position), np.maximum(push, 0.0), 0.0)
        if self.hand is not None:
            position, stiffness, damping = self.hand
            tau += stiffness * (self.angle - position) + damping * self.velocity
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


def recording_row(angle, velocity, torque) -> UnitReading:
    """One row of a recording as a unit reading (angle [rad], velocity [rad/s], τ_res [N·m])."""
    return UnitReading(
        angle=np.asarray(angle, float),
        velocity=np.asarray(velocity, float),
        reaction_torque=np.asarray(torque, float),
    )


def run(controller, plants: dict, ticks: int, recording=None, before_tick=None) -> list:
    """Step ``controller`` with ``plants`` (name -> plant) for ``ticks``; returns the TickResults.

    recording: k -> UnitReading of the recorded leader at tick k (or None); before_tick(k) runs
    before each tick (to change α, forces, ...).
    """

    def readings(k):
        out = {name: plant.read() for name, plant in plants.items()}
        if recording is not None:
            out["leader"] = recording(k)
        return out

    controller.reset(readings(0))
    results = []
    for k in range(ticks):
        if before_tick is not None:
            before_tick(k)
        result = controller.step(readings(k))
        for name, torque in result.torque_ref.items():
            plants[name].apply(torque)
        results.append(result)
    return results


def track(results, unit: str, field: str = "angle") -> np.ndarray:
    """A unit's response over a run, (ticks, n)."""
    return np.array([getattr(r.responses[unit], field) for r in results])


POSE = np.array([0.2, 0.4, 0.3, -1.2, 0.1, -0.4, 0.2, 0.3])


def double_integrator_params(config, period):
    """The paper's parameters with a model of constant inertia (the paper's J at POSE), no friction
    and no gravity: the nominal plant is then a double integrator J θ̈ = τ per joint."""
    params = ControlParams.from_config(config, "paper", period=period)
    j = params.model.inertia(POSE)
    model = dataclasses.replace(
        params.model,
        j1=np.array([j[0], 0, 0, 0, 0, 0]),
        j2=np.array([j[1], 0, 0]),
        j3=np.array([j[2], 0]),
        viscous=np.zeros(8),
        gravity_paper=np.zeros(6),
    )
    return dataclasses.replace(params, model=model)
