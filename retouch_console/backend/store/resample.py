"""Resampling a recording's signals to the rate a policy runs at (exports), anti-aliased.

Taking every n-th tick of a 500 Hz signal folds everything above the new Nyquist frequency
(vibration, torque noise, the pseudo-differentiated velocity's ripple) back into the band a
policy learns from. Here each output sample is instead a Kaiser-windowed sinc low-pass of the
input evaluated at the output's instant, so the output rate need not divide the input rate
(500 Hz → 30 Hz) and a component above the new Nyquist is attenuated by at least
:data:`STOPBAND_DB`. The filter is linear-phase and centred on the output instant: no delay.

Step-like signals (the ReTouch ratio α) are not filtered — a sinc rings on a step and would
leave α outside [0, 1] — but held: each output takes the value in effect at its instant. A mask
(the edited rows) is true at an output when any tick it covers is; a time axis (the parent time
each row came from) is interpolated linearly.
"""

from __future__ import annotations

import math

import numpy as np

from retouch_console.errors import RecordingError

#: Attenuation of every component above the output's Nyquist frequency [dB].
STOPBAND_DB = 60.0
#: The pass band ends at this fraction of the output's Nyquist frequency; the transition band
#: runs from there to the Nyquist frequency itself.
PASSBAND_FRACTION = 0.8
# Output samples per block of the filter (one gather stays in the cache).
_BLOCK = 32
# Phases of an output instant between two input ticks that get their own weights.
_PHASES = 1024


def check_output_rate(rate_in: float, rate_out: float) -> None:
    """Refuse a non-positive rate or one above the input's [Hz] (up-sampling adds nothing)."""
    if not (math.isfinite(rate_out) and rate_out > 0):
        raise RecordingError(f"output rate must be a positive number of Hz, not {rate_out:g}")
    if rate_out > rate_in * (1 + 1e-9):
        raise RecordingError(
            f"output rate {rate_out:g} Hz is above the recording's {rate_in:g} Hz: only down-sampling is done"
        )


def output_count(n_in: int, rate_in: float, rate_out: float) -> int:
    """Number of output samples [k/rate_out for k = 0 … M-1] that lie within the input's span."""
    if n_in <= 0:
        return 0
    return int(math.floor((n_in - 1) * rate_out / rate_in + 1e-9)) + 1


def _positions(n_in: int, rate_in: float, rate_out: float) -> np.ndarray:
    """Where each output sample lies, in input ticks (fractional)."""
    return np.arange(output_count(n_in, rate_in, rate_out)) * (rate_in / rate_out)


def kaiser_beta(attenuation_db: float) -> float:
    """Kaiser's window parameter β for a stop-band attenuation [dB] (Kaiser's formula)."""
    a = attenuation_db
    if a > 50:
        return 0.1102 * (a - 8.7)
    if a >= 21:
        return 0.5842 * (a - 21) ** 0.4 + 0.07886 * (a - 21)
    return 0.0


def filter_half_width(rate_in: float, rate_out: float) -> int:
    """Half the filter's length [input ticks] for :data:`STOPBAND_DB` over the transition band
    (Kaiser's length estimate)."""
    transition = (1 - PASSBAND_FRACTION) * 0.5 * rate_out / rate_in  # [cycles per input tick]
    taps = (STOPBAND_DB - 7.95) / (2.285 * 2 * math.pi * transition)
    return max(1, math.ceil(taps / 2))


def lowpass_resample(values: np.ndarray, rate_in: float, rate_out: float) -> np.ndarray:
    """``values`` (N, ...) sampled at ``rate_in`` [Hz], low-passed below ``rate_out``'s Nyquist
    frequency and evaluated at k / rate_out for k = 0 … M-1 (M = :func:`output_count`).

    The ends are extended by their first and last values (a recording starts and ends at rest),
    and every output's weights sum to one, so a constant passes exactly. ``rate_out ==
    rate_in`` returns a copy, unfiltered. Returns float64 (M, ...).
    """
    check_output_rate(rate_in, rate_out)
    values = np.asarray(values, dtype=np.float64)
    n = values.shape[0]
    if n == 0 or math.isclose(rate_out, rate_in, rel_tol=1e-9):
        return values.copy()
    positions = _positions(n, rate_in, rate_out)
    half = filter_half_width(rate_in, rate_out)
    cutoff = 0.5 * (1 + PASSBAND_FRACTION) / 2 * rate_out / rate_in  # mid-transition [cycles/tick]
    beta = kaiser_beta(STOPBAND_DB)
    flat = values.reshape(n, -1)
    out = np.empty((positions.shape[0], flat.shape[1]))
    taps = np.arange(-half, half + 1)  # [ticks] around the tick at or before each output
    # The weights depend only on where an output falls between two ticks: one row per phase
    # (quantized to 1/_PHASES of a tick, < 2 µs at 500 Hz), computed once.
    nearest = np.floor(positions).astype(np.int64)
    phase, which = np.unique(np.round((positions - nearest) * _PHASES).astype(np.int64), return_inverse=True)
    offset = taps[None, :] - phase[:, None] / _PHASES  # [ticks] from the output instant
    inside = np.clip(1 - (offset / (half + 1)) ** 2, 0, None)
    weights = 2 * cutoff * np.sinc(2 * cutoff * offset) * np.i0(beta * np.sqrt(inside))
    weights /= weights.sum(axis=1, keepdims=True)
    # Every output's window of 2·half+1 ticks, as a view of the input with its ends held.
    padded = np.concatenate([np.repeat(flat[:1], half, axis=0), flat, np.repeat(flat[-1:], half, axis=0)])
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1, axis=0)  # (N, C, taps)
    for start in range(0, positions.shape[0], _BLOCK):
        stop = min(start + _BLOCK, positions.shape[0])
        block = windows[np.minimum(nearest[start:stop], n - 1)]  # (B, C, taps)
        out[start:stop] = (block @ weights[which[start:stop], :, None])[:, :, 0]
    return out.reshape((positions.shape[0], *values.shape[1:]))


def hold_resample(values: np.ndarray, rate_in: float, rate_out: float) -> np.ndarray:
    """``values`` (N, ...) at k / rate_out: the input tick in effect at each output instant (the
    last tick at or before it). For step-like signals (α), which a low-pass would ring on."""
    check_output_rate(rate_in, rate_out)
    values = np.asarray(values)
    if values.shape[0] == 0:
        return values.copy()
    index = np.floor(_positions(values.shape[0], rate_in, rate_out) + 1e-9).astype(np.int64)
    return values[np.minimum(index, values.shape[0] - 1)]


def any_resample(mask: np.ndarray, rate_in: float, rate_out: float) -> np.ndarray:
    """A per-tick boolean ``mask`` (N,) at k / rate_out: output k is true when any input tick it
    covers is true. Output k covers the ticks within half an output period of its instant (the
    span its centred low-pass speaks for; a tick exactly halfway counts for both neighbours), so
    a flag as short as one tick is never dropped. Equal rates return a copy."""
    check_output_rate(rate_in, rate_out)
    mask = np.asarray(mask, dtype=bool)
    n = mask.shape[0]
    if n == 0:
        return mask.copy()
    positions = _positions(n, rate_in, rate_out)
    half = 0.5 * rate_in / rate_out  # [ticks]
    first = np.clip(np.ceil(positions - half - 1e-9), 0, n - 1).astype(np.int64)
    last = np.clip(np.floor(positions + half + 1e-9), 0, n - 1).astype(np.int64)
    counts = np.concatenate([[0], np.cumsum(mask)])  # flags before each tick
    return counts[last + 1] > counts[first]


def linear_resample(values: np.ndarray, rate_in: float, rate_out: float) -> np.ndarray:
    """A smooth, monotone per-tick signal (N,) (a time axis such as ``source_time``) at
    k / rate_out, linearly interpolated between the ticks either side: float64 (M,), monotone
    when the input is (a low-pass would ring where it bends)."""
    check_output_rate(rate_in, rate_out)
    values = np.asarray(values, dtype=np.float64)
    n = values.shape[0]
    if n == 0:
        return values.copy()
    return np.interp(_positions(n, rate_in, rate_out), np.arange(n), values)


def held_frame_index(frame_time: np.ndarray, sample_time: np.ndarray) -> np.ndarray:
    """For each sample instant [s], the index of the last frame taken at or before it (the first
    frame for instants before it): how a 30 Hz camera is put beside joint samples at another rate."""
    index = np.searchsorted(np.asarray(frame_time), np.asarray(sample_time), side="right") - 1
    return np.clip(index, 0, max(0, len(frame_time) - 1))
