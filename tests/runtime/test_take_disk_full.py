"""The disk filling up during a take, on a real small filesystem (a tmpfs this test mounts).

The take's journal cannot be written (ENOSPC): the take stops at once (Record ends, the loop is
idle), one message names the full disk and says the take so far is kept for recovery, Stop finds
nothing left to wait for, and once space is freed the store's recovery makes the journal an
incomplete recording. In the engine alone (the store's writer in the same process), in the
loop's process (the recorder process journals the take) and through the console (its Stop
answers at once instead of waiting for a save that never comes). Needs the right to mount
(root); skipped otherwise.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import numpy as np
import pytest
from runtime_helpers import make_engine, start_take
from waiting import wait_until

from retouch_console.backend.runtime import Runtime, RuntimeOptions, SetHandTarget, SetMode, Stop
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.store import RecordingStore

SIZE = "8m"
#: Free space left for the take [B]: its journal's header and a few blocks, then ENOSPC.
ROOM = 256 * 1024


@pytest.fixture
def small_disk(tmp_path):
    mount_point = tmp_path / "small"
    mount_point.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={SIZE}", "tmpfs", str(mount_point)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield mount_point
    finally:
        subprocess.run(["umount", "-l", str(mount_point)], check=False)


def fill(disk: Path) -> Path:
    """Fill ``disk`` up to :data:`ROOM` bytes free; the filler file (delete it to free space)."""
    stat = os.statvfs(disk)
    filler = disk / "filler"
    filler.write_bytes(b"\0" * (stat.f_bavail * stat.f_frsize - ROOM))
    return filler


def journals(root: Path) -> list[Path]:
    return sorted((root / ".takes").glob("*.take"))


def assert_recovered(root: Path, filler: Path) -> None:
    """Once space is freed, the store's recovery makes the kept journal an incomplete recording."""
    filler.unlink()
    store = RecordingStore(root)
    assert len(store.recovered) == 1, store.problems
    recording = store.load(store.recovered[0])
    assert recording.meta.incomplete and recording.n_samples > 0
    assert journals(root) == []


def test_the_engine_ends_a_take_whose_journal_cannot_be_written(small_disk, config, params):
    root = small_disk / "data"
    engine = make_engine(config, params, RecordingStore(root), units=("leader", "follower"))
    filler = fill(small_disk)
    start_take(engine)
    assert engine.mode == Mode.RECORD
    for _ in range(20_000):  # ~40 s of take: far more than ROOM holds
        engine.tick()
        if engine.mode != Mode.RECORD:
            break
    assert engine.mode == Mode.IDLE and engine.writer is None
    message = engine.message
    assert message.startswith("take not saved: ") and "No space left on device" in message
    assert "the take so far is kept for recovery" in message and message.endswith("record stopped")
    assert len(journals(root)) == 1
    assert engine.stop() == "idle"  # nothing left to save
    assert_recovered(root, filler)


def test_the_loop_ends_a_take_whose_journal_cannot_be_written(small_disk):
    root = small_disk / "data"
    runtime = Runtime(RuntimeOptions(data_root=str(root), paced=False, overrun_watchdog=False))
    runtime.start(timeout=60.0)
    try:
        filler = fill(small_disk)
        runtime.send(SetMode(Mode.RECORD), timeout=15.0)
        hand = runtime.state().hands["leader"]
        runtime.send(SetHandTarget("leader", hand + np.array([0.0, 0.01, 0.0])), timeout=15.0)

        def failed():
            state = runtime.state()
            return state if (state.message or "").startswith("take not saved: ") else None

        state = wait_until(failed, 60.0, "the take's failure", describe=lambda: runtime.state().message)
        assert state.mode == Mode.IDLE
        assert "No space left on device" in state.message and "kept for recovery" in state.message
        assert state.message.endswith("record stopped")
        reply = runtime.send(Stop(), timeout=15.0)
        assert reply.ok and reply.message == "idle"
        assert len(journals(root)) == 1
    finally:
        runtime.stop()
    assert_recovered(root, filler)
