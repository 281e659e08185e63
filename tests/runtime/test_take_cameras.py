"""Takes record cameras: headless record / copy / segment ReTouch with ``--cameras``, USB cameras
(a video file as the device), a camera that fails, the refusals, and the console's runtime
(its door's latest frames). The takes are short; the camera process draws with MuJoCo's
offscreen renderer (EGL without a display), so a machine without OpenGL skips them."""

from __future__ import annotations

import numpy as np
import pytest
from waiting import wait_until

from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.cameras import camera_streams
from retouch_console.cli import main

RATE = 30.0  # [cameras].rate of robot.toml


def _run(capsys, *argv) -> tuple[int, str, str]:
    status = main([*argv, "--no-progress"])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def _saved(out: str) -> str:
    return out.split("saved '")[1].split("'")[0]


def _skip_without_rendering(out: str) -> None:
    if "cameras off:" in out:
        pytest.skip(out.split("cameras off:")[1].splitlines()[0].strip())


def _check_stream(stream, duration: float, *, spacing: float = 1.0 / RATE) -> None:
    """Time stamps strictly increasing, within the take, at the camera rate (ticks of 2 ms)."""
    t = stream.time
    assert (np.diff(t) > 0).all() and t[0] >= 0.0 and t[-1] <= duration + 1e-9
    assert np.all(np.abs(np.diff(t) - spacing) <= 0.0021)
    assert len(t) == pytest.approx(duration / spacing, abs=2)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A 2 s headless take with every camera, and what the command printed."""
    import contextlib
    import io

    folder = tmp_path_factory.mktemp("take-cameras")
    out = io.StringIO()  # capsys is per test; the module's take is shared
    with contextlib.redirect_stdout(out):
        status = main(["record", "--seconds", "2", "--cameras", "--data-dir", str(folder), "--no-progress"])
    return RecordingStore(folder), status, out.getvalue()


@pytest.mark.slow
def test_a_headless_take_records_every_camera_at_its_rate(recorded):
    store, status, out = recorded
    _skip_without_rendering(out)
    assert status == 0, out
    name = _saved(out)
    assert "cameras: 60 frames of scene, wrist" in out
    rec = store.load(name)
    streams = camera_streams(store.path(name))
    assert set(streams) == {"scene", "wrist"}
    for stream in streams.values():
        assert stream.shape == (240, 320, 3)
        _check_stream(stream, rec.time[-1])
    assert streams["scene"].time[0] == 0.0  # the take's first tick
    frames = np.concatenate(list(streams["wrist"].frames(np.array([0, 59]))))
    assert frames.std() > 3 and np.abs(frames[0].astype(int) - frames[1]).mean() > 1  # the hand moved
    assert not list(store.journal_dir.glob("*.cameras.h5*"))  # the side file went into the recording


@pytest.mark.slow
def test_copy_and_a_segment_edit_record_the_cameras_chosen(recorded, capsys):
    store, status, out = recorded
    _skip_without_rendering(out)
    parent = _saved(out)
    common = ["--data-dir", str(store.root)]
    status, out, err = _run(capsys, "copy", parent, "--cameras", "wrist", *common)
    assert status == 0, out + err
    copy = _saved(out)
    streams = camera_streams(store.path(copy))
    assert set(streams) == {"wrist"}
    _check_stream(streams["wrist"], store.load(copy).time[-1])

    # a segment at half speed: its frames, on the parent's clock, are twice as dense inside
    status, out, err = _run(
        capsys,
        "retouch",
        parent,
        "--segment",
        "0.8-1.2",
        "--edit-speed",
        "0.5",
        "--alpha",
        "0.5",
        "--blend",
        "0.2",
        "--pre-roll",
        "0.5",
        "--post-roll",
        "0.5",
        "--cameras",
        "wrist",
        *common,
    )
    assert status == 0, out + err
    child = store.load(_saved(out))
    stream = camera_streams(store.path(_saved(out)))["wrist"]
    edited = child.time[child.edited]
    inside = (stream.time >= edited[0]) & (stream.time <= edited[-1])
    assert (np.diff(stream.time) > 0).all() and inside.sum() > 0
    assert np.median(np.diff(stream.time[inside])) == pytest.approx(0.5 / RATE, abs=0.002)
    parent_times = camera_streams(store.path(parent))["wrist"].time
    np.testing.assert_array_equal(
        stream.time[~inside], parent_times[(parent_times < edited[0]) | (parent_times > edited[-1])]
    )


def test_without_the_flag_a_take_has_no_cameras(tmp_path, capsys):
    status, out, _ = _run(
        capsys, "record", "--seconds", "1.0", "--script", "reach", "--data-dir", str(tmp_path)
    )
    assert status == 0 and "cameras" not in out
    store = RecordingStore(tmp_path)
    assert camera_streams(store.path(_saved(out))) == {}


@pytest.mark.parametrize(
    ("flags", "message"),
    [
        (["--cameras", "scene,nope"], "error: no camera nope; the cameras are scene, wrist"),
        (["--camera", "usb"], "error: --camera usb: must be NAME=DEVICE"),
        (
            ["--camera", "usb=/no/such/video.avi"],
            "error: camera 'usb': cannot open device /no/such/video.avi",
        ),
    ],
)
def test_bad_cameras_are_refused_before_any_work(tmp_path, capsys, flags, message):
    pytest.importorskip("cv2")
    folder = tmp_path / "data"
    status, out, err = _run(capsys, "record", "--seconds", "1", *flags, "--data-dir", str(folder))
    assert status == 2 and err.startswith(message) and len(err.strip().splitlines()) == 1
    assert out == "" and not folder.exists()


def test_camera_flags_of_the_console():
    import argparse

    from retouch_console.backend.runtime.cameras import CameraChoice
    from retouch_console.commands.headless import add_camera_arguments, camera_choice
    from retouch_console.robot import load_robot

    parser = argparse.ArgumentParser()
    add_camera_arguments(parser, default_on=True)
    config = load_robot()

    def choice(*argv, real_follower=False):
        return camera_choice(parser.parse_args(argv), config, default_on=True, real_follower=real_follower)

    assert choice() == CameraChoice(None, ())  # every simulated camera, by default
    assert choice("--no-cameras") is None
    assert choice("--cameras", "wrist") == CameraChoice(("wrist",), ())
    assert choice(real_follower=True) == CameraChoice((), ())  # a real follower has no simulated scene


def _video(path, frames: int, size=(64, 48)) -> None:
    """A short MJPG video whose frame k is one grey level, 4·k."""
    cv2 = pytest.importorskip("cv2")
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), RATE, size)
    assert writer.isOpened()
    for k in range(frames):
        writer.write(np.full((size[1], size[0], 3), 4 * k, np.uint8))
    writer.release()


def _record_with_video(capsys, tmp_path, video):
    """A 1.5 s headless record with the video file ``video`` as the USB camera "usb":
    (its store, the saved recording's name, what the command printed)."""
    status, out, err = _run(
        capsys,
        "record",
        "--seconds",
        "1.5",
        "--script",
        "reach",
        "--camera",
        f"usb={video}",
        "--data-dir",
        str(tmp_path / "data"),
    )
    assert status == 0, out + err
    return RecordingStore(tmp_path / "data"), _saved(out), out


@pytest.mark.slow
def test_a_video_file_plays_as_a_usb_camera(tmp_path, capsys):
    video = tmp_path / "usb.avi"
    _video(video, 60)
    store, name, out = _record_with_video(capsys, tmp_path, video)
    streams = camera_streams(store.path(name))
    assert set(streams) == {"usb"}  # USB cameras only: no simulated camera asked for
    stream = streams["usb"]
    assert stream.shape == (240, 320, 3)  # resized to [cameras]' size
    _check_stream(stream, store.load(name).time[-1])
    grey = np.concatenate(list(stream.frames(np.arange(len(stream.time))))).mean(axis=(1, 2, 3))
    # one frame of the video per frame of the take, in order (MJPG's rounding aside)
    np.testing.assert_allclose(grey, 4 * np.arange(len(grey)), atol=2.0)


@pytest.mark.slow
def test_a_camera_that_fails_loses_its_frames_not_the_take(tmp_path, capsys):
    video = tmp_path / "short.avi"
    _video(video, 10)  # a third of a second: the device ends inside the take
    store, name, out = _record_with_video(capsys, tmp_path, video)
    assert store.load(name).duration == pytest.approx(1.5)  # the whole take
    assert "cameras stopped: ConfigError: camera 'usb':" in out and "gave no frame" in out
    assert camera_streams(store.path(name))["usb"].time.shape == (10,)  # the frames so far


@pytest.mark.slow
def test_the_consoles_runtime_records_cameras_and_shows_the_latest_frame(tmp_path):
    from retouch_console.backend.runtime import Runtime, RuntimeOptions, SetHandTarget, SetMode, Stop
    from retouch_console.backend.runtime.cameras import CameraChoice
    from retouch_console.backend.runtime.commands import Mode

    options = RuntimeOptions(
        data_root=str(tmp_path), paced=True, overrun_watchdog=False, cameras=CameraChoice(("wrist",))
    )
    runtime = Runtime(options)
    runtime.start(timeout=120.0)
    try:
        assert runtime.camera_names() == ("wrist",)
        latest = wait_until(
            lambda: runtime.latest_camera_frame("wrist") or not runtime.camera_names(),
            timeout=240.0,
            what="a live frame",
        )
        if not runtime.camera_names():  # they failed (no OpenGL here): the message says why
            pytest.skip(runtime.state().message or "cameras off")
        t, image = latest
        assert image.shape == (240, 320, 3) and image.dtype == np.uint8 and 0 <= t <= runtime.state().time
        assert runtime.latest_camera_frame("scene") is None  # not running
        runtime.send(SetMode(Mode.RECORD), timeout=15.0)
        hand = runtime.state().hands["leader"]
        runtime.send(SetHandTarget("leader", hand + np.array([0.0, 0.01, 0.0])), timeout=15.0)
        wait_until(lambda: runtime.state().mode_time > 1.0, what="a second of take")
        runtime.send(Stop(), timeout=15.0)
        said = wait_until(
            lambda: "cameras" in (runtime.state().message or "") and runtime.state().message,
            timeout=240.0,
            what="the take saved with its cameras",
        )
        name = runtime.state().last_saved
    finally:
        runtime.stop()
    assert runtime.camera_names() == ()
    assert "frames of wrist" in said, said
    store = RecordingStore(tmp_path)
    stream = camera_streams(store.path(name))["wrist"]
    assert (np.diff(stream.time) > 0).all() and stream.time[-1] <= store.load(name).time[-1]


def test_without_opencv_a_usb_camera_names_the_extra(tmp_path, capsys, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "cv2", None)  # as if not installed: its import fails
    status, out, err = _run(capsys, "record", "--camera", "usb=0", "--data-dir", str(tmp_path / "data"))
    assert status == 2 and out == ""
    assert err.strip() == "error: --camera needs OpenCV: pip install 'retouch-console[cameras]'"
