"""A take's camera frames against its camera's rate: too few (a camera process that could not keep
up) is said once in the take's line and log and by ``inspect``'s camera lines; the frame of an
instant is never one from after it."""

from __future__ import annotations

import logging

import numpy as np
import pytest

from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.camera_file import CameraFileWriter, put_take_cameras
from retouch_console.backend.store.cameras import MIN_FRAME_SHARE, camera_lines, camera_streams, frame_share
from retouch_console.tools.synthetic import synthetic_recording

RATE = 30.0  # Hz
SHAPE = (6, 8, 3)


def _take(tmp_path, seconds: float, frame_times) -> tuple[RecordingStore, str, object]:
    """A saved recording of ``seconds`` and a finished camera file with frames at ``frame_times``."""
    store = RecordingStore(tmp_path / "data")
    name = store.save(synthetic_recording(int(round(seconds * 500)) + 1, seed=3), "take")
    writer = CameraFileWriter(tmp_path / "take.cameras.h5", ("scene",), SHAPE, RATE)
    for k, t in enumerate(frame_times):
        writer.append(float(t), {"scene": np.full(SHAPE, k % 256, np.uint8)})
    writer.close(dropped=716)
    return store, name, tmp_path / "take.cameras.h5"


def test_sparse_frames_are_warned_once_in_the_take_line_the_log_and_inspect(tmp_path, caplog):
    # what the issue saw: 4 frames in a 24 s take
    store, name, cameras = _take(tmp_path, 24.0, [0.0, 6.0, 12.0, 18.0])
    with caplog.at_level(logging.WARNING, logger="retouch_console.backend.store.camera_file"):
        copied, line = put_take_cameras(store.path(name), cameras, timeout=0.0)
    assert copied == 4
    assert line.count("warning:") == 1, line
    assert "camera 'scene' has 4 frames in 24.00 s" in line and "1% of its 30 Hz" in line
    assert "716 dropped as too slow" in line
    assert [r.levelno for r in caplog.records] == [logging.WARNING]
    (inspect,) = camera_lines(store.path(name), store.load(name).duration)
    assert "scene: 4 frames" in inspect and "warning: camera 'scene' has 4 frames" in inspect
    assert inspect in store.inspect(name)  # what `retouch-console inspect` prints


def test_frames_at_the_cameras_rate_are_not_warned(tmp_path, caplog):
    store, name, cameras = _take(tmp_path, 2.0, np.arange(61) / RATE)
    with caplog.at_level(logging.WARNING):
        copied, line = put_take_cameras(store.path(name), cameras, timeout=0.0)
    assert copied == 61 and "warning" not in line and not caplog.records
    (inspect,) = camera_lines(store.path(name), store.load(name).duration)
    assert "warning" not in inspect and "61 frames" in inspect and "of 30 Hz" in inspect


def test_the_share_threshold(tmp_path):
    assert frame_share(61, 2.0, RATE) == pytest.approx(1.0)
    assert frame_share(0, 0.0, RATE) == 1.0  # nothing asked for
    just = int(np.ceil(MIN_FRAME_SHARE * 61))
    store, name, cameras = _take(tmp_path, 2.0, np.arange(just) / RATE)
    assert "warning" not in put_take_cameras(store.path(name), cameras, timeout=0.0)[1]


def test_the_frame_of_an_instant_is_never_one_from_after_it(tmp_path):
    store, name, cameras = _take(tmp_path, 2.0, [0.1, 0.2, 0.3])
    put_take_cameras(store.path(name), cameras, timeout=0.0)
    stream = camera_streams(store.path(name))["scene"]
    assert stream.rate == RATE and stream.dropped == 716
    assert stream.frame_at(0.0) is None  # before the first frame: none (not the frame of 0.1 s)
    assert stream.frame_at(0.1) == 0
    assert stream.frame_at(0.2999) == 1
    assert stream.frame_at(0.3) == 2 and stream.frame_at(5.0) == 2
