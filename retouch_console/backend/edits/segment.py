"""Segment edits: replay a window of a recording at an edit speed, with an α schedule, and
splice the edit back into the parent.

A segment is the parent-time interval [t0, t1] [s]. Its ReTouch replays the window
[t0 − pre_roll, t1 + post_roll] (clipped to the recording) at ``edit_speed`` (×0.5: twice as
slowly as the parent runs). Two smooth weights over parent time, both raised cosines:

- the α schedule: α(t) = α · rise(t) · fall(t), 0 outside [t0, t1], rising over ``blend`` [s]
  after t0 and falling over ``blend`` before t1 (each ramp at most half the segment);
- the splice weight β(t): 1 on [t0, t1], rising from 0 over the pre-roll and falling to 0 over
  the post-roll.

The edit take, mapped back onto the parent's time base by the speed-up rule (×1/edit_speed:
angles resampled, velocities × 1/edit_speed, torques kept), enters the child as
``parent + β · (edit − parent)`` inside the window. Outside the window the child is the parent
bit for bit; at both window borders β and its slope are 0, so the child is continuous there. α
is 0 wherever β < 1, so the pre- and post-roll only carry the motion copy's own tracking and the
editor's idle reaction torque, faded in and out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from retouch_console.backend.control.types import checked_alpha
from retouch_console.backend.edits.time_warp import check_factor, uniform_positions, warp
from retouch_console.errors import RefusedError

#: Edit speeds accepted, relative to the parent's timing (issue: ×0.25 … ×5).
MIN_EDIT_SPEED, MAX_EDIT_SPEED = 0.25, 5.0
#: Default blend time [s] and the least pre-/post-roll [s] of context.
DEFAULT_BLEND, MIN_ROLL = 0.5, 0.5


def raised_cosine(x: np.ndarray) -> np.ndarray:
    """0 for x ≤ 0, 1 for x ≥ 1, ½(1 − cos πx) between: a ramp with zero slope at both ends."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return 0.5 * (1.0 - np.cos(np.pi * x))


def _ramp(t: np.ndarray, start: float, width: float) -> np.ndarray:
    if width <= 1e-12:  # no ramp: a step
        return (np.asarray(t) >= start).astype(float)
    return raised_cosine((np.asarray(t, dtype=float) - start) / width)


@dataclass(frozen=True)
class Segment:
    """A segment edit's plan. Times [s] in the parent's own time; ``alpha`` the plateau α."""

    start: float
    end: float
    edit_speed: float = 1.0
    blend: float = DEFAULT_BLEND
    pre_roll: float | None = None
    post_roll: float | None = None
    alpha: float = 0.5

    def __post_init__(self) -> None:
        for name in ("start", "end", "blend"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise RefusedError(f"segment {name} must be a finite number, not {value!r}")
        if self.start < 0:
            raise RefusedError(f"segment {self.start:g}-{self.end:g} starts before 0 s")
        if self.end <= self.start:
            raise RefusedError(f"segment {self.start:g}-{self.end:g}: t1 must come after t0")
        speed = check_factor(self.edit_speed, "edit speed")
        if not MIN_EDIT_SPEED <= speed <= MAX_EDIT_SPEED:
            raise RefusedError(f"edit speed ×{speed:g} is outside ×{MIN_EDIT_SPEED:g} .. ×{MAX_EDIT_SPEED:g}")
        if self.blend < 0:
            raise RefusedError(f"blend {self.blend:g} s must be >= 0")
        for name in ("pre_roll", "post_roll"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value >= 0):
                raise RefusedError(f"{name.replace('_', '-')} {value} s must be a finite number >= 0")
        checked_alpha(self.alpha)

    # ---- derived ---------------------------------------------------------------------------

    @property
    def pre(self) -> float:
        """Pre-roll [s]: given, else the blend time, at least :data:`MIN_ROLL`."""
        return self.pre_roll if self.pre_roll is not None else max(self.blend, MIN_ROLL)

    @property
    def post(self) -> float:
        return self.post_roll if self.post_roll is not None else max(self.blend, MIN_ROLL)

    @property
    def ramp(self) -> float:
        """Width [s] of each α ramp: the blend, at most half the segment."""
        return min(self.blend, 0.5 * (self.end - self.start))

    def check_within(self, duration: float) -> None:
        """Refuse a segment that does not lie inside a recording of ``duration`` [s]."""
        if self.end > duration + 1e-9:
            raise RefusedError(
                f"segment {self.start:g}-{self.end:g} lies outside the recording (0-{duration:.3f} s)"
            )

    def window(self, duration: float) -> tuple[float, float]:
        """The replayed parent-time window [s], clipped to [0, duration]."""
        return max(0.0, self.start - self.pre), min(duration, self.end + self.post)

    def window_rows(self, n_rows: int, period: float) -> tuple[int, int]:
        """Parent rows [i0, i1) of the window."""
        w0, w1 = self.window(n_rows * period)
        i0 = max(0, int(math.floor(w0 / period + 1e-9)))
        i1 = min(n_rows, int(math.ceil(w1 / period - 1e-9)) + 1)
        return i0, i1

    def alpha_shape(self, t: np.ndarray) -> np.ndarray:
        """α(t)/α over parent time t [s]: 0 outside [t0, t1], raised-cosine ramps inside."""
        r = self.ramp
        return _ramp(t, self.start, r) * (1.0 - _ramp(t, self.end - r, r))

    def alpha_at(self, t: np.ndarray, alpha: float | None = None) -> np.ndarray:
        """The scheduled α at parent time t [s] (plateau ``alpha``, default the segment's)."""
        return (self.alpha if alpha is None else alpha) * self.alpha_shape(t)

    def splice_weight(self, t: np.ndarray, duration: float) -> np.ndarray:
        """β(t): 1 on [t0, t1], raised-cosine ramps over the (clipped) pre- and post-roll."""
        w0, w1 = self.window(duration)
        rise = _ramp(t, w0, self.start - w0) if self.start > w0 else (np.asarray(t) >= w0).astype(float)
        fall = (
            1.0 - _ramp(t, self.end, w1 - self.end) if w1 > self.end else (np.asarray(t) <= w1).astype(float)
        )
        return rise * fall

    def describe(self) -> str:
        """The α schedule in words (stored in the lineage)."""
        return (
            f"raised cosine: 0 -> alpha over {self.ramp:g} s from {self.start:g} s, alpha -> 0 over "
            f"{self.ramp:g} s to {self.end:g} s; 0 elsewhere"
        )


def map_back(samples: np.ndarray, edit_speed: float, *, velocity: bool, rows: int) -> np.ndarray:
    """An edit take's rows (M, …) played at ``edit_speed``, on the parent's time base: the
    speed-up rule with k = 1 / edit_speed (velocities × k), ``rows`` long at most."""
    k = 1.0 / check_factor(edit_speed, "edit speed")
    positions = uniform_positions(len(samples), k)[:rows]
    return warp(samples, positions, np.full(len(positions), k) if velocity else None)


def map_to_parent(
    samples: np.ndarray, source_rows: np.ndarray, rows: np.ndarray, *, velocity: bool
) -> np.ndarray:
    """An edit take's rows (M, …), each taken at parent row ``source_rows[m]`` (fractional,
    increasing), resampled at the parent ``rows``: the speed-up rule in reverse. Velocities are
    divided by the take's local speed factor k = d source_rows / dm (a take played ×0.5 has half
    the parent's velocities). Works for any take: a uniform edit speed or a lead-in at ×1 that
    slows into the window."""
    source_rows = np.asarray(source_rows, dtype=float)
    if len(source_rows) < 2 or (np.diff(source_rows) <= 0).any():
        raise RefusedError("an edit take's parent times must increase")
    positions = np.interp(rows, source_rows, np.arange(len(source_rows), dtype=float))
    if not velocity:
        return warp(samples, positions, None)
    k = np.gradient(source_rows)
    return warp(samples, positions, 1.0 / np.interp(positions, np.arange(len(k), dtype=float), k))


def lead_in_positions(segment: Segment, n_rows: int, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Parent row positions and speed factors of a segment edit with a lead-in: the recording
    from its start at its own speed, slowing (smoothly, over the pre-roll's first half) to the
    edit speed before the window begins, played to the window's end."""
    from retouch_console.backend.edits.time_warp import SpeedInterval, SpeedProfile, warp_positions

    w0, w1 = segment.window(n_rows * period)
    border = min(segment.pre, w0) if w0 > 0 else 0.0
    start = max(0.0, w0 - border / 2)
    profile = SpeedProfile((SpeedInterval(start, np.inf, segment.edit_speed),), border)
    positions, factor = warp_positions(profile, n_rows, period)
    keep = positions <= w1 / period + 1e-9
    return positions[keep], factor[keep]


def splice(parent: np.ndarray, edit: np.ndarray, i0: int, weight: np.ndarray) -> np.ndarray:
    """The child rows: ``parent`` (N, …) with rows i0 .. i0+len(weight) blended towards
    ``edit`` (already on the parent's time base, at least len(weight) rows) by ``weight``.

    Rows where the weight is 0 are the parent's, bit for bit.
    """
    parent = np.asarray(parent, dtype=float)
    m = len(weight)
    if i0 < 0 or i0 + m > len(parent) or len(edit) < m:
        raise RefusedError("the edit does not fit its window in the parent")
    out = parent.copy()
    w = np.asarray(weight, dtype=float).reshape((-1,) + (1,) * (parent.ndim - 1))
    inside = np.asarray(weight) > 0
    blended = parent[i0 : i0 + m] + w * (np.asarray(edit[:m], dtype=float) - parent[i0 : i0 + m])
    out[i0 : i0 + m][inside] = blended[inside]
    return out
