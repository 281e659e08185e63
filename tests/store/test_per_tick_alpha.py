"""Per-tick α of a ReTouch take, and takes a safe stop cut short: journal, file, listing."""

from __future__ import annotations

import os

import h5py
import numpy as np
import pytest

from retouch_console.backend.store import RecordingMeta, RecordingStore
from retouch_console.backend.store.info import list_line, summary_lines
from retouch_console.errors import RecordingError
from retouch_console.tools.synthetic import synthetic_recording

JOINTS = ("j1", "j2", "j3")
UNITS = ("leader", "follower", "editor")
RATE = 500.0


def _meta(**changes) -> RecordingMeta:
    fields = {"robot": "test", "backend": "simulation", "controller": "retouch", "alpha": 0.5}
    return RecordingMeta(**{**fields, "operation": "retouched", **changes})


def _append(take, ticks: int, alpha) -> None:
    for i in range(ticks):
        row = np.full(len(JOINTS), float(i))
        units = {u: (row + k, row, row, row) for k, u in enumerate(UNITS)}
        take.append(i / RATE, units, (row, row, row), (alpha(i),))


def _alpha(i: int) -> float:
    """α as an operator would move it: 0.5, then 0.8 from tick 100, then 0.25 from tick 220."""
    return 0.5 if i < 100 else 0.8 if i < 220 else 0.25


def test_alpha_of_every_tick_is_saved_and_loaded(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE, scalars=("alpha",))
    _append(take, 300, _alpha)
    rec = store.load(take.finish())
    np.testing.assert_array_equal(rec.alpha, [_alpha(i) for i in range(300)])
    assert rec.meta.alpha == 0.5  # the value at the take's start
    np.testing.assert_array_equal(rec.units["editor"].angle[:, 0], np.arange(300) + 2.0)  # columns intact
    assert any("alpha per tick 0.25 .. 0.8" in line for line in summary_lines(rec, store.path(rec.meta.name)))


def test_a_row_without_its_alpha_is_refused(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE, scalars=("alpha",))
    row = np.zeros(len(JOINTS))
    with pytest.raises(RecordingError, match="per-tick scalar"):
        take.append(0.0, {u: (row, row, row, row) for u in UNITS}, (row, row, row))
    take.abort()
    with pytest.raises(RecordingError, match="scalars"):
        store.begin_take(_meta(), UNITS, JOINTS, RATE, scalars=("beta",))


def test_a_killed_take_keeps_its_alpha_on_recovery(tmp_path):
    store = RecordingStore(tmp_path / "data")
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE, scalars=("alpha",))
    _append(take, 250, _alpha)
    take.flush()
    # the writer dies without finishing: release the journal as a killed process would
    take._stop()
    os.close(take._fd)
    (name,) = RecordingStore(tmp_path / "data", recover=False).recover()
    rec = store.load(name)
    assert rec.meta.incomplete
    np.testing.assert_array_equal(rec.alpha, [_alpha(i) for i in range(250)])


def test_files_without_alpha_still_load_and_bad_alpha_is_refused(store, tmp_path):
    old = synthetic_recording(50, units=("follower",), seed=3)
    name = store.save(old)
    assert store.load(name).alpha is None  # optional: files from before per-tick α
    for bad, problem in (
        (np.full(50, 1.5), "outside"),
        (np.full(49, 0.5), "shape"),
        (np.full(50, np.nan), "NaN"),
    ):
        path = tmp_path / f"bad-{problem}.h5"
        path.write_bytes(store.path(name).read_bytes())
        with h5py.File(path, "r+") as f:
            f["alpha"] = bad
        with pytest.raises(RecordingError, match=problem):
            RecordingStore(tmp_path).load(path.stem)


def test_speed_up_keeps_every_kth_alpha(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE, scalars=("alpha",))
    _append(take, 300, _alpha)
    name = take.finish()
    fast = store.load(store.speed_up(name, 3))
    np.testing.assert_array_equal(fast.alpha, [_alpha(i) for i in range(0, 300, 3)])


def test_a_take_cut_by_a_safe_stop_is_marked_with_its_reason(store):
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE, scalars=("alpha",))
    _append(take, 120, _alpha)
    name = take.finish(stopped="follower: joint_2 beyond its joint limit")
    rec = store.load(name)
    assert rec.meta.incomplete and rec.meta.outcome == "safe stop: follower: joint_2 beyond its joint limit"
    (info,) = [i for i in store.list() if i.name == name]
    assert "incomplete: safe stop: follower: joint_2" in list_line(info)
    # a take that ends normally is not marked
    take = store.begin_take(_meta(), UNITS, JOINTS, RATE, scalars=("alpha",))
    _append(take, 120, _alpha)
    rec = store.load(take.finish())
    assert not rec.meta.incomplete and rec.meta.outcome is None
