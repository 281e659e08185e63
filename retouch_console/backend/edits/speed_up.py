"""Speed-up of recorded motion data by a factor k: the uniform case of a time warp.

Speed-up (paper, "Experimental steps"): keep every k-th sample, multiply only the
angular-velocity commands by k, keep angles and torques as they are and keep the tick period:
a 24 s recording becomes 8 s at k = 3. A non-integer k resamples honestly: the new sample i is
the original signal at time i·k·T, linearly interpolated between the two recorded samples
around it (integer k gives exactly every k-th sample). The rule itself lives in
:mod:`retouch_console.backend.edits.time_warp`, shared with re-timing and segment edits.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from retouch_console.backend.edits.time_warp import check_factor, uniform_positions, warp
from retouch_console.errors import RefusedError


def sped_up_length(n_samples: int, k: float) -> int:
    """Number of samples of an ``n_samples`` recording sped up by ``k`` (indices 0, k, 2k, … ≤ N−1)."""
    return len(uniform_positions(n_samples, k)) if n_samples > 0 else 0


def speed_up(samples: np.ndarray, k: float, *, velocity: bool) -> np.ndarray:
    """Speed ``samples`` (N, n) up by ``k`` > 0; multiply by k when they are velocities [rad/s].

    Integer k keeps rows 0, k, 2k, … unchanged (×k for velocities); k = 1 is the identity (a
    copy). Non-integer k interpolates linearly at fractional rows i·k; k < 1 slows down. Refuses
    a k that is not a positive finite number or samples that are not a 2-D array.
    """
    k = check_factor(k)
    samples = np.asarray(samples, dtype=float)
    if samples.ndim != 2:
        raise RefusedError(f"speed-up needs samples of shape (N, joints), not {samples.shape}")
    positions = uniform_positions(len(samples), k)
    return warp(samples, positions, np.full(len(positions), k) if velocity else None)


def speed_up_time(time: np.ndarray, k: float) -> np.ndarray:
    """The time stamps [s] of a sped-up recording: the same tick period, N/k samples from t0."""
    k = check_factor(k)
    time = np.asarray(time, dtype=float)
    if len(time) < 2:
        return time.copy()
    period = (time[-1] - time[0]) / (len(time) - 1)
    return time[0] + period * np.arange(sped_up_length(len(time), k))


def sped_up_peak(velocity: np.ndarray, k: float) -> np.ndarray:
    """Per joint, the largest |velocity| [rad/s] of ``velocity`` (N, J) [rad/s] sped up by ``k``:
    what a run at ×k plays (the same rows :func:`speed_up` gives, not just k × the peak)."""
    return np.max(np.abs(speed_up(velocity, k, velocity=True)), axis=0)


def speed_limit_excess(
    velocities: Sequence[np.ndarray],
    k: float,
    limit: np.ndarray,
    joint_names: Sequence[str],
    headroom: float = 1.0,
) -> str | None:
    """What a recording sped up by ``k`` would exceed, in one line, or None when within.

    velocities: the recording's velocity tracks [rad/s], each (N, J) (the command the run plays,
    and the follower's own, whose overshoot the command alone hides); limit (J,) [rad/s]: each
    joint's velocity limit. Names the joint furthest over its limit and the largest factor that
    keeps every joint's peak within ``headroom`` × its limit (a following arm overshoots the
    velocity it is played: measured, ×1.77 of a take whose peak then reached 99.9 % of the limit
    tripped it)."""
    k = check_factor(k)
    limit = np.asarray(limit, dtype=float)
    peak = np.max([sped_up_peak(v, k) for v in velocities], axis=0)
    ratio = peak / limit
    j = int(np.argmax(ratio))
    if ratio[j] <= 1.0:
        return None
    # the peak grows about as k does; rounded down, so the factor named is never over
    within = math.floor(100 * k * headroom / ratio[j]) / 100
    share = "" if headroom == 1.0 else f" {100 * headroom:.0f} % of"
    return (
        f"at ×{k:g} {joint_names[j]} would move at {peak[j]:.2f} rad/s, over its limit of"
        f" {limit[j]:.2f} rad/s (the safety stop); ×{within:.2f} or less keeps every joint within"
        f"{share} its limit"
    )
