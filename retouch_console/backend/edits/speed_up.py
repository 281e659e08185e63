"""Speed-up of recorded motion data by a factor k: the uniform case of a time warp.

Speed-up (paper, "Experimental steps"): keep every k-th sample, multiply only the
angular-velocity commands by k, keep angles and torques as they are and keep the tick period:
a 24 s recording becomes 8 s at k = 3. A non-integer k resamples honestly: the new sample i is
the original signal at time i·k·T, linearly interpolated between the two recorded samples
around it (integer k gives exactly every k-th sample). The rule itself lives in
:mod:`retouch_console.backend.edits.time_warp`, shared with re-timing and segment edits.
"""

from __future__ import annotations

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
