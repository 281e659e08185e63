"""Checks every recording passes before it is written and after it is read.

Each failure is a one-line :class:`RecordingError` that starts with ``where`` (the file, or the
recording's name) and names the problem.
"""

from __future__ import annotations

import math

import numpy as np

from retouch_console.backend.store.recording import (
    OPERATIONS,
    QUALITIES,
    SCALARS,
    UNITS,
    Recording,
    RecordingMeta,
)
from retouch_console.errors import RecordingError

#: How far the mean period of the time vector may stray from 1/rate (relative). Loose enough for
#: a hardware loop that timestamps with its clock, tight enough to catch a wrong rate.
RATE_TOLERANCE = 0.05


def fail(where: str, problem: str) -> RecordingError:
    """The error to raise: ``<where>: <problem>`` on one line."""
    return RecordingError(f"{where}: {' '.join(problem.split())}")


def check_rate(where: str, rate: object) -> float:
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.integer, np.floating)):
        raise fail(where, f"rate must be a number, not {type(rate).__name__}")
    rate = float(rate)
    if not math.isfinite(rate) or rate <= 0:
        raise fail(where, f"rate {rate} Hz must be positive and finite")
    return rate


def check_array(where: str, key: str, values: np.ndarray, shape: tuple[int, ...]) -> None:
    """Shape, numeric dtype and finiteness of one array."""
    if values.shape != shape:
        if len(shape) == 2 and values.ndim == 2 and values.shape[0] == shape[0]:
            raise fail(where, f"'{key}' has {values.shape[1]} joints, expected {shape[1]}")
        raise fail(where, f"'{key}' has shape {values.shape}, expected {shape}")
    if not np.issubdtype(values.dtype, np.number) or np.issubdtype(values.dtype, np.complexfloating):
        raise fail(where, f"'{key}' has dtype {values.dtype}, expected float64")
    finite = np.isfinite(values)
    if not finite.all():
        tick, *joint = np.argwhere(~finite)[0]
        at = f"tick {tick}" + (f", joint {joint[0] + 1}" if joint else "")
        raise fail(where, f"'{key}' contains NaN or inf (first at {at})")


def check_time(where: str, time: np.ndarray, rate: float) -> None:
    """Strictly increasing, and its mean period within :data:`RATE_TOLERANCE` of 1/rate."""
    if time.shape[0] == 0:
        raise fail(where, "recording has no samples")
    steps = np.diff(time)
    if (steps <= 0).any():
        tick = int(np.argmax(steps <= 0)) + 1
        raise fail(
            where, f"time is not increasing (at tick {tick}: {time[tick - 1]!r} then {time[tick]!r} s)"
        )
    if time.shape[0] >= 2:
        period = (time[-1] - time[0]) / (time.shape[0] - 1)
        if abs(period * rate - 1.0) > RATE_TOLERANCE:
            raise fail(
                where,
                f"rate {rate:g} Hz is inconsistent with the time vector (mean period {period * 1e3:.4g} ms,"
                f" expected {1e3 / rate:.4g} ms)",
            )


def check_recording(rec: Recording, where: str) -> None:
    """Everything :func:`check_array` and :func:`check_time` check, plus names and metadata."""
    rate = check_rate(where, rec.rate)
    names = rec.joint_names
    if len(names) == 0 or len(set(names)) != len(names) or not all(isinstance(n, str) and n for n in names):
        raise fail(where, f"joint names must be distinct non-empty strings, not {list(names)}")
    if "follower" not in rec.units:
        raise fail(where, "has no follower unit")
    unknown = set(rec.units) - set(UNITS)
    if unknown:
        raise fail(where, f"unknown unit(s) {sorted(unknown)} (known: {', '.join(UNITS)})")
    time = np.asarray(rec.time)
    if time.ndim != 1:
        raise fail(where, f"'time' has shape {time.shape}, expected (N,)")
    check_array(where, "time", time, time.shape)
    shape = (time.shape[0], len(names))
    for key, values in rec.arrays().items():
        if key != "time" and key not in SCALARS and key != "edited":
            check_array(where, key, np.asarray(values), shape)
    if rec.alpha is not None:
        alpha = np.asarray(rec.alpha)
        check_array(where, "alpha", alpha, time.shape)
        if ((alpha < 0.0) | (alpha > 1.0)).any():
            tick = int(np.argmax((alpha < 0.0) | (alpha > 1.0)))
            raise fail(where, f"'alpha' {alpha[tick]!r} at tick {tick} is outside [0, 1]")
    if rec.source_time is not None:
        source = np.asarray(rec.source_time)
        check_array(where, "source_time", source, time.shape)
        if (np.diff(source) < 0).any():
            tick = int(np.argmax(np.diff(source) < 0)) + 1
            raise fail(where, f"'source_time' goes back at tick {tick} (it must be monotone)")
    if rec.edited is not None:
        edited = np.asarray(rec.edited)
        if edited.shape != time.shape or edited.dtype != np.bool_:
            raise fail(where, f"'edited' must be a boolean mask of shape {time.shape}")
    check_time(where, time, rate)
    check_meta(rec.meta, where)


def check_meta(meta: RecordingMeta, where: str) -> None:
    """Types and ranges of the metadata (a journal header or a caller may hold anything)."""
    for key in ("robot", "backend", "controller", "operation", "created", "software_version"):
        if not isinstance(getattr(meta, key), str):
            raise fail(where, f"metadata '{key}' must be a string")
    for key in ("parent", "outcome", "name"):
        if getattr(meta, key) is not None and not isinstance(getattr(meta, key), str):
            raise fail(where, f"metadata '{key}' must be a string or absent")
    if not isinstance(meta.incomplete, bool):
        raise fail(where, "metadata 'incomplete' must be true or false")
    if not isinstance(meta.params, dict) or not all(isinstance(k, str) and k for k in meta.params):
        raise fail(where, "metadata 'params' must map names to values")
    for key in ("speed_factor", "alpha"):
        value = getattr(meta, key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise fail(where, f"metadata '{key}' must be a number")
    if meta.quality not in QUALITIES:
        raise fail(where, f"quality '{meta.quality}' is not one of {', '.join(QUALITIES)}")
    if not isinstance(meta.notes, str) or not all(isinstance(t, str) and t for t in meta.tags):
        raise fail(where, "metadata 'notes' must be text and 'tags' non-empty texts")
    if meta.operation not in OPERATIONS:
        raise fail(where, f"operation '{meta.operation}' is not one of {', '.join(OPERATIONS)}")
    if not (math.isfinite(meta.speed_factor) and meta.speed_factor > 0):
        raise fail(where, f"speed factor {meta.speed_factor} must be positive and finite")
    if meta.alpha is not None and not 0.0 <= meta.alpha <= 1.0:
        raise fail(where, f"alpha {meta.alpha} must be within [0, 1]")
    for key in ("edit_speed", "blend", "pre_roll", "post_roll", "profile_border"):
        value = getattr(meta, key)
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise fail(where, f"metadata '{key}' must be a finite number")
        if value < 0 or (key == "edit_speed" and value <= 0):
            raise fail(
                where, f"metadata '{key}' {value} must be {'positive' if key == 'edit_speed' else '>= 0'}"
            )
    for key in ("alpha_schedule", "speed_profile", "lineage", "policy"):
        if getattr(meta, key) is not None and not isinstance(getattr(meta, key), str):
            raise fail(where, f"metadata '{key}' must be text or absent")
    if meta.segment is not None:
        seg = meta.segment
        if (
            not isinstance(seg, tuple)
            or len(seg) != 2
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in seg
            )
            or not seg[1] > seg[0]
        ):
            raise fail(where, f"metadata 'segment' must be two finite times t0 < t1, not {seg!r}")
