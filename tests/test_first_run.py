"""The console's first run: the demonstration it records is filmed by the simulated cameras the
console records takes with (commands/demo.py), so the *Cameras* tab has frames from the start.

The quick tests film a short take through the same observer and child renderer; the slow one
records the whole first-run demonstration (a minute, and a software renderer's frames).
"""

from __future__ import annotations

import argparse

import numpy as np
import pytest

from retouch_console.backend.runtime.cameras import CameraChoice
from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.camera_file import attach_cameras
from retouch_console.backend.store.cameras import camera_streams
from retouch_console.commands import console as console_command
from retouch_console.commands import demo
from retouch_console.robot import load_robot


def test_the_consoles_camera_choice_picks_the_cameras_that_film_it():
    config = load_robot()
    assert demo.demo_cameras(config, None) == ()  # --no-cameras: not filmed
    assert demo.demo_cameras(config, CameraChoice()) == config.cameras.names  # the default: all
    assert demo.demo_cameras(config, CameraChoice(("wrist",))) == ("wrist",)
    # a USB camera cannot film a simulated past: the others still do
    assert demo.demo_cameras(config, CameraChoice(None, (("wrist", "0"),))) == ("scene",)


def test_a_take_filmed_through_the_observer_gets_frames_on_its_clock(tmp_path):
    from retouch_console.backend.runtime.headless import make_engine, record_take, run_engine, script_for
    from retouch_console.backend.tasks.scenes import tube_scene

    config = load_robot()
    store = RecordingStore(tmp_path / "takes")
    engine = make_engine(config, store, ("leader", "follower"), scene=tube_scene)
    film = demo.DemoFilm()
    film(engine)  # before the take: nothing kept
    assert film.shots == []
    # a scripted hand holds the leader (the take begins) and moves it
    script = script_for("press", engine.arms["leader"].hand_pose()[0], 2.0)
    summary = record_take(engine, script, 2.0, lambda t, total: film(engine))
    run_engine(engine, 0.1)
    assert summary.name is not None
    take_times = [t for t, _ in film.shots]
    assert len(take_times) >= 3 and take_times == sorted(take_times)
    assert all(qpos.shape == (engine.rig.arms["follower"].model.nq,) for _, qpos in film.shots)
    side = tmp_path / "take.cameras.h5"
    demo.film_shots(("scene",), film.shots, side)
    assert attach_cameras(store.path(summary.name), side) == len(film.shots)
    streams = camera_streams(store.path(summary.name))
    time = store.load(summary.name).time
    assert list(streams) == ["scene"]
    stamps = streams["scene"].time
    assert np.allclose(stamps, take_times) and time[0] <= stamps[0] and stamps[-1] <= time[-1]
    (image,) = np.concatenate(list(streams["scene"].frames(np.array([0]))))
    assert image.shape == (config.cameras.height, config.cameras.width, 3) and image.std() > 0


def test_frames_that_cannot_be_rendered_are_one_line_and_the_demo_is_kept(tmp_path, monkeypatch, caplog):
    with pytest.raises(demo.RetouchError, match="cannot film the demonstration: ConfigError"):
        demo.film_shots(("scene",), [(0.0, np.zeros(3))], tmp_path / "x.cameras.h5")  # a wrong pose

    def no_opengl(names, shots, path):
        raise demo.RetouchError("cannot film the demonstration: cannot render cameras")

    monkeypatch.setattr(demo, "film_shots", no_opengl)
    store = RecordingStore(tmp_path / "first")
    name = demo.record_first_demo(store, load_robot(), CameraChoice())
    assert name is not None and camera_streams(store.path(name)) == {}  # kept, without frames
    assert any("has no camera frames" in r.getMessage() for r in caplog.records)


def test_the_console_command_records_the_first_demo_with_its_cameras(tmp_path, monkeypatch):
    asked = {}

    def first_demo(store, config, cameras):
        asked["demo"] = (store.root, cameras)

    class Session:
        def __init__(self, *args, **kwargs) -> None:
            asked["session"] = kwargs

        def __enter__(self):
            raise KeyboardInterrupt  # enough: what it was given is known

        def __exit__(self, *exc) -> None:
            pass

    monkeypatch.setattr(demo, "record_first_demo", first_demo)
    monkeypatch.setattr("retouch_console.ui.session.ConsoleSession", Session)
    choice = CameraChoice(("scene",))
    args = argparse.Namespace(
        no_demo=False, data_dir=str(tmp_path), camera_choice=choice, host="127.0.0.1", port=0,
        profile=None, allow_origin=[], seconds=None,
    )
    monkeypatch.setattr("retouch_console.commands.hw.unit_ports", lambda args: {})
    with pytest.raises(KeyboardInterrupt):
        console_command._serve(args, console_command.logging.getLogger("test"), None)
    assert asked["demo"] == (tmp_path, choice)
    assert asked["session"]["demo"] is False  # recorded (and filmed) here, not again unfilmed
    asked.clear()
    args.no_demo = True
    with pytest.raises(KeyboardInterrupt):
        console_command._serve(args, console_command.logging.getLogger("test"), None)
    assert "demo" not in asked


@pytest.mark.slow
def test_the_first_run_demonstration_has_camera_frames(tmp_path):
    from retouch_console.backend.tasks.demonstrator import DEMO_NAME

    config = load_robot()
    store = RecordingStore(tmp_path)
    assert demo.record_first_demo(store, config, CameraChoice()) == DEMO_NAME
    streams = camera_streams(store.path(DEMO_NAME))
    assert tuple(streams) == tuple(sorted(config.cameras.names))
    time = store.load(DEMO_NAME).time
    duration = time[-1] - time[0]
    for stream in streams.values():
        assert len(stream.time) >= int(duration * demo.DEMO_CAMERA_RATE) - 1, stream.name
        assert time[0] <= stream.time[0] and stream.time[-1] <= time[-1]
    scene = streams["scene"]
    first, middle = np.concatenate(list(scene.frames(np.array([0, len(scene.time) // 2]))))
    assert not np.array_equal(first, middle)  # the arm moved in between
    assert demo.record_first_demo(store, config, CameraChoice()) is None  # there already
