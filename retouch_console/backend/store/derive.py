"""Recordings made from recordings: re-timing (speed-up is its uniform case) and the splice of a
segment ReTouch take into its parent. The array rules are in :mod:`retouch_console.backend.edits`;
this module applies them to every track of a :class:`Recording` and writes the provenance
(``source_time``, ``edited``) and the lineage.
"""

from __future__ import annotations

import math

import numpy as np

from retouch_console.backend.edits.segment import Segment, map_to_parent, splice
from retouch_console.backend.edits.time_warp import SpeedProfile, warp, warp_mask, warp_positions
from retouch_console.backend.store.recording import CommandTrack, Recording, UnitTrack, now_iso
from retouch_console.errors import RecordingError

#: Signals that are velocities (multiplied by the local speed factor when re-timed).
_VELOCITIES = ("velocity",)


def _tracks(rec: Recording, convert) -> tuple[dict[str, UnitTrack], CommandTrack]:
    """Every unit track and the command track, each signal passed through ``convert(values, is_velocity)``."""
    units = {
        u: UnitTrack(**{s: convert(v, s in _VELOCITIES) for s, v in t.signals().items()})
        for u, t in rec.units.items()
    }
    command = CommandTrack(**{s: convert(v, s in _VELOCITIES) for s, v in rec.command.signals().items()})
    return units, command


def retime_recording(parent: Recording, profile: SpeedProfile, operation: str = "re-timed") -> Recording:
    """``parent`` played by ``profile`` (parent-time intervals and their speed factors).

    Angles and torques resampled, velocities resampled and × the local factor; per-tick α and
    the edited mask follow their rows; ``source_time`` is the parent time of every new row; the
    tick period stays. The speed factor of the lineage grows by parent / child duration.
    """
    if profile.uniform_factor is None:
        profile.check_within(parent.duration)
    positions, factor = warp_positions(profile, parent.n_samples, 1.0 / parent.rate)

    def convert(values: np.ndarray, velocity: bool) -> np.ndarray:
        return np.ascontiguousarray(warp(values, positions, factor if velocity else None), dtype=np.float64)

    units, command = _tracks(parent, convert)
    period = 1.0 / parent.rate
    time = parent.time[0] + period * np.arange(len(positions))
    source = parent.time[0] + positions * period  # the parent's own time of every new row
    alpha = None if parent.alpha is None else np.clip(warp(parent.alpha, positions, None), 0.0, 1.0)
    edited = None if parent.edited is None else warp_mask(parent.edited, positions)
    uniform = profile.uniform_factor
    meta = parent.meta.with_(
        operation=operation,
        parent=parent.meta.name,
        speed_factor=parent.meta.speed_factor * (uniform or parent.n_samples / max(len(positions), 1)),
        created=now_iso(),
        outcome=None,
        incomplete=False,
        name=None,
        speed_profile=None if uniform is not None else str(profile),
        profile_border=None if uniform is not None else profile.border,
        segment=None,
        edit_speed=None,
        blend=None,
        pre_roll=None,
        post_roll=None,
        alpha_schedule=None,
        policy=None,
        lineage=parent.meta.child_lineage(),
    )
    return Recording(time, parent.rate, parent.joint_names, units, command, meta, alpha, source, edited)


def segment_of(take: Recording) -> Segment:
    """The :class:`Segment` a segment ReTouch take's metadata describes."""
    m = take.meta
    if m.segment is None or m.edit_speed is None:
        raise RecordingError(f"'{m.name or 'take'}' is not a segment edit (no segment in its metadata)")
    return Segment(
        m.segment[0], m.segment[1], m.edit_speed, m.blend or 0.0, m.pre_roll, m.post_roll, m.alpha or 0.0
    )


def splice_recording(parent: Recording, take: Recording) -> Recording:
    """The child of a segment ReTouch: ``take`` (rows at the edit speed, ``source_time`` the
    parent time of each) mapped back onto the parent's time base and spliced in.

    Outside the window the child is the parent bit for bit; the leader track (the recording
    the edit replayed) stays the parent's. A take that ended before the window did (a Stop
    inside the segment: α fell, then the post-roll ran) is spliced over what it covers, its
    segment's end moved to where the post-roll began. Refused when nothing of the segment was
    edited or when α was not 0 where the splice fades out.
    """
    seg = segment_of(take)
    if take.source_time is None:
        raise RecordingError("a segment take needs the parent time of each row (source_time)")
    period = 1.0 / parent.rate
    source_rows = (take.source_time - parent.time[0]) / period
    i0, i1 = seg.window_rows(parent.n_samples, period)
    # the rows the take covers (a lead-in starts before the window; a Stop may end it early)
    i0 = max(i0, int(math.ceil(source_rows[0] - 1e-6)))
    i1 = min(i1, int(math.floor(source_rows[-1] + 1e-6)) + 1)
    if i1 - i0 < 2:
        raise RecordingError("the segment take covers none of its window: nothing to splice")
    rows = np.arange(i0, i1, dtype=float)
    covered_end = (i1 - 1) * period
    end = min(seg.end, covered_end - seg.post) if covered_end < seg.end + seg.post - 1e-9 else seg.end
    if end <= seg.start:
        raise RecordingError("the segment edit ended before its segment began: nothing to splice")
    if end != seg.end:
        seg = Segment(seg.start, end, seg.edit_speed, seg.blend, seg.pre_roll, seg.post_roll, seg.alpha)
    t = parent.time[i0:i1] - parent.time[0]
    weight = seg.splice_weight(t, covered_end + period)
    if i0 * period > seg.start - seg.pre + 1e-9 and seg.start - seg.pre > 0:
        raise RecordingError("the segment take starts after its pre-roll began; not spliced")
    alpha = np.zeros(parent.n_samples) if parent.alpha is None else parent.alpha
    take_alpha = np.zeros(take.n_samples) if take.alpha is None else take.alpha
    mapped_alpha = map_to_parent(take_alpha[:, None], source_rows, rows, velocity=False)[:, 0]
    # (a row's worth of the ramp may be interpolated across a border: ≈ 1e-5 of α)
    if (mapped_alpha[weight < 1] > 1e-3).any():
        raise RecordingError("the segment take's α is not 0 where the splice fades out; not spliced")

    def spliced(parent_values: np.ndarray, take_values: np.ndarray, velocity: bool) -> np.ndarray:
        edit = map_to_parent(take_values, source_rows, rows, velocity=velocity)
        return np.ascontiguousarray(splice(parent_values, edit, i0, weight))

    units = {}
    for unit, track in parent.units.items():
        if unit == "leader" or unit not in take.units:
            units[unit] = track
        else:
            edit = take.units[unit]
            units[unit] = UnitTrack(
                **{s: spliced(v, getattr(edit, s), s in _VELOCITIES) for s, v in track.signals().items()}
            )
    command = CommandTrack(
        **{
            s: spliced(v, getattr(take.command, s), s in _VELOCITIES)
            for s, v in parent.command.signals().items()
        }
    )
    child_alpha = alpha.copy()
    inside = np.arange(i0, i1)[weight > 0]
    child_alpha[inside] = np.where(weight[weight > 0] < 1, 0.0, mapped_alpha[weight > 0])
    edited = np.zeros(parent.n_samples, dtype=bool) if parent.edited is None else parent.edited.copy()
    edited[inside] = True
    source = parent.time.copy()
    meta = take.meta.with_(
        operation="retouched",
        parent=parent.meta.name,
        speed_factor=parent.meta.speed_factor,
        created=now_iso(),
        outcome=None,
        incomplete=False,
        name=None,
        segment=(seg.start, seg.end),
        blend=seg.blend,
        pre_roll=seg.pre,
        post_roll=seg.post,
        alpha_schedule=seg.describe(),
        speed_profile=None,
        profile_border=None,
        lineage=parent.meta.child_lineage(),
    )
    return Recording(
        parent.time.copy(), parent.rate, parent.joint_names, units, command, meta, child_alpha, source, edited
    )
