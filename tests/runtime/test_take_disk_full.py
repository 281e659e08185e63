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
from pathlib import Path

import numpy as np
import pytest
from runtime_helpers import make_engine, start_take
from waiting import wait_until

from retouch_console.backend.runtime import Runtime, RuntimeOptions, SetHandTarget, SetMode, Stop
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.store import RecordingStore
from tests.small_disk import mounted_tmpfs

SIZE = "8m"
#: Free space left for the take [B]: its journal's header and a few blocks, then ENOSPC.
ROOM = 256 * 1024


@pytest.fixture
def small_disk(tmp_path):
    yield from mounted_tmpfs(tmp_path, SIZE)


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


def test_a_take_stopped_as_its_journal_fails_is_answered_with_that_failure(small_disk, config):
    """Stop reaching the recorder before the loop heard of the failure: the recorder saves
    nothing and answers once, by the take's ident, with the failure (no save is waited for)."""
    from retouch_console.backend.control import CommandValues, TickResult, UnitResponse
    from retouch_console.backend.runtime.recorder import Recorder
    from retouch_console.backend.store import RecordingMeta

    root = small_disk / "data"
    recorder = Recorder(str(root))
    try:
        filler = fill(small_disk)
        n, units = config.n_joints, ("leader", "follower")
        meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral")
        take = recorder.begin_take(meta, units, config.joint_names, 500.0)
        row = np.zeros(n)
        result = TickResult(
            {u: row for u in units},
            {u: UnitResponse(row, row, row) for u in units},
            CommandValues(row, row, row),
        )
        for k in range(2 * ROOM // (8 * (1 + 11 * n))):  # twice the rows the room holds
            take.append_tick(k * 0.002, result)
        take.finish()
        replies: list[tuple] = []
        wait_until(lambda: replies.extend(recorder.poll()) or replies, 60.0, "the recorder's answer")
    finally:
        replies += recorder.close()
    assert [r[:2] for r in replies] == [("error", take.ident)], replies
    assert "No space left on device" in replies[0][2] and "kept for recovery" in replies[0][2]
    assert_recovered(root, filler)


def test_the_console_tells_a_full_disk_once_and_its_stop_answers_at_once(small_disk, config):
    import time

    from retouch_console.ui.access import open_server, stop_server
    from retouch_console.ui.app import ConsoleApp

    root = small_disk / "data"
    store = RecordingStore(root)
    runtime = Runtime(RuntimeOptions(data_root=str(root), paced=False, overrun_watchdog=False))
    runtime.start(timeout=60.0)
    server = open_server("127.0.0.1", 0, None)
    try:
        app = ConsoleApp(runtime, store, server, config)
        try:
            filler = fill(small_disk)
            assert app.record().ok
            position, wxyz = app.scene.handle.position.copy(), app.scene.handle.wxyz.copy()
            assert app.move_hand(position + np.array([0.0, 0.01, 0.0]), wxyz).ok

            def told():
                app.frame()
                return app.state.mode == Mode.IDLE and [m for lv, m in app.events.items if lv == "error"]

            errors = wait_until(told, 60.0, "the take's failure to be told", interval=0.02)
            for _ in range(5):  # later frames tell nothing more
                app.frame()
                time.sleep(0.02)
            errors = [m for level, m in app.events.items if level == "error"]
            assert len(errors) == 1, app.events.items
            assert "No space left on device" in errors[0] and "kept for recovery" in errors[0]
            outcome = app.stop()  # before: "the take was not saved within 30 s (see the log)"
            assert not outcome.ok and outcome.message.startswith("nothing to stop; take not saved: ")
        finally:
            app.close()
    finally:
        stop_server(server)
        runtime.stop()
    assert_recovered(root, filler)
