"""Edit a recording: record a take headless, speed it up, re-time it by a speed profile.

A recording is one HDF5 file in a store folder (:class:`RecordingStore`). Edits never change
a file: each makes a new recording whose metadata names its parent and the operation, and keeps
the whole chain of edits (its lineage), so the last file of a chain tells its history alone.

1. record a 3 s take by bilateral control, the leader's virtual hand on the built-in "reach"
   script, simulated as fast as the machine runs (no real-time pacing, no display);
2. speed it up ×2 (the paper's uniform speed-up: half the duration, velocities doubled);
3. re-time the sped-up recording by a speed profile: its parent time 0.3-1.0 s played ×1.5,
   the rest as it was (``source_time`` keeps, per row, the parent time it came from).

Run from the repository: ``python examples/05_edit_recording.py [--data-dir DIR]`` (a few
seconds; the recordings go into DIR, by default a new temporary folder).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from retouch_console.backend.edits.time_warp import SpeedProfile
from retouch_console.backend.runtime.headless import make_engine, record_take, script_for
from retouch_console.backend.store import RecordingStore
from retouch_console.robot import load_robot

#: The take's length [s] and the edits: the uniform factor, the profile "T0-T1:K" (parent seconds).
SECONDS, SPEED, PROFILE = 3.0, 2.0, "0.3-1.0:1.5"


def record(store: RecordingStore) -> str:
    """A headless take of ``SECONDS``, saved in ``store``; its name."""
    config = load_robot()
    engine = make_engine(config, store, ("leader", "follower"))  # a simulated rig of just these units
    start = engine.arms["leader"].hand_pose()[0]  # the leader's hand site [m], world frame
    summary = record_take(engine, script_for("reach", start, SECONDS), SECONDS, paced=False)
    assert summary.safety is None, summary.safety
    return summary.name


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", default=None, help="the store's folder (default: a new temporary one)")
    args = parser.parse_args()
    store = RecordingStore(Path(args.data_dir or tempfile.mkdtemp(prefix="retouch-example-")))

    take = record(store)
    fast = store.speed_up(take, SPEED)  # saved as "<take>-x2"
    timed = store.retime(fast, SpeedProfile.parse(PROFILE))  # saved as "<take>-x2-rt"

    for name in (take, fast, timed):
        info = store.info(name)  # read from the file's header, without loading its samples
        m = info.meta
        print(f"{name}: {info.duration:.2f} s, {info.n_samples} samples, ×{m.speed_factor:g}, "
              f"operation '{m.operation}', parent {m.parent or '-'}")
    rec = store.load(timed)
    chain = " -> ".join(f"{step['operation']} ({step['name']})" for step in rec.meta.history())
    print(f"lineage of {timed}: {chain} -> {rec.meta.operation}; profile {rec.meta.speed_profile}")
    step = rec.source_time[1:] - rec.source_time[:-1]  # parent seconds per row: 2 ms at ×1, 3 ms at ×1.5
    print(f"  its {rec.n_samples} rows come from parent time {rec.source_time[0]:.3f} .. "
          f"{rec.source_time[-1]:.3f} s, {step.min() * 1e3:.2f} .. {step.max() * 1e3:.2f} ms of it per row")
    assert rec.meta.parent == fast and store.info(fast).meta.parent == take
    print(f"edited recordings saved in {store.root}: {take}, {fast}, {timed}")


if __name__ == "__main__":
    main()
