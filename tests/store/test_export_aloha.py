"""export-aloha: files ACT's loader reads (checked against what its utils.py documents it reads).

ACT's loader (utils.py of the ACT repository: ``get_norm_stats``, ``EpisodicDataset``) opens
``<dir>/episode_{i}.hdf5`` for i in 0 … n-1, reads ``attrs['sim']``, ``/observations/qpos`` and
``/observations/qvel`` (T, D), ``/action`` (T, D) and ``/observations/images/<cam>`` (T, H, W, 3)
uint8 (channel last, divided by 255); it stacks qpos and action of all episodes into one tensor
(equal T) and keeps their dtype, so float64 files give float64 statistics that its float32 model
rejects. These tests check exactly those keys, dtypes and shapes.
"""

from __future__ import annotations

import dataclasses

import h5py
import numpy as np
import pytest

from retouch_console.backend.store import RecordingMeta
from retouch_console.backend.store.episodes import NOT_ACCEPTED, load_episodes
from retouch_console.backend.store.export_aloha import existing_episodes, export_aloha
from retouch_console.backend.store.labels import set_labels
from retouch_console.backend.store.resample import lowpass_resample
from retouch_console.cli import main
from retouch_console.errors import RecordingError
from retouch_console.tools.synthetic import synthetic_recording

CAM_SHAPE = (6, 8, 3)


def _take(n: int, seed: int, *, backend: str = "simulation", outcome: str | None = "success", alpha=False):
    meta = RecordingMeta(robot="crane_x7", backend=backend, controller="bilateral", outcome=outcome)
    rec = synthetic_recording(n, seed=seed, meta=meta, joint_names=("j1", "j2", "j3"))
    if alpha:
        rec = dataclasses.replace(rec, alpha=np.where(np.arange(n) < n // 2, 0.25, 0.75))
        rec = rec.with_meta(controller="retouch", alpha=0.25, operation="retouched")
    return rec


def _add_camera(store, name: str, cam: str, rate: float = 30.0) -> np.ndarray:
    """Give a saved recording a camera stream (as the recorder lays it out); frame k is all k."""
    path = store.path(name)
    with h5py.File(path, "r") as f:
        duration = f["time"][-1] - f["time"][0]
        t0 = f["time"][0]
    times = t0 + np.arange(int(duration * rate) + 1) / rate
    numbers = np.arange(times.shape[0], dtype=np.uint8)[:, None, None, None]
    frames = np.broadcast_to(numbers, (len(times), *CAM_SHAPE))
    with h5py.File(path, "a") as f:
        group = f.create_group(f"cameras/{cam}")
        group["frames"] = frames
        group["time"] = times
    return times


def _act_expectations(folder, n_episodes: int, cameras: tuple[str, ...] = ()) -> list[int]:
    """What ACT's loader reads, asserted; returns each episode's length."""
    lengths = []
    for i in range(n_episodes):
        with h5py.File(folder / f"episode_{i}.hdf5", "r") as root:
            assert isinstance(root.attrs["sim"], np.bool_)
            action = root["/action"]
            qpos, qvel = root["/observations/qpos"], root["/observations/qvel"]
            effort = root["/observations/effort"]
            assert action.dtype == qpos.dtype == qvel.dtype == effort.dtype == np.float32
            assert action.ndim == 2 and qpos.shape == action.shape and qvel.shape[0] == action.shape[0]
            t = action.shape[0]
            start = t // 3  # what EpisodicDataset reads for one sample
            assert root["/observations/qpos"][start].shape == (action.shape[1],)
            assert root["/action"][start:].shape == (t - start, action.shape[1])
            for cam in cameras:
                image = root[f"/observations/images/{cam}"]
                assert image.dtype == np.uint8 and image.shape == (t, *CAM_SHAPE)
                assert image.chunks == (1, *CAM_SHAPE)  # one frame read touches one chunk
            lengths.append(t)
    return lengths


def test_episodes_float32_and_at_the_rate(store, tmp_path):
    recs = [_take(1000, 1), _take(1500, 2, backend="hardware", alpha=True)]
    names = [store.save(r, f"take-{i}") for i, r in enumerate(recs)]
    written, skipped = export_aloha(store, names, tmp_path / "act", fps=50)
    assert skipped == {} and [n for n, _ in written] == names
    lengths = _act_expectations(tmp_path / "act", 2)
    assert lengths == [100, 150]  # 2 s and 3 s at 50 Hz
    with h5py.File(tmp_path / "act/episode_1.hdf5", "r") as f:
        assert f.attrs["sim"] == np.False_ and f.attrs["rate"] == 50.0 and f.attrs["source"] == b"take-1"
        assert [j.decode() for j in f.attrs["joint_names"]] == ["j1", "j2", "j3"]
        expected = lowpass_resample(recs[1].follower.angle, 500.0, 50.0).astype(np.float32)
        np.testing.assert_array_equal(f["/observations/qpos"][()], expected)
        np.testing.assert_array_equal(
            f["/action_effort"][()], lowpass_resample(recs[1].command.torque, 500, 50).astype(np.float32)
        )
        assert set(np.unique(f["alpha"][()])) == {0.25, 0.75}  # held, not smeared
        np.testing.assert_allclose(f["time"][()], np.arange(150) / 50.0, atol=1e-6)
    with h5py.File(tmp_path / "act/episode_0.hdf5", "r") as f:
        assert f.attrs["sim"] == np.True_ and "alpha" not in f


def _derived(n: int, seed: int):
    """A segment-ReTouch-like take: rows 400 … 409 and row 703 edited, the window replayed at
    half speed (so ``source_time`` bends), on a parent clock that starts at 100 s."""
    rec = _take(n, seed, alpha=True)
    edited = np.zeros(n, dtype=bool)
    edited[400:410] = True
    edited[703] = True
    step = np.where(edited, 0.5, 1.0) / 500.0
    source_time = 100.0 + np.concatenate([[0.0], np.cumsum(step[:-1])])
    return dataclasses.replace(rec, edited=edited, source_time=source_time)


def test_edited_mask_and_source_time(store, tmp_path):
    derived = _derived(1000, 5)
    names = [store.save(derived, "derived"), store.save(_take(1000, 6), "original")]
    export_aloha(store, names, tmp_path / "act", fps=50)
    _act_expectations(tmp_path / "act", 2)
    with h5py.File(tmp_path / "act/episode_0.hdf5", "r") as f:
        edited, source_time = f["edited"][()], f["source_time"][()]
    assert edited.dtype == np.uint8 and edited.shape == (100,)
    # Output k (at tick 10 k) covers ticks 10 k - 5 … 10 k + 5: the window reaches outputs 40
    # and 41, the one-tick edit at 703 output 70 (which a hold, taking tick 700, would drop).
    assert np.flatnonzero(edited).tolist() == [40, 41, 70]
    assert source_time.dtype == np.float64 and source_time.shape == (100,)
    np.testing.assert_array_equal(source_time, derived.source_time[::10])  # the ticks themselves
    assert np.all(np.diff(source_time) > 0) and source_time[0] == 100.0
    with h5py.File(tmp_path / "act/episode_1.hdf5", "r") as f:
        assert "edited" not in f and "source_time" not in f  # an original has neither


def test_source_time_interpolated_between_ticks(store, tmp_path):
    derived = _derived(1000, 7)
    export_aloha(store, [store.save(derived, "derived")], tmp_path / "act", fps=30)
    with h5py.File(tmp_path / "act/episode_0.hdf5", "r") as f:
        source_time = f["source_time"][()]
    ticks = np.arange(source_time.shape[0]) * 500 / 30
    expected = np.interp(ticks, np.arange(1000), derived.source_time)
    np.testing.assert_allclose(source_time, expected, rtol=0, atol=1e-12)
    assert source_time[0] == 100.0 and np.all(np.diff(source_time) > 0)


def test_equal_lengths_stack_as_acts_statistics_do(store, tmp_path):
    names = [store.save(_take(600, s), f"t{s}") for s in range(3)]
    export_aloha(store, names, tmp_path / "act")  # default: the recordings' own 500 Hz
    lengths = _act_expectations(tmp_path / "act", 3)
    assert lengths == [600, 600, 600]
    stacked = []
    for i in range(3):
        with h5py.File(tmp_path / f"act/episode_{i}.hdf5", "r") as root:
            stacked.append(root["/action"][()])
            angle = store.load(names[i]).follower.angle
            np.testing.assert_array_equal(root["/observations/qpos"][()], angle.astype(np.float32))
    stats = np.stack(stacked)
    assert stats.shape == (3, 600, 3) and stats.mean(axis=(0, 1)).dtype == np.float32


def test_cameras_go_under_observations_images(store, tmp_path):
    name = store.save(_take(1000, 3), "with-cam")
    frame_times = _add_camera(store, name, "front")
    export_aloha(store, [name], tmp_path / "act", fps=100)
    _act_expectations(tmp_path / "act", 1, cameras=("front",))
    with h5py.File(tmp_path / "act/episode_0.hdf5", "r") as f:
        images = f["/observations/images/front"][()]
    sample_times = np.arange(images.shape[0]) / 100.0
    held = np.searchsorted(frame_times, sample_times, side="right") - 1  # the frame in effect
    np.testing.assert_array_equal(images[:, 0, 0, 0], held)


def test_refusals(store, tmp_path):
    a = store.save(_take(500, 1), "a")
    b = store.save(_take(500, 2).with_meta(), "b")
    out = tmp_path / "act"
    export_aloha(store, [a], out)
    with pytest.raises(RecordingError, match="already holds 1 episode file.*--force"):
        export_aloha(store, [a, b], out)
    export_aloha(store, [b], out, force=True)
    assert sorted(p.name for p in out.iterdir()) == ["episode_0.hdf5"]
    with pytest.raises(RecordingError, match="above the recording's 500 Hz"):
        export_aloha(store, [a], tmp_path / "x", fps=1000)
    with pytest.raises(RecordingError, match="named twice"):
        export_aloha(store, [a, a], tmp_path / "x")
    other = synthetic_recording(500, seed=4, meta=_take(1, 0).meta, joint_names=("k1", "k2", "k3"))
    store.save(other, "other")
    with pytest.raises(RecordingError, match="one joint set"):
        export_aloha(store, [a, "other"], tmp_path / "x")
    slow = synthetic_recording(500, rate=250.0, seed=5, meta=_take(1, 0).meta, joint_names=("j1", "j2", "j3"))
    store.save(slow, "slow")
    with pytest.raises(RecordingError, match="different rates.*--fps"):
        export_aloha(store, [a, "slow"], tmp_path / "x")
    export_aloha(store, [a, "slow"], tmp_path / "mixed", fps=50)
    assert _act_expectations(tmp_path / "mixed", 2) == [50, 100]
    _add_camera(store, "b", "front")
    with pytest.raises(RecordingError, match="same cameras"):
        export_aloha(store, [a, "b"], tmp_path / "x")


def test_accepted_only(store, tmp_path):
    good = store.save(_take(500, 1), "good")
    failed = store.save(_take(500, 2, outcome="dropped the tube"), "failed")
    labelled = store.save(_take(500, 3, outcome=None), "labelled")
    set_labels(store.path(labelled), "accepted", "", ())
    set_labels(store.path(good), "rejected", "", ())  # a label overrides the outcome
    written, skipped = export_aloha(store, [good, failed, labelled], tmp_path / "act", accepted_only=True)
    assert [n for n, _ in written] == ["labelled"]
    assert skipped == {"good": NOT_ACCEPTED, "failed": NOT_ACCEPTED}
    with pytest.raises(RecordingError, match="none of the 2 recordings is labelled accepted"):
        export_aloha(store, [good, failed], tmp_path / "y", accepted_only=True)


def test_command_line(store, tmp_path, capsys):
    name = store.save(_take(500, 1), "cli-take")
    out = tmp_path / "act"
    argv = ["export-aloha", name, "--out", str(out), "--fps", "30", "--data-dir", str(store.root)]
    assert main(argv) == 0
    assert f"wrote {out / 'episode_0.hdf5'} from 'cli-take'" in capsys.readouterr().out
    assert _act_expectations(out, 1) == [30]
    assert main(argv) == 2
    assert "nothing was overwritten" in capsys.readouterr().err
    assert main([*argv, "--force"]) == 0
    assert main(["export-aloha", "missing", "--out", str(out), "--data-dir", str(store.root)]) == 2
    assert capsys.readouterr().err.startswith("error: ")


def test_incomplete_takes_skipped_unless_asked(store, tmp_path, capsys):
    whole = store.save(_take(500, 1), "whole")
    cut = [store.save(_take(300, s).with_meta(incomplete=True), f"cut{s}") for s in (2, 3)]
    out = tmp_path / "act"
    argv = ["export-aloha", whole, *cut, "--out", str(out), "--data-dir", str(store.root)]
    assert main(argv) == 0
    printed = capsys.readouterr().out.splitlines()
    skipped = [line for line in printed if line.startswith("skipped")]
    assert skipped == [
        "skipped 2 incomplete take(s), cut short by a safe stop, a fault or a crash: 'cut2', 'cut3'"
        " (--include-incomplete keeps them)"
    ]
    assert [p.name for p in existing_episodes(out)] == ["episode_0.hdf5"]
    assert main([*argv, "--force", "--include-incomplete"]) == 0
    assert len(existing_episodes(out)) == 3
    with h5py.File(out / "episode_1.hdf5", "r") as f:
        assert f.attrs["incomplete"] == np.True_ and f.attrs["source"] == b"cut2"
    with h5py.File(out / "episode_0.hdf5", "r") as f:
        assert f.attrs["incomplete"] == np.False_
    assert main(["export-aloha", *cut, "--out", str(tmp_path / "none"), "--data-dir", str(store.root)]) == 2
    assert "nothing to export: 2 incomplete ('cut2', 'cut3')" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()


def test_bilateral_layout_holds_the_follower_and_the_command(store, tmp_path):
    rec = _take(1000, 4)
    name = store.save(rec, "take")
    export_aloha(store, [name], tmp_path / "act", fps=50, layout="bilateral")
    _act_expectations(tmp_path / "act", 1)

    def at_50(values):
        return lowpass_resample(values, 500.0, 50.0).astype(np.float32)

    f_, c = rec.follower, rec.command
    with h5py.File(tmp_path / "act/episode_0.hdf5", "r") as f:
        qpos, action = f["/observations/qpos"][()], f["/action"][()]
        assert f.attrs["layout"] == b"bilateral" and f.attrs["state_dim"] == 9
        names = [n.decode() for n in f.attrs["state_names"]]
        assert "action_velocity" not in f and "action_effort" not in f  # inside /action
        np.testing.assert_array_equal(f["/observations/qvel"][()], at_50(f_.velocity))  # as ALOHA's
    assert names[:4] == ["j1.angle", "j2.angle", "j3.angle", "j1.velocity"] and names[-1] == "j3.torque"
    assert qpos.shape == action.shape == (100, 9)
    np.testing.assert_array_equal(qpos[:, 0:3], at_50(f_.angle))
    np.testing.assert_array_equal(qpos[:, 3:6], at_50(f_.velocity))
    np.testing.assert_array_equal(qpos[:, 6:9], at_50(f_.reaction_torque))
    np.testing.assert_array_equal(action[:, 0:3], at_50(c.angle))  # the same sample, not the next
    np.testing.assert_array_equal(action[:, 3:6], at_50(c.velocity))
    np.testing.assert_array_equal(action[:, 6:9], at_50(c.torque))


def test_pad_state_and_equal_length_as_acts_loader_reads(store, tmp_path, capsys):
    """What ACT's own code does with the files, step by step: ``get_norm_stats`` stacks every
    episode's qpos and action (one T), ``EpisodicDataset`` pads the action from a start to the
    episode's T (so batches collate only at one T), and the model's layers take 14 columns."""
    names = [store.save(_take(n, s, alpha=True), f"t{s}") for n, s in ((1000, 1), (700, 2), (850, 3))]
    out = tmp_path / "act"
    argv = ["export-aloha", *names, "--out", str(out), "--fps", "50", "--data-dir", str(store.root)]
    assert main([*argv, "--layout", "bilateral", "--pad-state", "14", "--equal-length"]) == 0
    episodes = load_episodes(store, names, 50)[0]
    qpos, action = [], []
    for i, ep in enumerate(episodes):
        with h5py.File(out / f"episode_{i}.hdf5", "r") as root:
            assert root["/observations/qpos"].shape == root["/action"].shape == (100, 14)
            assert root["/observations/qvel"].shape == (100, 14)
            assert root.attrs["state_dim"] == 9 and root.attrs["padded_to"] == 14
            assert root.attrs["length"] == ep.n_samples
            is_pad = root["/is_pad"][()]
            assert is_pad.dtype == np.uint8
            assert is_pad.tolist() == [0] * ep.n_samples + [1] * (100 - ep.n_samples)
            q, a = root["/observations/qpos"][()], root["/action"][()]
            np.testing.assert_array_equal(q[:, 9:], 0.0)  # the zero columns
            real = ep.n_samples
            np.testing.assert_array_equal(q[:real, :9], ep.observation("bilateral").astype(np.float32))
            np.testing.assert_array_equal(a[real:], np.repeat(a[real - 1 : real], 100 - real, axis=0))  # held
            np.testing.assert_allclose(root["/time"][()], np.arange(100) / 50, atol=1e-6)
            assert root["/alpha"].shape == (100,)
            start = 80  # one sample as EpisodicDataset reads it: the action from start on, padded
            padded = np.zeros(root["/action"].shape, dtype=np.float32)
            padded[: 100 - start] = root["/action"][start:]
            assert padded.shape == (100, 14)
            qpos.append(q)
            action.append(a)
    stacked = np.stack(qpos), np.stack(action)  # get_norm_stats: fails on unequal T
    assert stacked[0].shape == stacked[1].shape == (3, 100, 14)
    # Wider than the padding: refused before any file is written.
    assert main([*argv, "--force", "--pad-state", "8"]) == 0  # the joint layout: 3 columns
    assert main([*argv, "--out", str(tmp_path / "x"), "--layout", "bilateral", "--pad-state", "8"]) == 2
    err = capsys.readouterr().err
    assert "--pad-state 8: the bilateral layout's state is 9 columns wide, more than 8" in err
    assert not (tmp_path / "x").exists()
