"""The safety monitor: checks every tick, trips a safe stop, and keeps the reason.

Checks (limits from robot.toml's joints and [safety]): joint angles beyond a limit by more than
the margin; joint velocity beyond the velocity limit; a torque reference beyond the torque limit;
any non-finite value; several consecutive missed deadlines (the overrun watchdog); the software
emergency stop. A trip starts a safe stop: joint damping (τ = −damping_gain·θ̇) for
damping_seconds, then torque off. The state stays "off" with its reason until reset.

Also here: the start check that refuses bilateral control or ReTouch when the units' poses
differ by more than [safety].start_pose_margin_deg.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from retouch_console.backend.control.jit import kernel, pick
from retouch_console.backend.control.types import UnitReading
from retouch_console.errors import RefusedError
from retouch_console.robot.config import RobotConfig

OK, STOPPING, OFF = "ok", "stopping", "off"


def check_start_poses(angles: Mapping[str, np.ndarray], margin: float, joint_names: list[str]) -> None:
    """Refuse (RefusedError) when any two units' angles [rad] differ by more than margin [rad]."""
    names = list(angles)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            diff = np.abs(np.asarray(angles[a]) - np.asarray(angles[b]))
            if not np.all(np.isfinite(diff)):
                raise RefusedError(f"{a} or {b} reports a non-finite angle; cannot start")
            j = int(np.argmax(diff))
            if diff[j] > margin:
                raise RefusedError(
                    f"{a} and {b} differ by {math.degrees(diff[j]):.1f}° at {joint_names[j]} "
                    f"(margin {math.degrees(margin):.1f}°): bring them together first (home)"
                )


# Rows of the limits :func:`within_limits` checks against (SafetyMonitor.limits).
LOWER, UPPER, VELOCITY_LIMIT, TORQUE_CAP = range(4)


@kernel
def within_limits(angle, velocity, torque, limits):
    """True when every angle [rad] lies in [LOWER, UPPER], every |velocity| [rad/s] is within
    its VELOCITY_LIMIT and every |torque| [N·m] within its TORQUE_CAP (rows of ``limits``, (4,
    n)); an empty velocity or torque is not checked. A NaN fails every comparison, so one call
    covers the non-finite checks too."""
    n = limits.shape[1]
    for j in range(min(angle.shape[0], n)):
        if not (limits[LOWER, j] <= angle[j] <= limits[UPPER, j]):
            return False
    for j in range(min(velocity.shape[0], n)):
        if not abs(velocity[j]) <= limits[VELOCITY_LIMIT, j]:
            return False
    for j in range(min(torque.shape[0], n)):
        if not abs(torque[j]) <= limits[TORQUE_CAP, j]:
            return False
    return True


class SafetyMonitor:
    """Per-tick checks and the safe-stop sequence for the driven units.

    period: control period [s]. ``state`` is "ok", "stopping" or "off"; ``reason`` the first trip's
    one-line reason. Call :meth:`check_tick` every tick while "ok", :meth:`trip` for an external
    reason, and while not "ok" :meth:`safe_torque` gives each unit's torque.
    """

    def __init__(self, config: RobotConfig, period: float) -> None:
        s = config.safety
        self.period = period
        self.joint_names = config.joint_names
        self.torque_limit = config.torque_limit
        #: what a tick is checked against, (4, n): rows LOWER, UPPER [rad], VELOCITY_LIMIT [rad/s],
        #: TORQUE_CAP [N·m] (the clamp's own rounding is not a trip); the attributes below are its rows
        self.limits = np.array(
            [
                config.lower - s.joint_limit_margin,
                config.upper + s.joint_limit_margin,
                np.minimum(config.velocity_limit, s.velocity_limit),
                self.torque_limit * (1 + 1e-9),
            ]
        )
        self.lower, self.upper, self.velocity_limit, self._torque_cap = self.limits
        self.missed_trip = s.missed_deadlines_trip
        self.damping_gain = s.damping_gain
        self.damping_ticks = max(1, int(round(s.damping_seconds / period)))
        self.start_margin = s.start_pose_margin
        # The per-tick fast path: one compiled call (compiled or loaded now, not at a tick)
        self._within = pick(within_limits)
        self._unchecked = np.zeros(0)
        self._within(self.lower, self._unchecked, self._unchecked, self.limits)
        self.state = OK
        self.reason: str | None = None
        self._stop_ticks = 0
        self._last_angle: dict[str, np.ndarray] = {}
        self._velocity: dict[str, np.ndarray] = {}

    # ------------------------------------------------------------------ checks

    def check(
        self,
        unit: str,
        angle: np.ndarray,
        velocity: np.ndarray | None,
        torque_ref: np.ndarray | None,
    ) -> str | None:
        """The reason this unit's tick is unsafe, or None. angle [rad], velocity [rad/s], torque [N·m]."""
        # Fast path (every tick): comparisons with NaN are False, so one test covers all checks.
        unchecked = self._unchecked
        if self._within(
            angle,
            unchecked if velocity is None else velocity,
            unchecked if torque_ref is None else torque_ref,
            self.limits,
        ):
            return None
        return self._unsafe(unit, angle, velocity, torque_ref)

    def _unsafe(
        self, unit: str, angle: np.ndarray, velocity: np.ndarray | None, torque_ref: np.ndarray | None
    ) -> str | None:
        """What the compiled check found unsafe, named (the slow path: a trip's tick only)."""
        for label, values in (("angle", angle), ("velocity", velocity), ("torque", torque_ref)):
            if values is not None and not np.all(np.isfinite(values)):
                return (
                    f"{unit}: non-finite {label} at {self.joint_names[int(np.argmin(np.isfinite(values)))]}"
                )
        outside = (angle < self.lower) | (angle > self.upper)
        if outside.any():
            j = int(np.argmax(outside))
            return f"{unit}: {self.joint_names[j]} at {math.degrees(angle[j]):.1f}° is beyond its joint limit"
        if velocity is not None:
            fast = np.abs(velocity) > self.velocity_limit
            if fast.any():
                j = int(np.argmax(fast))
                return (
                    f"{unit}: {self.joint_names[j]} moves at {abs(velocity[j]):.2f} rad/s, over the "
                    f"limit of {self.velocity_limit[j]:.2f} rad/s"
                )
        if torque_ref is not None:
            strong = np.abs(torque_ref) > self._torque_cap
            if strong.any():
                j = int(np.argmax(strong))
                return (
                    f"{unit}: torque {torque_ref[j]:.2f} N·m at {self.joint_names[j]} is over the "
                    f"limit of {self.torque_limit[j]:.2f} N·m"
                )
        return None

    def check_tick(
        self,
        readings: Mapping[str, UnitReading],
        velocities: Mapping[str, np.ndarray],
        torques: Mapping[str, np.ndarray],
        reason: str | None = None,
    ) -> str | None:
        """A tick's :meth:`check` of every unit: the first unsafe unit's reason, or
        ``reason`` when one is given (nothing more is checked); every unit's angle [rad] and
        velocity [rad/s] are kept either way (a safe stop damps from them: :meth:`safe_torque`)."""
        within, unchecked, limits = self._within, self._unchecked, self.limits
        last_angle, last_velocity = self._last_angle, self._velocity
        for unit, reading in readings.items():
            angle, velocity = reading.angle, velocities.get(unit)
            if reason is None:
                torque = torques.get(unit)
                if not within(
                    angle,
                    unchecked if velocity is None else velocity,
                    unchecked if torque is None else torque,
                    limits,
                ):
                    reason = self._unsafe(unit, angle, velocity, torque)
            last_angle[unit] = angle
            if velocity is not None:
                last_velocity[unit] = velocity
        return reason

    def check_overruns(self, consecutive_misses: int) -> str | None:
        """The watchdog's reason when too many deadlines in a row were missed, else None."""
        if consecutive_misses >= self.missed_trip:
            return f"overrun watchdog: {consecutive_misses} consecutive missed deadlines"
        return None

    def check_start(self, angles: Mapping[str, np.ndarray]) -> None:
        """Refuse to start when units' poses differ by more than the start margin."""
        check_start_poses(angles, self.start_margin, self.joint_names)

    # ------------------------------------------------------------------ the safe stop

    def trip(self, reason: str) -> None:
        """Start a safe stop (the first reason is kept; later trips do not replace it)."""
        if self.state == OK:
            self.state = STOPPING
            self.reason = reason
            self._stop_ticks = 0

    def observe(self, unit: str, angle: np.ndarray) -> None:
        """During a safe stop: estimate the velocity from the angles (the observers have stopped)."""
        last = self._last_angle.get(unit)
        if last is not None and np.all(np.isfinite(angle)) and np.all(np.isfinite(last)):
            raw = (angle - last) / self.period
            # A light low-pass: the quantized difference is noisy.
            old = self._velocity.get(unit, raw)
            self._velocity[unit] = old + 0.2 * (raw - old)
        self._last_angle[unit] = np.array(angle, dtype=float)

    def safe_torque(self, unit: str) -> np.ndarray | None:
        """Damping torque [N·m] while stopping, None once the torque must be off."""
        if self.state != STOPPING:
            return None
        velocity = self._velocity.get(unit)
        if velocity is None or not np.all(np.isfinite(velocity)):
            return np.zeros(len(self.joint_names))
        return np.clip(-self.damping_gain * velocity, -self.torque_limit, self.torque_limit)

    def advance(self) -> bool:
        """Count one tick of the safe stop; True when damping is over and torque goes off now."""
        if self.state != STOPPING:
            return False
        self._stop_ticks += 1
        if self._stop_ticks >= self.damping_ticks:
            self.state = OFF
            return True
        return False

    def reset(self) -> None:
        """Clear a finished safe stop (refused while still damping)."""
        if self.state == STOPPING:
            raise RefusedError("the safe stop is still damping; wait for torque off")
        self.state = OK
        self.reason = None
        self._last_angle.clear()
        self._velocity.clear()
