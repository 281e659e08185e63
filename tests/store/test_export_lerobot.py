"""export-lerobot: a dataset written through LeRobot's API and read back by LeRobot's own
``LeRobotDataset``, frame for frame. The round trip needs LeRobot (scripts/test.sh installs its
dataset module); the missing-extra message is tested without it."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from importlib import metadata

import h5py
import numpy as np
import pytest

import retouch_console.backend.store.export_lerobot as export_lerobot_module
from retouch_console.backend.store import RecordingMeta
from retouch_console.backend.store.episodes import load_episodes
from retouch_console.backend.store.export_lerobot import (
    MISSING_LEROBOT,
    episode_frames,
    export_lerobot,
    features,
)
from retouch_console.cli import main
from retouch_console.errors import RecordingError
from retouch_console.tools.synthetic import synthetic_recording

JOINTS = ("j1", "j2", "j3")


def _take(n: int, seed: int, *, alpha: float | None = None, outcome: str | None = "success"):
    meta = RecordingMeta(robot="crane_x7", backend="simulation", controller="bilateral", outcome=outcome)
    rec = synthetic_recording(n, seed=seed, meta=meta, joint_names=JOINTS)
    if alpha is not None:
        rec = dataclasses.replace(rec, alpha=np.where(np.arange(n) < n // 3, 0.0, alpha))
    return rec


def _not_installed(name: str):
    raise metadata.PackageNotFoundError(name)


def test_missing_lerobot_is_one_line(store, tmp_path, monkeypatch, capsys):
    name = store.save(_take(100, 1), "t")
    monkeypatch.setitem(sys.modules, "lerobot", None)  # import lerobot now raises ImportError
    monkeypatch.setitem(sys.modules, "lerobot.datasets", None)
    monkeypatch.setitem(sys.modules, "lerobot.datasets.lerobot_dataset", None)
    monkeypatch.setattr(export_lerobot_module.metadata, "distribution", _not_installed)  # nor its metadata
    with pytest.raises(RecordingError, match="pip install 'retouch-console\\[lerobot\\]'"):
        export_lerobot(store, [name], tmp_path / "ds")
    assert main(["export-lerobot", name, "--out", str(tmp_path / "ds"), "--data-dir", str(store.root)]) == 2
    err = capsys.readouterr().err
    assert err == f"error: {MISSING_LEROBOT}\n"
    assert not (tmp_path / "ds").exists()


def test_edited_feature_description_without_lerobot(store):
    """What is handed to LeRobot, checked where LeRobot is not installed."""
    derived = _take(1000, 8)
    edited = np.zeros(1000, dtype=bool)
    edited[400:410] = True
    names = [store.save(dataclasses.replace(derived, edited=edited), "d"), store.save(_take(500, 9), "o")]
    episodes, _ = load_episodes(store, names, 50)
    feats = features(episodes)
    assert feats["edited"] == {"dtype": "float32", "shape": (len(JOINTS),), "names": list(JOINTS)}
    assert "observation.alpha" not in feats and not any(k.startswith("observation.edited") for k in feats)
    marks = episode_frames(episodes[0], False, True)["edited"]
    assert marks.dtype == np.float32 and marks.shape == (100, len(JOINTS))
    assert np.flatnonzero(marks[:, 0]).tolist() == [40, 41] and np.all(marks == marks[:, :1])
    np.testing.assert_array_equal(episode_frames(episodes[1], False, True)["edited"], 0.0)  # the original
    assert "edited" not in features(episodes[1:]) and "edited" not in episode_frames(episodes[1], False)


@pytest.fixture
def lerobot(monkeypatch):
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")  # everything is local; never ask the Hub
    module = pytest.importorskip("lerobot.datasets.lerobot_dataset")
    import tqdm

    # LeRobot's progress bars would start tqdm's monitor thread, which lives as long as the
    # interpreter (the suite checks that a module leaves no thread behind).
    monkeypatch.setattr(tqdm.std.tqdm, "monitor_interval", 0)
    return module


def test_round_trip_frame_for_frame(store, tmp_path, lerobot):
    names = [store.save(_take(1000, 1), "bilateral"), store.save(_take(1500, 2, alpha=0.6), "retouched")]
    dataset, skipped = export_lerobot(store, names, tmp_path / "ds", fps=50, task="hand over the tube")
    assert skipped == {} and dataset.meta.total_episodes == 2 and dataset.meta.total_frames == 100 + 150

    back = lerobot.LeRobotDataset("local/ds", root=tmp_path / "ds")
    assert back.fps == 50 and back.meta.robot_type == "crane_x7" and len(back) == 250
    for key in ("observation.state", "observation.velocity", "observation.effort", "action"):
        assert back.features[key]["names"] == list(JOINTS) and back.features[key]["dtype"] == "float32"
    episodes, _ = load_episodes(store, names, 50)
    row = 0
    for index, ep in enumerate(episodes):
        alpha = ep.alpha if ep.alpha is not None else np.zeros(ep.n_samples)
        expected = {
            "observation.state": ep.state,
            "observation.velocity": ep.velocity,
            "observation.effort": ep.effort,
            "action": ep.action,
            "action.velocity": ep.action_velocity,
            "action.effort": ep.action_effort,
            "observation.alpha": np.repeat(alpha[:, None], len(JOINTS), axis=1),
        }
        for k in range(ep.n_samples):
            frame = back[row]
            assert int(frame["episode_index"]) == index and int(frame["frame_index"]) == k
            assert float(frame["timestamp"]) == pytest.approx(k / 50)
            assert frame["task"] == "hand over the tube"
            for key, values in expected.items():
                got = frame[key].numpy()
                assert got.dtype == np.float32
                np.testing.assert_array_equal(got, values[k].astype(np.float32), err_msg=f"{key} row {row}")
            row += 1
    assert set(np.unique(back.hf_dataset["observation.alpha"])) == {0.0, np.float32(0.6)}


def test_edited_mask_per_frame(store, tmp_path, lerobot):
    derived = _take(1000, 5, alpha=0.4)
    edited = np.zeros(1000, dtype=bool)
    edited[400:410] = True
    edited[703] = True  # one tick: still marks the frame that covers it
    derived = dataclasses.replace(derived, edited=edited, source_time=100.0 + derived.time)
    names = [store.save(derived, "derived"), store.save(_take(500, 6), "original")]
    dataset, _ = export_lerobot(store, names, tmp_path / "ds", fps=50)
    back = lerobot.LeRobotDataset("local/ds", root=tmp_path / "ds")
    assert back.features["edited"]["names"] == list(JOINTS) and back.features["edited"]["dtype"] == "float32"
    marks = np.stack([np.asarray(v) for v in back.hf_dataset["edited"]])
    assert marks.shape == (100 + 50, len(JOINTS)) and np.all(marks == marks[:, :1])  # same per joint
    # Frame k (at tick 10 k) covers ticks 10 k - 5 … 10 k + 5; the original is all its own.
    assert np.flatnonzero(marks[:, 0]).tolist() == [40, 41, 70]
    episodes, _ = load_episodes(store, names, 50)
    np.testing.assert_array_equal(marks[:100, 0], episodes[0].edited.astype(np.float32))


def test_no_edited_feature_without_a_mask(store, tmp_path, lerobot):
    dataset, _ = export_lerobot(store, [store.save(_take(500, 7, alpha=0.3), "t")], tmp_path / "ds", fps=50)
    assert "edited" not in dataset.features and "observation.alpha" in dataset.features


def test_action_chunks_and_stats(store, tmp_path, lerobot):
    names = [store.save(_take(700, s), f"t{s}") for s in (3, 4)]
    export_lerobot(store, names, tmp_path / "ds", fps=100)
    chunk = [k / 100 for k in range(20)]
    back = lerobot.LeRobotDataset("local/ds", root=tmp_path / "ds", delta_timestamps={"action": chunk})
    last = back[back.meta.episodes["dataset_to_index"][0] - 5]  # five frames before episode 0 ends
    assert tuple(last["action"].shape) == (20, len(JOINTS))
    assert last["action_is_pad"].tolist() == [False] * 5 + [True] * 15  # padded, not the next episode
    stats = back.meta.stats["observation.effort"]
    every = np.concatenate([e.effort for e in load_episodes(store, names, 100)[0]])
    np.testing.assert_allclose(np.asarray(stats["mean"]).ravel(), every.mean(axis=0), rtol=1e-4, atol=1e-6)


def test_accepted_only_and_refusals(store, tmp_path, lerobot, capsys):
    good = store.save(_take(500, 1), "good")
    bad = store.save(_take(500, 2, outcome="dropped the tube"), "bad")
    out = tmp_path / "ds"
    argv = ["export-lerobot", good, bad, "--out", str(out), "--accepted-only", "--fps", "50"]
    assert main([*argv, "--data-dir", str(store.root)]) == 0
    printed = capsys.readouterr().out
    assert "skipped 'bad' (not labelled accepted)" in printed
    assert "wrote 1 episode(s), 50 frames at 50 fps" in printed
    assert lerobot.LeRobotDataset("local/ds", root=out).meta.total_episodes == 1
    with pytest.raises(RecordingError, match="already exists"):
        export_lerobot(store, [good], out)
    with pytest.raises(RecordingError, match="not a whole number of frames per second"):
        export_lerobot(store, [good], tmp_path / "odd", fps=29.97)
    assert not (tmp_path / "odd").exists()


def _add_camera(store, name: str, n_frames: int, shape=(48, 64, 3)) -> None:
    """A 30 Hz camera stream in a saved recording; frame k is a flat grey of level 4k."""
    levels = (np.arange(n_frames) * 4).astype(np.uint8)
    with h5py.File(store.path(name), "a") as f:
        f["cameras/front/frames"] = np.broadcast_to(levels[:, None, None, None], (n_frames, *shape))
        f["cameras/front/time"] = np.arange(n_frames) / 30.0


def test_cameras_as_images_round_trip(store, tmp_path, lerobot):
    name = store.save(_take(500, 5), "cam")
    _add_camera(store, name, 30)
    export_lerobot(store, [name], tmp_path / "ds", fps=30, videos=False)
    back = lerobot.LeRobotDataset("local/ds", root=tmp_path / "ds")
    assert back.features["observation.images.front"]["dtype"] == "image"
    for k in (0, 10, 29):
        image = back[k]["observation.images.front"]  # (3, H, W) float in [0, 1]
        assert tuple(image.shape) == (3, 48, 64)
        np.testing.assert_array_equal(np.round(image.numpy() * 255), 4 * k)


def test_cameras_as_video(store, tmp_path, lerobot):
    av = pytest.importorskip("av")
    name = store.save(_take(500, 6), "cam")
    _add_camera(store, name, 30)
    export_lerobot(store, [name], tmp_path / "ds", fps=30)
    videos = list((tmp_path / "ds/videos/observation.images.front").rglob("*.mp4"))
    assert len(videos) == 1
    with av.open(str(videos[0])) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == 30 and frames[0].shape == (48, 64, 3)
    means = np.array([f.mean() for f in frames])
    np.testing.assert_allclose(means, 4 * np.arange(30), atol=3)  # lossy, but each frame in place


def test_bilateral_layout_read_back_and_seen_by_policies(store, tmp_path, lerobot):
    """``--layout bilateral``: observation.state and action are (3 J,) — angle, velocity and
    torque — the two keys LeRobot's policies take as state and action, so force reaches them."""
    names = [store.save(_take(1000, 11), "a"), store.save(_take(600, 12, alpha=0.5), "b")]
    out = tmp_path / "ds"
    argv = ["export-lerobot", *names, "--out", str(out), "--fps", "50", "--layout", "bilateral"]
    assert main([*argv, "--data-dir", str(store.root)]) == 0
    back = lerobot.LeRobotDataset("local/ds", root=out)
    columns = [f"{j}.{part}" for part in ("angle", "velocity", "torque") for j in JOINTS]
    for key in ("observation.state", "action"):
        assert back.features[key]["shape"] == (9,) and back.features[key]["names"] == columns
    assert not {"observation.velocity", "observation.effort", "action.velocity"} & set(back.features)
    state = np.stack([np.asarray(v) for v in back.hf_dataset["observation.state"]])
    action = np.stack([np.asarray(v) for v in back.hf_dataset["action"]])
    episodes, _ = load_episodes(store, names, 50)
    follower = np.concatenate([np.hstack([ep.state, ep.velocity, ep.effort]) for ep in episodes])
    command = np.concatenate([np.hstack([e.action, e.action_velocity, e.action_effort]) for e in episodes])
    np.testing.assert_array_equal(state, follower.astype(np.float32))
    np.testing.assert_array_equal(action, command.astype(np.float32))  # the same sample, not the next
    torque = back[5]["observation.state"].numpy()[6:]  # through the loader's own __getitem__
    np.testing.assert_array_equal(torque, episodes[0].effort[5].astype(np.float32))
    try:  # where LeRobot's policies learn their input and output features from
        from lerobot.datasets.utils import dataset_to_policy_features
    except ImportError:  # LeRobot >= 0.5
        from lerobot.utils.feature_utils import dataset_to_policy_features
    policy = dataset_to_policy_features(back.meta.features)
    assert policy["observation.state"].shape == (9,) and policy["action"].shape == (9,)


def test_missing_datasets_names_the_cause_and_the_fix(store, tmp_path, lerobot):
    """LeRobot installed, its dataset stack not: the line names the ImportError and the pip
    command, not "LeRobot is not installed". In a process of its own, ``datasets`` blocked."""
    from importlib import metadata as md

    name = store.save(_take(100, 1), "t")
    version = md.version("lerobot")
    code = (
        "import sys; sys.modules['datasets'] = None\n"
        "from retouch_console.cli import main\n"
        f"sys.exit(main(['export-lerobot', {name!r}, '--out', {str(tmp_path / 'ds')!r},"
        f" '--data-dir', {str(store.root)!r}]))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 2, done.stderr
    extras = md.metadata("lerobot").get_all("Provides-Extra") or []
    fix = f"lerobot[dataset]=={version}" if "dataset" in extras else f"lerobot=={version}"  # 0.4: no extra
    assert done.stderr == (
        f"error: export-lerobot cannot import LeRobot {version}'s dataset module"
        f" (import of datasets halted; None in sys.modules): pip install '{fix}'\n"
    )
    assert not (tmp_path / "ds").exists()
