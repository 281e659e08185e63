"""Batch edits: several recordings (or a tag) in one ``copy`` / ``retouch`` / ``speed-up``, each
run's lines under its name in the given order, one refusal not stopping the others; with
``--workers`` the same files as serially."""

import numpy as np
import pytest

from retouch_console.backend.runtime.rig import home_pose
from retouch_console.backend.store import CommandTrack, Recording, RecordingMeta, RecordingStore, UnitTrack
from retouch_console.cli import main
from retouch_console.robot import load_robot


def hold(config, seconds=0.3, lift=0.0):
    n = int(round(seconds / config.control.period))
    angle = np.tile(home_pose(config), (n, 1))
    angle[:, 1] += np.linspace(0.0, lift, n)
    zeros = np.zeros_like(angle)
    track = UnitTrack(angle, zeros, zeros, zeros)
    meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral", name="hold")
    units = {"leader": track, "follower": track}
    return Recording(np.arange(n) * config.control.period, 1.0 / config.control.period,
                     tuple(config.joint_names), units, CommandTrack(angle, zeros, zeros), meta)


@pytest.fixture
def store(tmp_path):
    config = load_robot()
    store = RecordingStore(tmp_path / "data")
    for name, lift in (("a", 0.0), ("b", 0.02), ("c", 0.04)):
        store.save(hold(config, lift=lift), name)
    store.set_labels("b", "accepted", tags=("batch",))
    store.set_labels("c", "accepted", tags=("batch",))
    return store


def children(store, parent):
    return sorted(i.name for i in store.list() if i.meta is not None and i.meta.parent == parent)


def test_copy_of_several_recordings_saves_each_with_its_parent(store, capsys):
    assert main(["copy", "a", "b", "--data-dir", str(store.root), "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert out.index("== a") < out.index("== b")
    assert out.count("copy: saved '") == 2
    assert out.strip().endswith("copy: 2 recording(s), all done")
    assert len(children(store, "a")) == 1 and len(children(store, "b")) == 1


def test_a_tag_chooses_the_tagged_recordings_after_the_named_ones(store, capsys):
    code = main(["retouch", "a", "--tag", "batch", "--alpha", "0.5", "--data-dir", str(store.root),
                 "--no-progress"])
    assert code == 0
    out = capsys.readouterr().out
    assert [line[3:] for line in out.splitlines() if line.startswith("== ")] == ["a", "b", "c"]
    assert all(len(children(store, n)) == 1 for n in "abc")


def test_one_refused_recording_is_its_own_error_line_and_the_others_go_on(store, capsys):
    assert main(["speed-up", "a", "missing", "c", "2", "--data-dir", str(store.root)]) == 2
    out = capsys.readouterr().out
    section = out.split("== missing")[1].split("== c")[0]
    assert section.strip().startswith("error: ") and "missing" in section
    assert out.strip().endswith("speed-up: 3 recording(s), not all done")
    assert store.exists("a-x2") and store.exists("c-x2")


def test_an_unknown_tag_and_ports_are_refused_before_anything_runs(store, capsys):
    assert main(["copy", "--tag", "nothing", "--data-dir", str(store.root)]) == 2
    assert "no recording of" in capsys.readouterr().err
    assert main(["copy", "a", "b", "--follower", "/dev/ttyUSB0", "--data-dir", str(store.root)]) == 2
    assert "leave out the unit ports" in capsys.readouterr().err
    assert sorted(store.names()) == ["a", "b", "c"]


def test_speed_up_on_ray_workers_writes_what_the_serial_run_writes(store, tmp_path, capsys):
    pytest.importorskip("ray")
    serial = RecordingStore(tmp_path / "serial")
    for name in ("a", "b", "c"):
        serial.save(store.load(name), name)
    assert main(["speed-up", "a", "b", "c", "3", "--data-dir", str(serial.root)]) == 0
    assert main(["speed-up", "a", "b", "c", "3", "--data-dir", str(store.root), "--workers", "2"]) == 0
    out = capsys.readouterr().out
    assert "workers: a local Ray, 2 CPUs" in out
    for name in ("a-x3", "b-x3", "c-x3"):
        ours, theirs = store.load(name), serial.load(name)
        assert np.array_equal(ours.command.angle, theirs.command.angle)
        assert ours.meta.parent == theirs.meta.parent == name[0]
