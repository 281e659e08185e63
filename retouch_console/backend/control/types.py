"""The values that flow into and out of a control tick.

All arrays have shape ``(n_joints,)`` in the robot's joint order. Units: rad, rad/s, N·m.
``slots`` dataclasses (not frozen) keep the per-tick cost of building a result small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from retouch_console.errors import RefusedError


@dataclass(slots=True)
class UnitReading:
    """One unit's sensor values at one tick (never written once made: a plain ``slots`` class,
    since a frozen one costs four times as much to make, at every read of every unit).

    angle: joint angles [rad], as the sensor reports them (quantized on encoders).
    velocity: joint velocities [rad/s] where the device measures them, else None (the
        controller's pseudo-differentiator makes them from the angle).
    motor_torque: the motor's own torque [N·m] (present current × torque constant) where the
        device measures it, else None.
    reaction_torque: the reaction torque τ_res [N·m] where it is known without an observer (a
        recording stores it), else None (the controller's reaction force observer estimates it).
    """

    angle: np.ndarray
    velocity: np.ndarray | None = None
    motor_torque: np.ndarray | None = None
    reaction_torque: np.ndarray | None = None


@dataclass(slots=True)
class UnitResponse:
    """One unit's responses at one tick: angle [rad], velocity [rad/s], reaction torque [N·m].

    For a driven unit the velocity is pseudo-differentiated and the reaction torque is the
    reaction force observer's estimate; for a recording they are the recorded values.
    """

    angle: np.ndarray
    velocity: np.ndarray
    reaction_torque: np.ndarray


@dataclass(slots=True)
class CommandValues:
    """The follower's command values θ_cmd [rad], θ̇_cmd [rad/s], τ_cmd [N·m].

    Convention of a recording: the follower tracks θ_cmd, θ̇_cmd and drives its reaction torque
    towards −τ_cmd. In bilateral control these are the leader's responses; in ReTouch they are
    α θ_e + (1−α) θ_l, α θ̇_e + (1−α) θ̇_l and τ_l + τ_e (see ``edits.retouch_output``).
    """

    angle: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray


@dataclass(slots=True)
class TickResult:
    """What one controller step produced.

    torque_ref: unit name -> torque reference [N·m] for every driven unit (clamped, finite).
    responses: unit name -> :class:`UnitResponse` for every unit of the controller.
    command: the follower's command values of this tick (what a recording stores).
    fault: None, or a one-line reason when an input was not finite (torques are then zero).
    """

    torque_ref: dict[str, np.ndarray]
    responses: dict[str, UnitResponse]
    command: CommandValues
    fault: str | None = None


@dataclass(slots=True)
class ControlStep:
    """A tick's control path (``Controller.control``): what is applied and checked at once.
    ``Controller.result`` makes the whole :class:`TickResult` of it later, from its rows.

    torque_ref: unit name -> torque reference [N·m] for every driven unit (as in TickResult).
    velocity: unit name -> velocity [rad/s] of every driven unit (the pseudo-differentiator's).
    rows: the tick's output rows (``tick.output_rows``; never written again), None for a fault.
    recorded: the recorded units' readings of the tick.
    held: what the controller kept of itself for its command values (``Controller._held``).
    faulted: for a fault, its whole result (zero torques and the reason), else None.
    """

    torque_ref: dict[str, np.ndarray]
    velocity: dict[str, np.ndarray]
    rows: np.ndarray | None
    recorded: dict[str, UnitReading]
    held: object = None
    faulted: TickResult | None = None

    @property
    def fault(self) -> str | None:
        """None, or the fault's one-line reason."""
        return None if self.faulted is None else self.faulted.fault


def checked_alpha(alpha: float | np.ndarray, *, per_tick: bool = False) -> float | np.ndarray:
    """The ReTouch ratio α [-] (0: the recording, 1: the editor) as a float, or with ``per_tick``
    an array of one α per tick as a float array; a one-line :class:`RefusedError` unless every
    value is a number in [0, 1]. The one check of α: the controller, the runtime and the edits."""
    if isinstance(alpha, (str, bytes, bool)):
        raise RefusedError(f"alpha must be a number between 0 and 1, not {alpha!r}")
    try:
        value = np.asarray(alpha, dtype=float)
    except (TypeError, ValueError):
        raise RefusedError(f"alpha must be a number between 0 and 1, not {alpha!r}") from None
    if value.ndim == 0:
        number = float(value)
        if not (math.isfinite(number) and 0.0 <= number <= 1.0):
            raise RefusedError(f"alpha must lie between 0 and 1, not {alpha}")
        return number
    if not per_tick or value.ndim != 1:
        raise RefusedError(f"alpha must be one number between 0 and 1, not an array of shape {value.shape}")
    if not (np.all(np.isfinite(value)) and np.all(value >= 0.0) and np.all(value <= 1.0)):
        raise RefusedError("alpha must lie between 0 and 1")
    return value
