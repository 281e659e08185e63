"""Headless runs: record with a scripted hand, copy at ×k, ReTouch with a push; summaries."""

import numpy as np
import pytest
from runtime_helpers import make_engine

from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.headless import record_take, replay, script_for
from retouch_console.commands.headless import parse_push
from retouch_console.errors import ConfigError


@pytest.fixture(scope="module")
def recorded(config, params, tmp_path_factory):
    from retouch_console.backend.store import RecordingStore

    store = RecordingStore(tmp_path_factory.mktemp("headless"))
    engine = make_engine(config, params, store, units=("leader", "follower"))
    script = script_for("reach", engine.arms["leader"].hand_pose()[0], 3.0)
    seen = []
    summary = record_take(engine, script, 3.0, progress=lambda done, total: seen.append(done))
    return store, summary, seen


def test_record_saves_a_take_and_reports_it(recorded):
    store, summary, seen = recorded
    assert summary.operation == "record" and summary.safety is None
    rec = store.load(summary.name)
    assert rec.duration == pytest.approx(3.0) and summary.motion == pytest.approx(3.0)
    assert summary.tracking_rms.shape == (8,) and summary.tracking_rms.max() < 0.05
    assert summary.realtime_factor > 0 and seen[-1] == 3.0


def test_copy_at_speed_k_saves_a_child_recording(recorded, config, params):
    store, summary, _ = recorded
    engine = make_engine(config, params, store, units=("follower",), save_play=True)
    rec = store.load(summary.name)
    out = replay(engine, Mode.PLAY, rec, summary.name, speed=2.0)
    assert out.safety is None, out.safety
    copy = store.load(out.name)
    assert copy.meta.parent == summary.name and copy.meta.speed_factor == pytest.approx(2.0)
    assert out.motion == pytest.approx(rec.duration / 2, abs=0.01)
    assert copy.n_samples == pytest.approx(rec.n_samples / 2, abs=2)


def test_retouch_with_a_push_saves_the_edit(recorded, config, params):
    store, summary, _ = recorded
    rec = store.load(summary.name)
    engine = make_engine(config, params, store, units=("follower", "editor"))
    push = (np.array([0.0, 0.0, 4.0]), 0.4, 0.9)
    out = replay(engine, Mode.RETOUCH, rec, summary.name, alpha=0.7, push=push)
    edit = store.load(out.name)
    assert edit.meta.operation == "retouched" and edit.meta.alpha == 0.7 and out.safety is None
    lifted = np.abs(edit.command.torque - rec.command.torque).max()
    assert lifted > 0.1  # N·m: the push is in the recorded force


def test_scripts_and_pushes_are_checked():
    with pytest.raises(ConfigError):
        script_for("dance", np.zeros(3), 1.0)
    with pytest.raises(ConfigError):
        script_for("press", np.zeros(3), 0.0)
    force, t0, t1 = parse_push("0,3,-1@1.0-2.5")
    assert np.array_equal(force, [0, 3, -1]) and (t0, t1) == (1.0, 2.5)
    assert parse_push(None) is None
    for bad in ("0,3@1-2", "0,0,1@2-1", "push"):
        with pytest.raises(ConfigError):
            parse_push(bad)


def test_cli_record_copy_retouch(tmp_path, capsys):
    from retouch_console.backend.store import RecordingStore
    from retouch_console.cli import main

    common = ["--data-dir", str(tmp_path), "--no-progress"]
    assert main(["record", "--seconds", "1.0", "--script", "reach", *common]) == 0
    out = capsys.readouterr().out
    assert "record: saved '" in out and "x real time" in out
    name = out.split("'")[1]
    assert main(["copy", name, *common]) == 0
    assert "copy: saved '" in capsys.readouterr().out
    assert main(["retouch", name, "--alpha", "0.5", "--push", "0,2,0@0.2-0.6", *common]) == 0
    edited = capsys.readouterr().out.split("'")[1]
    meta = RecordingStore(tmp_path).load(edited).meta
    assert meta.operation == "retouched" and meta.parent == name
    assert main(["copy", "no-such-recording", *common]) == 2
