"""Journaling a take: finish, abort, torn blocks, live takes left alone, and a real kill -9."""

from __future__ import annotations

import mmap
import os
import signal
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from waiting import wait_until

from retouch_console.backend.control.types import CommandValues, TickResult, UnitResponse
from retouch_console.backend.store import RecordingMeta, RecordingStore
from retouch_console.backend.store.journal import read_journal
from retouch_console.errors import RecordingError, RefusedError

JOINTS = ("j1", "j2", "j3")
UNITS = ("leader", "follower")
RATE = 500.0


def _meta(**changes) -> RecordingMeta:
    return RecordingMeta(**{"robot": "test", "backend": "simulation", "controller": "bilateral", **changes})


def _tick(i: int) -> tuple[dict, tuple]:
    """Row i: every value encodes its tick, unit and signal, so any shift or mix-up shows."""
    base = float(i) + np.arange(len(JOINTS)) / 10

    def unit(offset: float) -> tuple:
        return tuple(base + offset + s / 100 for s in range(4))

    command = tuple(base + 3000.0 + s / 100 for s in range(3))
    return {"leader": unit(1000.0), "follower": unit(2000.0)}, command


def _expected(n: int) -> np.ndarray:
    """The follower's angle column block for ticks 0..n-1."""
    return np.arange(n)[:, None] + np.arange(len(JOINTS)) / 10 + 2000.0


def _append(take, start: int, stop: int) -> None:
    for i in range(start, stop):
        units, command = _tick(i)
        take.append(i / RATE, units, command)


def test_finish_saves_every_row(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE)
    _append(take, 0, 1234)
    name = take.finish()
    rec = store.load(name)
    assert rec.n_samples == 1234 and not rec.meta.incomplete
    np.testing.assert_array_equal(rec.units["follower"].angle, _expected(1234))
    np.testing.assert_array_equal(rec.time, np.arange(1234) / RATE)
    units, command = _tick(1233)
    np.testing.assert_array_equal(rec.units["leader"].torque_ref[-1], units["leader"][3])
    np.testing.assert_array_equal(rec.command.torque[-1], command[2])
    assert list(store.journal_dir.iterdir()) == []
    with pytest.raises(RefusedError):
        take.append(9.0, *_tick(0))


def test_append_tick_takes_a_controller_result(store):
    take = store.begin_take(_meta(controller="retouch"), ("leader", "follower", "editor"), JOINTS, RATE)
    for i in range(10):
        v = np.full(len(JOINTS), float(i))
        responses = {u: UnitResponse(v, v + 1, v + 2) for u in ("leader", "follower", "editor")}
        # The recorded leader is not driven: it has no torque reference.
        result = TickResult({"follower": v + 3, "editor": v + 4}, responses, CommandValues(v, v + 5, v + 6))
        take.append_tick(i / RATE, result)
    rec = store.load(take.finish())
    np.testing.assert_array_equal(rec.units["leader"].torque_ref, 0.0)
    np.testing.assert_array_equal(rec.units["editor"].torque_ref[:, 0], np.arange(10) + 4.0)
    np.testing.assert_array_equal(rec.command.velocity[:, 1], np.arange(10) + 5.0)


def test_append_rows_equals_appending_tick_by_tick(store, same_data):
    one = store.begin_take(_meta(name="one"), UNITS, JOINTS, RATE)
    _append(one, 0, 700)
    many = store.begin_take(_meta(name="many"), UNITS, JOINTS, RATE)
    rows = []
    for i in range(700):
        units, command = _tick(i)
        rows.append(np.concatenate([[i / RATE], *units["leader"], *units["follower"], *command]))
    for start in range(0, 700, 97):  # batches that straddle block boundaries
        many.append_rows(np.array(rows[start : start + 97]))
    same_data(store.load(one.finish()), store.load(many.finish()))
    bad = store.begin_take(_meta(), UNITS, JOINTS, RATE)
    with pytest.raises(RecordingError, match="rows must have shape"):
        bad.append_rows(np.zeros((3, 5)))
    bad.abort()


def test_abort_leaves_nothing(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE)
    _append(take, 0, 300)
    take.abort()
    assert store.names() == [] and list(store.journal_dir.iterdir()) == []


def test_a_live_take_is_not_recovered_by_another_store(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE)
    _append(take, 0, 600)
    take.flush()
    other = RecordingStore(store.root)  # e.g. the console starting while a take runs
    assert other.recovered == [] and take.path.exists()
    _append(take, 600, 700)
    assert store.load(take.finish()).n_samples == 700


def _blocks(data: bytes, width: int) -> list[tuple[int, int]]:
    """(offset, rows) of each block, parsed independently of the reader under test."""
    (length,) = struct.unpack_from("<I", data, 8)
    offset, out = 8 + 4 + length + 4, []
    while offset < len(data):
        magic, rows, _crc, _first = struct.unpack_from("<4sIIQ", data, offset)
        assert magic == b"RTB1"
        out.append((offset, rows))
        offset += 20 + rows * width * 8
    assert offset == len(data)
    return out


def test_recovery_of_a_torn_or_corrupt_tail_keeps_every_intact_block(store, tmp_path):
    take = store.begin_take(_meta(name="torn"), UNITS, JOINTS, RATE)
    for start, stop in ((0, 100), (100, 250), (250, 400)):
        _append(take, start, stop)
        take.flush()
    journal = take.path.read_bytes()
    take.abort()
    copy = tmp_path / "copy.take"
    copy.write_bytes(journal)
    _, layout, rows, torn = read_journal(copy)
    assert rows.shape[0] == 400 and not torn
    blocks = _blocks(journal, layout.width)
    last, last_rows = blocks[-1]
    before = 400 - last_rows
    flip = len(journal) - 100
    flipped = journal[:flip] + bytes([journal[flip] ^ 0xFF]) + journal[flip + 1 :]
    cases = {
        "cut in last payload": (journal[:-5], before),
        "cut in last block header": (journal[: last + 7], before),
        "flipped byte in last block": (flipped, before),
        "garbage after the last block": (journal + b"\x00" * 33, 400),
        "only the header": (journal[: blocks[0][0]], 0),
    }
    for case, (data, kept) in cases.items():
        fresh = RecordingStore(tmp_path / case.replace(" ", "-"), recover=False)
        fresh.journal_dir.mkdir()
        (fresh.journal_dir / "t.take").write_bytes(data)
        names = fresh.recover()
        if kept == 0:
            assert names == [] and fresh.problems == [], case
            continue
        rec = fresh.load(names[0])
        assert rec.meta.incomplete, case
        assert rec.n_samples == kept, case
        np.testing.assert_array_equal(rec.units["follower"].angle, _expected(kept), err_msg=case)


def test_a_non_finite_row_cuts_the_take_there(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE)
    _append(take, 0, 50)
    units, command = _tick(50)
    units["follower"] = (np.full(3, np.nan),) + units["follower"][1:]
    take.append(50 / RATE, units, command)
    _append(take, 51, 80)
    rec = store.load(take.finish())
    assert rec.n_samples == 50 and rec.meta.incomplete


def test_finish_with_no_rows_is_refused(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE)
    with pytest.raises(RecordingError, match="no usable samples"):
        take.finish()


def test_begin_take_refuses_bad_units(store):
    with pytest.raises(RecordingError):
        store.begin_take(_meta(), ("leader", "ghost"), JOINTS, RATE)
    with pytest.raises(RecordingError):
        store.begin_take(_meta(), ("leader",), JOINTS, RATE)


CHILD = textwrap.dedent(
    """
    import mmap, struct, sys, time
    import numpy as np
    from retouch_console.backend.store import RecordingMeta, RecordingStore

    root, counter = sys.argv[1], sys.argv[2]
    store = RecordingStore(root)
    meta = RecordingMeta(robot="test", backend="simulation", controller="bilateral")
    take = store.begin_take(meta, ("leader", "follower"), ("j1", "j2", "j3"), 500.0)
    with open(counter, "r+b") as f:
        shared = mmap.mmap(f.fileno(), 8)
    print("ready", flush=True)
    start, i = time.monotonic(), 0
    while True:  # a 500 Hz loop in real time, until killed
        v = np.full(3, float(i))
        take.append(i / 500.0, {"leader": (v, v, v, v), "follower": (v, v, v, v)}, (v, v, v))
        i += 1
        shared[:8] = struct.pack("<q", i)  # ticks appended so far, visible after the kill
        delay = start + i / 500.0 - time.monotonic()
        if delay > 0:
            time.sleep(delay)
    """
)


@pytest.mark.slow
def test_kill_9_mid_take_loses_at_most_one_second(tmp_path):
    root, counter = tmp_path / "data", tmp_path / "counter"
    counter.write_bytes(b"\x00" * 8)
    repo = Path(__file__).resolve().parents[2]
    env = {**os.environ, "PYTHONPATH": str(repo)}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(root), str(counter)], stdout=subprocess.PIPE, text=True, env=env
    )

    def ticks_appended() -> int:
        with open(counter, "rb") as f:
            return struct.unpack("<q", mmap.mmap(f.fileno(), 8, access=mmap.ACCESS_READ)[:8])[0]

    try:
        assert child.stdout.readline().strip() == "ready"
        # Kill it once it has appended 1.6 s of take, however long a busy machine needs for that.
        wait_until(lambda: ticks_appended() >= 800, 60.0, "800 ticks appended by the child", interval=0.01)
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        child.kill()
        child.wait(timeout=10)
        child.stdout.close()
    appended = ticks_appended()

    store = RecordingStore(root)  # recovery on open
    assert len(store.recovered) == 1 and store.problems == []
    rec = store.load(store.recovered[0])
    assert rec.meta.incomplete
    lost = (appended - rec.n_samples) / 500.0
    print(f"kill -9 after {appended / 500.0:.3f} s of take: lost {lost:.3f} s")
    assert 0.0 <= lost <= 1.0, f"lost {lost:.3f} s of {appended / 500.0:.3f} s"
    np.testing.assert_array_equal(rec.command.angle[:, 0], np.arange(rec.n_samples))
    np.testing.assert_array_equal(rec.time, np.arange(rec.n_samples) / 500.0)
    assert list(store.journal_dir.iterdir()) == []
