"""Time warps of recorded motion data: one resampling rule for speed-up and re-timing.

A time warp maps each row i of the new recording (child time i·T) to a parent time s_i, read
from the parent by linear interpolation between its two rows around s_i. Angles are resampled,
velocities resampled and multiplied by the local speed factor k(s_i) = ds/dt (the chain rule:
the same motion done k times faster has k times the velocity), torques resampled and kept as
they are (the paper's speed-up: "tripling only the angular velocity command values").

- The uniform warp (one k everywhere) is the paper's speed-up: s_i = i·k·T, so an integer k
  keeps every k-th row unchanged and multiplies the velocities by k
  (:func:`retouch_console.backend.edits.speed_up.speed_up` is this case).
- A :class:`SpeedProfile` is piecewise: parent-time intervals with their own factor, ×1 where
  none is given. Its borders are smooth: the factor passes from one value to the next over
  ``border`` seconds centred on each interval edge, along a blend whose slope is a raised cosine
  (the piecewise factor convolved with a Hann window), so the re-timed velocity has no jump.
  Child time τ(s) = ∫ ds / k(s); the rows sit at τ = i·T.

Pure array code (no recordings, no I/O); every cost is linear in the number of rows.
"""

from __future__ import annotations

import math
import numbers
import re
from dataclasses import dataclass

import numpy as np

from retouch_console.errors import RefusedError

#: Default width [s] of a profile's smooth border (the factor's raised-cosine blend).
DEFAULT_BORDER = 0.25
#: The speed factors a profile or an edit accepts, relative to the parent's timing.
MIN_FACTOR, MAX_FACTOR = 0.05, 20.0


def check_factor(k: object, what: str = "speed factor") -> float:
    """``k`` (a real number, not a bool or a text) as a positive finite float; RefusedError (one
    line) otherwise. The one check of a speed factor: edits, the store, the runtime, the CLI."""
    if isinstance(k, bool) or not isinstance(k, numbers.Real):
        raise RefusedError(f"{what} must be a number, not {k!r}")
    value = float(k)
    if not (math.isfinite(value) and value > 0.0):
        raise RefusedError(f"{what} must be a positive number (< 1 slows down), not {k}")
    return value


@dataclass(frozen=True)
class SpeedInterval:
    """Parent time [start, end] [s] played ×factor."""

    start: float
    end: float
    factor: float


@dataclass(frozen=True)
class SpeedProfile:
    """Ordered, non-overlapping parent-time intervals with their speed factors; ×1 elsewhere.

    border: width [s] of the factor's smooth blend at every interval edge (its slope a raised cosine).
    """

    intervals: tuple[SpeedInterval, ...]
    border: float = DEFAULT_BORDER

    def __post_init__(self) -> None:
        if not self.intervals:
            raise RefusedError("a speed profile needs at least one interval T0-T1:K")
        previous = -math.inf
        for interval in self.intervals:
            t0, t1 = interval.start, interval.end
            if not math.isfinite(t0) or math.isnan(t1):
                raise RefusedError(f"profile interval {t0:g}-{t1:g}: times must be finite")
            if t0 < 0:
                raise RefusedError(f"profile interval {t0:g}-{t1:g} starts before 0 s")
            if t1 <= t0:
                raise RefusedError(f"profile interval {t0:g}-{t1:g}: its end must come after its start")
            if t0 < previous:
                raise RefusedError(
                    f"profile interval {t0:g}-{t1:g} overlaps or precedes the one before (intervals"
                    " must be ordered and must not overlap)"
                )
            check_factor(interval.factor, f"speed factor of {t0:g}-{t1:g}")
            previous = t1
        if not (math.isfinite(self.border) and self.border >= 0):
            raise RefusedError(f"profile border {self.border} must be a finite number >= 0 s")

    @classmethod
    def parse(cls, text: str, border: float = DEFAULT_BORDER) -> SpeedProfile:
        """``"T0-T1:K,T1-T2:K,…"`` (parent seconds, factors) -> a profile; RefusedError if malformed."""
        items = [item.strip() for item in str(text).split(",") if item.strip()]
        if not items:
            raise RefusedError("--profile needs intervals like 0-5.5:4,7-9:1.5")
        pattern = re.compile(r"^([^:]+?)-([^:-][^:]*):(.+)$")
        intervals = []
        for item in items:
            match = pattern.match(item)
            if match is None:
                raise RefusedError(f"profile interval '{item}' must look like T0-T1:K (e.g. 0-5.5:4)")
            try:
                t0, t1 = float(match.group(1)), float(match.group(2))
            except ValueError:
                raise RefusedError(f"profile interval '{item}': times must be numbers") from None
            what = f"speed factor of '{item}'"
            try:
                k = check_factor(float(match.group(3)), what)
            except ValueError:
                raise RefusedError(f"{what} must be a number, not {match.group(3)!r}") from None
            if not MIN_FACTOR <= k <= MAX_FACTOR:
                raise RefusedError(
                    f"speed factor {k:g} of '{item}' is outside ×{MIN_FACTOR:g} .. ×{MAX_FACTOR:g}"
                )
            if not (math.isfinite(t0) and math.isfinite(t1)):
                raise RefusedError(f"profile interval '{item}': times must be finite")
            intervals.append(SpeedInterval(t0, t1, k))
        return cls(tuple(intervals), border)

    @classmethod
    def uniform(cls, k: float) -> SpeedProfile:
        """×k everywhere (the paper's speed-up)."""
        return cls((SpeedInterval(0.0, math.inf, check_factor(k)),), 0.0)

    def __str__(self) -> str:
        return ",".join(f"{i.start:g}-{i.end:g}:{i.factor:g}" for i in self.intervals)

    @property
    def uniform_factor(self) -> float | None:
        """The one factor of a profile that covers all time with a single interval (else None)."""
        if len(self.intervals) == 1 and self.intervals[0].start == 0.0 and math.isinf(self.intervals[0].end):
            return self.intervals[0].factor
        return None

    def check_within(self, duration: float) -> None:
        """Refuse intervals that start at or beyond the recording's end ``duration`` [s], and a
        border wider than the recording (or than the default border, for a very short one): the
        blend's window is ``border`` seconds of rows, so an absurd width is an absurd allocation."""
        widest = max(duration, DEFAULT_BORDER)
        if self.border > widest:
            raise RefusedError(
                f"profile border {self.border:g} s is wider than the recording ({duration:.3f} s);"
                f" choose at most {widest:g} s"
            )
        for i in self.intervals:
            if i.end > duration + 1e-9 and not math.isinf(i.end):
                raise RefusedError(
                    f"profile interval {i.start:g}-{i.end:g} reaches beyond the recording ({duration:.3f} s)"
                )

    def child_duration(self, duration: float) -> float:
        """The length [s] of a ``duration`` recording played by this profile, borders left out
        (each interval's part within the recording lasts len / k): what an edit would write."""
        out = duration
        for i in self.intervals:
            inside = max(0.0, min(i.end, duration) - i.start)
            out += inside * (1.0 / i.factor - 1.0)
        return out

    def factor_on(self, n_rows: int, period: float) -> np.ndarray:
        """k at every parent row i·period (n_rows,): the piecewise factor blended at its borders."""
        t = np.arange(n_rows) * period
        k = np.ones(n_rows)
        for i in self.intervals:
            k[(t >= i.start) & (t < i.end)] = i.factor
        width = int(round(self.border / period))
        if width >= 2 and n_rows > 1:
            kernel = np.hanning(width + 2)[1:-1]  # raised cosine, no zero ends
            kernel /= kernel.sum()
            half = len(kernel) // 2
            padded = np.concatenate([np.full(half, k[0]), k, np.full(len(kernel) - 1 - half, k[-1])])
            k = np.convolve(padded, kernel, mode="valid")
        return k


def uniform_positions(n_rows: int, k: float) -> np.ndarray:
    """Parent row positions of a ×k speed-up: 0, k, 2k, … ≤ n_rows − 1 (fractional for non-integer k)."""
    k = check_factor(k)
    if n_rows <= 0:
        return np.zeros(0)
    count = int(math.floor((n_rows - 1) / k + 1e-9)) + 1
    return np.arange(count) * k


def warp_positions(profile: SpeedProfile, n_rows: int, period: float) -> tuple[np.ndarray, np.ndarray]:
    """Parent row positions (fractional) of every child row, and the speed factor there.

    Child time τ(s) = ∫ ds / k(s) (trapezoids over the parent rows); child row i sits at τ = i·T.
    The uniform profile gives exactly :func:`uniform_positions`.
    """
    k = profile.uniform_factor
    if k is not None:
        positions = uniform_positions(n_rows, k)
        return positions, np.full(len(positions), k)
    factor = profile.factor_on(n_rows, period)
    if n_rows < 2:
        return np.zeros(min(n_rows, 1)), factor[:1].copy()
    # child time of each parent row, in rows of the child (τ / T)
    child = np.concatenate([[0.0], np.cumsum(0.5 * (1.0 / factor[1:] + 1.0 / factor[:-1]))])
    count = int(math.floor(child[-1] + 1e-9)) + 1
    positions = np.interp(np.arange(count, dtype=float), child, np.arange(n_rows, dtype=float))
    return positions, np.interp(positions, np.arange(n_rows, dtype=float), factor)


def resample_rows(samples: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """Rows of ``samples`` (N, …) at fractional ``positions`` (M,), linearly interpolated.

    Integer positions give the rows themselves, bit for bit (a speed-up by an integer k copies).
    """
    samples = np.asarray(samples, dtype=float)
    positions = np.asarray(positions, dtype=float)
    n = samples.shape[0]
    if n == 0:
        raise RefusedError("cannot resample an empty recording")
    low = np.clip(np.floor(positions).astype(np.int64), 0, n - 1)
    frac = positions - low
    if not frac.any():
        return samples[low].copy()
    high = np.minimum(low + 1, n - 1)
    shape = (-1,) + (1,) * (samples.ndim - 1)
    frac = frac.reshape(shape)
    out = samples[low] * (1.0 - frac) + samples[high] * frac
    exact = (frac == 0.0).reshape(-1)
    out[exact] = samples[low[exact]]  # keep rows hit exactly bit for bit
    return out


def warp(samples: np.ndarray, positions: np.ndarray, factor: np.ndarray | None) -> np.ndarray:
    """Resampled rows; with ``factor`` (M,) they are velocities and are multiplied by it."""
    out = resample_rows(samples, positions)
    if factor is not None:
        out *= np.asarray(factor, dtype=float).reshape((-1,) + (1,) * (out.ndim - 1))
    return out


def warp_mask(mask: np.ndarray, positions: np.ndarray) -> np.ndarray:
    """A boolean per-row mask at fractional positions: true where either neighbouring row is."""
    mask = np.asarray(mask, dtype=bool)
    n = mask.shape[0]
    low = np.clip(np.floor(positions).astype(np.int64), 0, n - 1)
    high = np.where(positions > low, np.minimum(low + 1, n - 1), low)
    return mask[low] | mask[high]
