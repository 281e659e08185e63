"""The disk filling during a take (ENOSPC), on a real small filesystem (a tmpfs this test mounts).

A clear message names the full disk; the journal keeps what fitted (no torn block is published);
a recovery on the still-full disk keeps the journal for later instead of calling it broken; once
space is freed, recovery makes it a recording marked incomplete; nothing else in the folder is
touched. Needs the right to mount (root); skipped otherwise.
"""

from __future__ import annotations

import numpy as np
import pytest

from retouch_console.backend.store import RecordingMeta, RecordingStore
from retouch_console.errors import RecordingError
from retouch_console.tools.synthetic import synthetic_recording
from tests.small_disk import mounted_tmpfs

SIZE = "2m"


@pytest.fixture
def small_disk(tmp_path):
    yield from mounted_tmpfs(tmp_path, SIZE)


def test_a_full_disk_mid_take_keeps_what_fitted_and_recovers_it_later(small_disk):
    store = RecordingStore(small_disk / "data")
    meta = RecordingMeta(robot="crane_x7", backend="simulation", controller="bilateral")
    other = synthetic_recording(200, units=("leader", "follower"), seed=3, meta=meta)
    store.save(other, "earlier")
    earlier = (store.root / "earlier.h5").read_bytes()
    filler = small_disk / "filler"  # what the user later deletes to free space
    filler.write_bytes(b"\0" * 1_200_000)

    writer = store.begin_take(meta, ("leader", "follower"), other.joint_names, 500.0)
    rng = np.random.default_rng(0)
    rows_sent, message = 0, None
    for _ in range(400):
        rows = rng.normal(size=(250, writer.layout.width))
        rows[:, 0] = (rows_sent + np.arange(250)) / 500.0  # time, increasing
        try:
            writer.append_rows(rows)
            rows_sent += 250
            writer.flush()
        except RecordingError as exc:
            message = str(exc)
            break
    assert message is not None, "the disk never filled"
    assert "No space left on device" in message and writer.path.name in message
    writer.keep_for_recovery()
    assert writer.path.exists()
    assert sorted(p.name for p in store.root.glob("*.h5")) == ["earlier.h5"]

    still_full = RecordingStore(store.root)
    assert still_full.recovered == [] and "kept for the next recovery" in still_full.problems[0]
    assert "No space left on device" in still_full.problems[0] and "\n" not in still_full.problems[0]
    assert writer.path.exists() and not list(store.journal_dir.glob("*.broken"))

    filler.unlink()
    after = RecordingStore(store.root)
    assert len(after.recovered) == 1, after.problems
    recording = after.load(after.recovered[0])
    assert recording.meta.incomplete
    assert 0 < recording.n_samples <= rows_sent
    np.testing.assert_allclose(np.diff(recording.time), 1 / 500.0)
    assert (store.root / "earlier.h5").read_bytes() == earlier
    assert not writer.path.exists()
    print(f"\nENOSPC after {rows_sent} rows sent: {recording.n_samples} recovered, marked incomplete")
