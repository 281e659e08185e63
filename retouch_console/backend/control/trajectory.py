"""Trajectories for the unilateral controller: a smooth ease from one pose to another."""

from __future__ import annotations

import numpy as np

from retouch_console.errors import RefusedError


def ease(
    start: np.ndarray, goal: np.ndarray, duration: float, period: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A minimum-jerk move from ``start`` to ``goal`` [rad] (n,) in ``duration`` [s], one row per
    tick of ``period`` [s]: angle [rad], velocity [rad/s], acceleration [rad/s²], each (N + 1, n),
    at rest at both ends. Used to bring a unit to a recording's first pose."""
    if not (duration > 0 and np.isfinite(duration)):
        raise RefusedError(f"ease duration must be a positive number of seconds, not {duration}")
    start, goal = np.asarray(start, dtype=float), np.asarray(goal, dtype=float)
    steps = max(1, int(round(duration / period)))
    s = (np.arange(steps + 1) / steps)[:, None]
    span = (goal - start)[None, :]
    shape = 10 * s**3 - 15 * s**4 + 6 * s**5
    rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    curve = (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return start + span * shape, span * rate, span * curve
