"""``retouch-console bench edits``: the cost of re-timing and splicing a long recording.

A synthetic recording (three units, 500 Hz) of 1.25, 2.5, 5 and 10 minutes is re-timed by a
piecewise profile (smooth borders) and has a 20 s segment edit (a take at ×0.5, 40 s of rows)
spliced into it, in memory (no file I/O: ``bench recordings`` measures that). Both should cost
time proportional to the recording's length; the last line gives the 10-minute figures and the
ratio of the 10-minute to the 1.25-minute cost per minute (1.0 = exactly linear). Times are
this process's CPU seconds, best of ``--repeats``.
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def _take(parent, segment):
    """A segment take of ``parent`` made by hand: its window replayed at the edit speed."""
    from retouch_console.backend.edits.speed_up import speed_up
    from retouch_console.backend.store import CommandTrack, Recording, UnitTrack

    period = 1.0 / parent.rate
    i0, i1 = segment.window_rows(parent.n_samples, period)

    def slow(values, velocity):
        return speed_up(values[i0:i1], segment.edit_speed, velocity=velocity)

    units = {
        u: UnitTrack(*(slow(v, s == "velocity") for s, v in t.signals().items()))
        for u, t in parent.units.items()
    }
    c = parent.command
    command = CommandTrack(slow(c.angle, False), slow(c.velocity, True), slow(c.torque, False))
    n = len(command.angle)
    source = parent.time[i0] + np.arange(n) * segment.edit_speed * period
    alpha = segment.alpha_at(source - parent.time[0])
    meta = parent.meta.with_(
        operation="retouched",
        parent="bench",
        segment=(segment.start, segment.end),
        edit_speed=segment.edit_speed,
        blend=segment.blend,
        pre_roll=segment.pre,
        post_roll=segment.post,
    )
    return Recording(
        np.arange(n) * period, parent.rate, parent.joint_names, units, command, meta, alpha, source
    )


def _best(fn, repeats: int, *args) -> float:
    best = float("inf")
    for _ in range(repeats):
        start = time.process_time()  # CPU time: what a shared machine's other work does not inflate
        fn(*args)
        best = min(best, time.process_time() - start)
    return best


def run(argv: list[str]) -> int:
    from retouch_console.backend.edits.segment import Segment
    from retouch_console.backend.edits.time_warp import SpeedProfile
    from retouch_console.backend.store.derive import retime_recording, splice_recording
    from retouch_console.tools.synthetic import synthetic_recording

    p = argparse.ArgumentParser(prog="retouch-console bench edits", description=__doc__)
    p.add_argument("--repeats", type=int, default=3, help="best of this many runs (default 3)")
    args = p.parse_args(argv)
    print(
        "command: retouch-console bench edits" + (f" --repeats {args.repeats}" if args.repeats != 3 else "")
    )
    print(
        f"{'minutes':>8} {'rows':>8} {'MB':>7} {'re-time [s]':>12} {'splice [s]':>11}"
        f" {'per minute [ms]':>16}  (CPU)"
    )
    rows = []
    for minutes in (1.25, 2.5, 5.0, 10.0):
        n = int(minutes * 60 * 500)
        rec = synthetic_recording(n, units=("leader", "follower", "editor"), seed=1)
        rec = rec.with_meta(name="bench")
        d = rec.duration
        profile = SpeedProfile.parse(
            f"0-{d * 0.3:.3f}:4,{d * 0.3:.3f}-{d * 0.4:.3f}:1.5,{d * 0.6:.3f}-{d:.3f}:3"
        )
        segment = Segment(d / 2, d / 2 + 20.0, 0.5, 0.5, alpha=0.5)
        take = _take(rec, segment)
        retime = _best(retime_recording, args.repeats, rec, profile)
        splice = _best(splice_recording, args.repeats, rec, take)
        per = (retime + splice) / minutes * 1e3
        rows.append((minutes, retime, splice, per))
        print(f"{minutes:>8g} {n:>8} {rec.nbytes / 1e6:>7.0f} {retime:>12.3f} {splice:>11.3f} {per:>16.1f}")
    first, last = rows[0], rows[-1]
    print(
        f"edits: 10 min re-timed in {last[1]:.2f} s, spliced in {last[2]:.2f} s; cost per minute"
        f" at 10 min / at 1.25 min = {last[3] / first[3]:.2f} (1.0 = linear)"
    )
    return 0
