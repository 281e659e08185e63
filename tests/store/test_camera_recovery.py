"""A killed take's camera file: recovery attaches the frames it holds, then removes it.

A child process journals a 2 s take and writes its camera file with the real writers (the
store's ``TakeWriter``, ``CameraFileWriter``), then is killed with -9: its journal and the
camera file's ``.part`` stay in ``.takes/``, as a killed loop and camera process leave them.
Each test recovers a copy of that folder: whole, with the camera file truncated, with it
unreadable. Besides: a journal whose camera file is still being written waits for the next
recovery, a journal without a camera reference (written before journals named theirs) recovers
as before, and a camera file no journal names is removed once stale.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import h5py
import numpy as np
import pytest

from retouch_console.backend.store import RecordingMeta, RecordingStore
from retouch_console.backend.store.camera_file import (
    CameraFileWriter,
    attach_take_cameras,
    camera_file_of,
    partial_path,
)
from retouch_console.backend.store.cameras import camera_streams
from retouch_console.backend.store.journal import journal_cameras
from retouch_console.tools.synthetic import synthetic_recording

ROOT = Path(__file__).resolve().parents[2]
JOINTS = ("j1", "j2", "j3")
UNITS = ("leader", "follower")
RATE = 500.0  # [Hz] the take's ticks
CAMERAS = ("front", "side")
SHAPE = (48, 64, 3)  # small frames of noise: each chunk about as large as the frame
FRAMES = 60  # 2 s at 30 Hz
TICKS = 1000  # 2 s at 500 Hz
CAMERA_NAME = "cameras-test-1.cameras.h5"

CHILD = textwrap.dedent(
    """
    import sys, time
    import numpy as np
    from retouch_console.backend.store import RecordingMeta, RecordingStore
    from retouch_console.backend.store.camera_file import CameraFileWriter

    root, name = sys.argv[1], sys.argv[2]
    store = RecordingStore(root, recover=False)
    path = store.journal_dir / name
    store.journal_dir.mkdir(parents=True, exist_ok=True)
    cameras = CameraFileWriter(path, ("front", "side"), (48, 64, 3), 30.0)
    meta = RecordingMeta(robot="test", backend="simulation", controller="bilateral")
    take = store.begin_take(meta, ("leader", "follower"), ("j1", "j2", "j3"), 500.0, cameras=path)
    for i in range(1000):
        v = np.full(3, float(i))
        take.append(i / 500.0, {"leader": (v, v, v, v), "follower": (v, v, v, v)}, (v, v, v))
        k = cameras.count
        if k * 500 <= i * 30:  # frame k is due at k/30 s
            frames = {c: np.random.default_rng([k, j]).integers(0, 256, (48, 64, 3), np.uint8)
                      for j, c in enumerate(("front", "side"))}
            cameras.append(k / 30.0, frames)
    take.flush()
    print("ready", cameras.count, flush=True)
    time.sleep(600)
    """
)


def _frame(k: int, camera: int) -> np.ndarray:
    """Frame ``k`` of camera number ``camera`` as the child drew it."""
    return np.random.default_rng([k, camera]).integers(0, 256, SHAPE, np.uint8)


def _meta(**changes) -> RecordingMeta:
    return RecordingMeta(**{"robot": "test", "backend": "simulation", "controller": "bilateral", **changes})


@pytest.fixture(scope="module")
def killed(tmp_path_factory) -> Path:
    """A data folder as a take with cameras left it, killed with -9 mid-take."""
    root = tmp_path_factory.mktemp("killed") / "data"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(root), CAMERA_NAME], stdout=subprocess.PIPE, text=True, env=env
    )
    try:
        line = child.stdout.readline().split()
        assert line[:1] == ["ready"], "the child did not start"
        assert int(line[1]) == FRAMES
    finally:
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=30)
        child.stdout.close()
    return root


@pytest.fixture
def copy(killed, tmp_path) -> Path:
    """A copy of the killed take's data folder (each test recovers its own)."""
    out = tmp_path / "data"
    shutil.copytree(killed, out)
    return out


def test_a_killed_take_recovers_with_every_frame_its_camera_file_holds(copy):
    takes = copy / ".takes"
    assert partial_path(takes / CAMERA_NAME).exists()  # the writer died: never finished
    (journal,) = takes.glob("*.take")
    assert journal_cameras(journal) == takes / CAMERA_NAME  # the header names it
    store = RecordingStore(copy)
    assert len(store.recovered) == 1 and store.problems == []
    rec = store.load(store.recovered[0])
    assert rec.meta.incomplete and rec.n_samples == TICKS
    streams = camera_streams(store.path(store.recovered[0]))
    assert sorted(streams) == sorted(CAMERAS)
    for j, name in enumerate(CAMERAS):
        stream = streams[name]
        np.testing.assert_allclose(stream.time, np.arange(FRAMES) / 30.0)
        (frames,) = stream.frames(np.array([0, FRAMES // 2, FRAMES - 1]), block=3)
        for got, k in zip(frames, (0, FRAMES // 2, FRAMES - 1), strict=True):
            np.testing.assert_array_equal(got, _frame(k, j))
    assert list(takes.iterdir()) == []  # journal, camera file and its lock: all gone


def test_a_truncated_camera_file_gives_the_frames_it_holds_whole(copy):
    part = partial_path(copy / ".takes" / CAMERA_NAME)
    os.truncate(part, part.stat().st_size // 2)
    store = RecordingStore(copy)
    assert len(store.recovered) == 1 and store.problems == []
    streams = camera_streams(store.path(store.recovered[0]))
    assert sorted(streams) == sorted(CAMERAS)
    for j, name in enumerate(CAMERAS):
        stream = streams[name]
        count = stream.time.shape[0]
        assert 0 < count < FRAMES, count  # about half the bytes: about half the frames
        np.testing.assert_allclose(stream.time, np.arange(count) / 30.0)
        (frames,) = stream.frames(np.arange(count), block=count)
        for k in range(count):
            np.testing.assert_array_equal(frames[k], _frame(k, j))
    assert list((copy / ".takes").iterdir()) == []


def test_an_unreadable_camera_file_is_one_problem_and_the_recording_stays(copy):
    part = partial_path(copy / ".takes" / CAMERA_NAME)
    os.truncate(part, 40)  # not even the file's superblock is whole
    store = RecordingStore(copy)
    assert len(store.recovered) == 1
    (problem,) = store.problems
    assert problem == (
        f"recovered '{store.recovered[0]}' without cameras: {part.name}: its header is truncated;"
        f" kept as {part.name}.broken"
    )
    assert store.load(store.recovered[0]).n_samples == TICKS
    assert camera_streams(store.path(store.recovered[0])) == {}
    # kept for a closer look, like a broken journal; the journal and the lock are gone
    assert sorted(p.name for p in (copy / ".takes").iterdir()) == [part.name + ".broken"]
    assert RecordingStore(copy).problems == []  # said once


def test_a_camera_file_still_being_written_keeps_the_journal_for_the_next_recovery(store):
    path = store.journal_dir / CAMERA_NAME
    store.journal_dir.mkdir(parents=True, exist_ok=True)
    cameras = CameraFileWriter(path, ("front",), SHAPE, 30.0)
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE, cameras=path)
    for i in range(500):
        v = np.full(3, float(i))
        take.append(i / RATE, {"leader": (v, v, v, v), "follower": (v, v, v, v)}, (v, v, v))
    for k in range(15):
        cameras.append(k / 30.0, {"front": _frame(k, 0)})
    take.keep_for_recovery()  # the journal's writer is gone (a full disk, a crash of the recorder)
    early = RecordingStore(store.root)
    assert early.recovered == []
    (problem,) = early.problems
    assert f"its camera file {CAMERA_NAME} is still being written (kept for the next recovery)" in problem
    assert take.path.exists() and partial_path(path).exists()
    cameras.close(dropped=2)  # the camera process finishes the take's file
    later = RecordingStore(store.root)
    assert len(later.recovered) == 1 and later.problems == []
    stream = camera_streams(later.path(later.recovered[0]))["front"]
    np.testing.assert_allclose(stream.time, np.arange(15) / 30.0)
    with h5py.File(later.path(later.recovered[0]), "r") as f:
        assert f["cameras/front"].attrs["dropped"] == 2
    assert list(store.journal_dir.iterdir()) == []


def test_a_journal_naming_a_missing_camera_file_recovers_without_cameras(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE, cameras=store.journal_dir / CAMERA_NAME)
    for i in range(300):
        v = np.full(3, float(i))
        take.append(i / RATE, {"leader": (v, v, v, v), "follower": (v, v, v, v)}, (v, v, v))
    take.keep_for_recovery()
    fresh = RecordingStore(store.root)
    assert len(fresh.recovered) == 1
    assert fresh.problems == [
        f"recovered '{fresh.recovered[0]}' without cameras: its camera file {CAMERA_NAME} is missing"
    ]
    assert fresh.load(fresh.recovered[0]).n_samples == 300


def test_an_old_journal_without_a_camera_reference_recovers_as_before(store):
    store.journal_dir.mkdir(parents=True, exist_ok=True)
    beside = CameraFileWriter(store.journal_dir / CAMERA_NAME, ("front",), SHAPE, 30.0)
    beside.append(0.0, {"front": _frame(0, 0)})
    beside.close()
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE)  # no cameras: the header as it was
    for i in range(300):
        v = np.full(3, float(i))
        take.append(i / RATE, {"leader": (v, v, v, v), "follower": (v, v, v, v)}, (v, v, v))
    take.keep_for_recovery()
    assert b'"cameras"' not in take.path.read_bytes() and journal_cameras(take.path) is None
    fresh = RecordingStore(store.root)
    assert len(fresh.recovered) == 1 and fresh.problems == []
    assert fresh.load(fresh.recovered[0]).n_samples == 300
    assert camera_streams(fresh.path(fresh.recovered[0])) == {}
    # nothing ties that camera file to the journal: it is an orphan, removed only once stale
    assert [p.name for p in store.journal_dir.iterdir()] == [CAMERA_NAME]


def _age(path: Path, seconds: float = 3600.0) -> None:
    then = time.time() - seconds
    os.utime(path, (then, then))


def test_a_camera_file_no_journal_names_is_removed_once_stale(store):
    takes = store.journal_dir
    takes.mkdir(parents=True, exist_ok=True)

    def finished(name: str) -> Path:
        writer = CameraFileWriter(takes / name, ("front",), SHAPE, 30.0)
        writer.append(0.0, {"front": _frame(0, 0)})
        writer.close()
        return takes / name

    old = finished("old.cameras.h5")  # its journal is gone: an orphan
    young = finished("young.cameras.h5")  # may be a take starting right now
    cut = takes / "cut.cameras.h5"  # a killed writer's leftovers, its journal gone
    partial_path(cut).write_bytes(b"HDF")
    (takes / "cut.cameras.h5.lock").write_bytes(b"")
    named = finished("named.cameras.h5")  # a live take's, whose journal names it
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE, cameras=named)
    writing = CameraFileWriter(takes / "writing.cameras.h5", ("front",), SHAPE, 30.0)
    broken = takes / "kept.cameras.h5.part.broken"  # kept on purpose: never deleted
    broken.write_bytes(b"unreadable")
    other = takes / "notes.txt"
    other.write_text("not a camera file")
    for path in takes.iterdir():
        if path != young:
            _age(path)
    try:
        fresh = RecordingStore(store.root)
        assert fresh.recovered == [] and fresh.problems == []
        left = sorted(p.name for p in takes.iterdir())
        assert not old.exists() and not partial_path(cut).exists()
        assert "cut.cameras.h5.lock" not in left
        assert young.exists() and named.exists() and broken.exists() and other.exists()
        assert partial_path(takes / "writing.cameras.h5").exists()
    finally:
        writing.close(keep=False)
        take.abort()
    assert camera_file_of("x.cameras.h5.part") == "x.cameras.h5"
    assert camera_file_of("x.cameras.h5.part.broken") is None and camera_file_of(".cameras.h5") is None


def test_a_take_whose_camera_process_died_keeps_the_frames_it_wrote(killed, tmp_path):
    """The normal save of a take whose camera process was killed (the loop lived on)."""
    part = partial_path(killed / ".takes" / CAMERA_NAME)
    camera_file = tmp_path / CAMERA_NAME
    shutil.copyfile(part, partial_path(camera_file))
    meta = _meta(operation="recorded")
    store = RecordingStore(tmp_path / "data")
    name = store.save(synthetic_recording(TICKS, units=UNITS, seed=1, meta=meta), "take")
    line = attach_take_cameras(store.path(name), camera_file)
    killed_note = "its camera process was killed: the frames it wrote"
    assert line == f"cameras: {FRAMES} frames of front, side ({killed_note})"
    assert camera_streams(store.path(name))["side"].time.shape == (FRAMES,)
    assert list(tmp_path.glob("*.cameras.h5*")) == []
