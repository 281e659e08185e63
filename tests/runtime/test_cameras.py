"""Cameras beside the loop: the loop asks for frames through a ring, the consumer draws them into
per-take files (late frames dropped and counted when paced), the renderer draws the robot's
configured cameras, frames go into the recording and out through the exports."""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading

import h5py
import numpy as np
import pytest
from waiting import wait_until

from retouch_console.backend.plants.sim_arm import SimArm
from retouch_console.backend.plants.sim_camera import CameraRenderer, add_cameras
from retouch_console.backend.runtime.cameras import (
    RUNNING,
    CameraFeed,
    FrameBoard,
    FrameConsumer,
    FrameRing,
    next_frame,
)
from retouch_console.backend.runtime.rig import desk_scene, home_pose
from retouch_console.backend.store import RecordingMeta, RecordingStore
from retouch_console.backend.store.camera_file import CameraFileWriter, attach_cameras
from retouch_console.backend.store.cameras import camera_streams
from retouch_console.backend.store.export_aloha import export_aloha
from retouch_console.errors import ConfigError
from retouch_console.robot import load_robot
from retouch_console.robot.cameras import load_cameras
from retouch_console.tools.synthetic import synthetic_recording


def test_schedule_takes_on_time_and_skips_what_passed():
    assert next_frame(0.5, 1.0, 1.0) == (False, 0, 1.0)
    assert next_frame(1.0, 1.0, 1.0) == (True, 0, 2.0)
    assert next_frame(3.5, 1.0, 1.0) == (True, 2, 4.0)  # 1 and 2 skipped, 3 taken late


class _Source:
    """A fake camera: its image's value is qpos[0]; ``gate`` (if set) holds each frame until
    released; ``fail_at``: the frame that raises."""

    names = ("front",)

    def __init__(self, gate: threading.Semaphore | None = None, fail_at: int | None = None) -> None:
        self.gate, self.fail_at, self.drawn, self.closed = gate, fail_at, 0, False
        self.started = threading.Event()

    def render(self, qpos):
        self.started.set()
        if self.gate is not None:
            self.gate.acquire()
        if self.drawn == self.fail_at:
            raise RuntimeError("the camera fell off")
        self.drawn += 1
        return {"front": np.full((4, 6, 3), int(qpos[0]) % 256, np.uint8)}

    def close(self):
        self.closed = True


class _Cameras:
    """A ring, its feed (the loop's side) and a consumer thread with a fake source."""

    def __init__(self, tmp_path, source: _Source, *, paced: bool, board: bool = False) -> None:
        from retouch_console.backend.store.camera_file import CameraFileWriter

        self.ring = FrameRing(mp.RawArray("d", FrameRing.size(1)), 1)
        self.errors = queue.Queue()
        self.path_of = lambda take: tmp_path / f"take-{take}.cameras.h5"
        self.board = FrameBoard(("front",), (4, 6, 3), create=True) if board else None
        self.stop = threading.Event()
        self.source = source
        self.consumer = FrameConsumer(
            self.ring,
            lambda: source,
            lambda path, names: CameraFileWriter(path, names, (4, 6, 3), 30.0),
            self.path_of,
            ("front",),
            self.board,
            self.errors,
            self.stop,
        )
        self.thread = threading.Thread(target=self.consumer.run)
        self.thread.start()
        self.feed = CameraFeed(self.ring, 30.0, paced, self.path_of, self.thread.is_alive, self.errors)

    def close(self):
        self.stop.set()
        self.thread.join()
        if self.board is not None:
            self.board.close()
            self.board.unlink()


def _run_take(cams: _Cameras, first_tick: int, ticks: int, period: float = 0.002):
    """A take of ``ticks`` loop ticks from loop tick ``first_tick``: the feed's calls as the engine
    makes them. qpos[0] counts the ticks, so every frame shows when it was asked for."""
    path = cams.feed.begin_take(first_tick * period, np.array([first_tick], float))
    failures = []
    for k in range(1, ticks + 1):
        tick = first_tick + k
        failure = cams.feed.tick(tick * period, k * period, np.array([tick], float))
        if failure:
            failures.append(failure)
    cams.feed.end_take()
    return path, failures


def test_frames_of_each_take_go_into_its_own_file(tmp_path):
    from retouch_console.backend.store.camera_file import wait_for_camera_file

    cams = _Cameras(tmp_path, _Source(), paced=False, board=True)
    try:
        wait_until(lambda: cams.ring.status == RUNNING, what="the consumer to start")
        for _ in range(100):  # idle ticks before the take: frames for the live view only
            cams.feed.tick(cams.feed.due, 0.0, np.array([0.0]))
        first, _ = _run_take(cams, 200, 500)  # 1 s at 500 Hz
        second, _ = _run_take(cams, 1000, 250)
        assert wait_for_camera_file(first) is None and wait_for_camera_file(second) is None
        with h5py.File(first, "r") as f:
            times, frames = f["cameras/front/time"][()], f["cameras/front/frames"][()]
            assert f["cameras/front"].attrs["dropped"] == 0
        # on the take's clock from its first tick, every 1/30 s (quantized to the 2 ms tick)
        assert times[0] == 0.0 and times[-1] <= 1.0 and len(times) == 31
        assert np.all(np.diff(times) > 0.0333 - 0.002) and np.all(np.diff(times) < 0.0333 + 0.002)
        np.testing.assert_array_equal(frames[:, 0, 0, 0], (200 + np.round(times / 0.002)) % 256)
        with h5py.File(second, "r") as f:
            assert f["cameras/front/time"].shape == (16,)
        shown = cams.board.read("front")
        assert shown is not None and shown[1].shape == (4, 6, 3)
    finally:
        cams.close()


def test_a_paced_loop_drops_frames_a_slow_camera_cannot_take(tmp_path):
    from retouch_console.backend.runtime.cameras import RING_SLOTS
    from retouch_console.backend.store.camera_file import wait_for_camera_file

    gate = threading.Semaphore(0)
    source = _Source(gate)
    cams = _Cameras(tmp_path, source, paced=True)
    try:
        wait_until(lambda: cams.ring.status == RUNNING, what="the consumer to start")
        path = cams.feed.begin_take(0.0, np.array([0.0]))
        source.started.wait(30.0)  # the first frame is being drawn, and stays so
        wait_until(lambda: cams.ring.header[1] == 1, what="the first request taken")
        for k in range(1, 1001):  # 2 s of ticks: 60 more frames due, the camera stuck on the first
            assert cams.feed.tick(k * 0.002, k * 0.002, np.array([float(k)])) is None
        asked = 61
        assert cams.ring.dropped == asked - 1 - RING_SLOTS  # the ring held RING_SLOTS, the rest dropped
        cams.feed.end_take()
        for _ in range(asked):
            gate.release()
        assert wait_for_camera_file(path) is None
        with h5py.File(path, "r") as f:
            assert f["cameras/front/time"].shape == (1 + RING_SLOTS,)
            assert f["cameras/front"].attrs["dropped"] == asked - 1 - RING_SLOTS
    finally:
        for _ in range(100):
            gate.release()
        cams.close()


def test_a_failing_camera_keeps_the_frames_so_far_and_says_why(tmp_path):
    from retouch_console.backend.store.camera_file import wait_for_camera_file

    cams = _Cameras(tmp_path, _Source(fail_at=10), paced=False)
    try:
        wait_until(lambda: cams.ring.status == RUNNING, what="the consumer to start")
        path, failures = _run_take(cams, 0, 500)
        assert wait_for_camera_file(path) is None
        with h5py.File(path, "r") as f:
            assert f["cameras/front/frames"].shape[0] == 10
        # the loop hears of it once, on one line, and later takes expect no cameras
        assert failures == ["cameras stopped: RuntimeError: the camera fell off"]
        assert cams.feed.begin_take(2.0, np.array([0.0])) is None and cams.source.closed
    finally:
        cams.close()


def test_outside_a_take_a_scene_at_rest_is_not_rendered_again(tmp_path):
    from retouch_console.backend.runtime.cameras import STILL

    cams = _Cameras(tmp_path, _Source(), paced=True)
    try:
        wait_until(lambda: cams.ring.status == RUNNING, what="the consumer to start")
        at_rest = np.array([5.0])
        for k in range(10):  # ten camera instants, idle, nothing moves (below STILL)
            cams.feed.tick(cams.feed.due, 0.0, at_rest + (k % 2) * STILL / 2)
        assert cams.ring.header[0] == 1  # written: the first instant only
        cams.feed.tick(cams.feed.due, 0.0, at_rest + 2 * STILL)  # it moved
        assert cams.ring.header[0] == 2
        # In a take every instant is asked for, moving or not: 0.198 s holds its first and 5 more.
        _run_take(cams, 1000, 99)
        assert cams.ring.header[0] == 2 + 1 + 5
    finally:
        cams.close()


def test_a_discarded_take_leaves_no_camera_file(tmp_path):
    cams = _Cameras(tmp_path, _Source(), paced=False)
    try:
        path = cams.feed.begin_take(0.0, np.array([0.0]))
        cams.feed.tick(0.04, 0.04, np.array([20.0]))
        cams.feed.end_take(discard=True)
        kept, _ = _run_take(cams, 100, 50)  # the next take: once its file is there, the first is done
        from retouch_console.backend.store.camera_file import wait_for_camera_file

        assert wait_for_camera_file(kept) is None
        assert not path.exists() and not list(tmp_path.glob("take-1*"))
    finally:
        cams.close()


def test_the_board_keeps_each_cameras_latest_frame():
    board = FrameBoard(("a", "b"), (2, 3, 3), create=True)
    reader = FrameBoard(("a", "b"), (2, 3, 3), name=board.name)
    try:
        assert reader.read("a") is None and not reader.failed
        board.write("a", 1.5, np.full((2, 3, 3), 7, np.uint8))
        board.write("a", 1.6, np.full((2, 3, 3), 9, np.uint8))
        t, image = reader.read("a")
        assert t == 1.6 and (image == 9).all() and reader.read("b") is None
        board.set_failed()
        assert reader.failed
    finally:
        reader.close()
        board.close()
        board.unlink()


@pytest.fixture(scope="module")
def scene():
    """The follower in its desk scene with the robot's cameras, and a renderer (skip without GL)."""
    config = load_robot()
    setup = load_cameras(config)
    spec = desk_scene(config)
    add_cameras(spec, setup, config)
    arm = SimArm(config, spec)
    arm.set_angles(home_pose(config))
    try:
        renderer = CameraRenderer(arm.model, setup)
    except ConfigError as exc:
        pytest.skip(str(exc))
    yield config, setup, arm, renderer
    renderer.close()


def test_the_configured_cameras_see_the_arm(scene):
    config, setup, arm, renderer = scene
    assert setup.names == ("scene", "wrist") and setup.rate == 30.0
    images = renderer.render(arm.data.qpos.copy())
    assert set(images) == {"scene", "wrist"}
    for image in images.values():
        assert image.shape == (setup.height, setup.width, 3) and image.dtype == np.uint8
        assert image.std() > 3  # a picture, not a blank
    moved = arm.data.qpos.copy()
    moved[arm.qpos_adr[0]] += 0.6  # turn the base: the wrist camera turns with it
    turned = renderer.render(moved)
    assert np.abs(turned["wrist"].astype(int) - images["wrist"]).mean() > 1
    assert np.abs(turned["scene"].astype(int) - images["scene"]).mean() > 0.1
    np.testing.assert_array_equal(renderer.render(arm.data.qpos.copy())["scene"], images["scene"])


def test_frames_into_the_recording_and_out_to_act(scene, tmp_path):
    config, setup, arm, renderer = scene
    store = RecordingStore(tmp_path / "data")
    meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral")
    name = store.save(synthetic_recording(500, seed=1, meta=meta), "with-cameras")  # 1 s
    side = tmp_path / "take.cameras.h5"
    writer = CameraFileWriter(side, setup.names, (setup.height, setup.width, 3), setup.rate)
    qpos = arm.data.qpos.copy()
    stamps = np.arange(-2, 40) / setup.rate  # two frames before the take, some after its end
    for k, t in enumerate(stamps[:8]):
        qpos[arm.qpos_adr[0]] = 0.05 * k
        writer.append(float(t), renderer.render(qpos))
    writer.close(dropped=3)
    assert attach_cameras(store.path(name), side, first_time=0.0) == 6
    store.load(name)  # still a valid recording
    streams = camera_streams(store.path(name))
    assert set(streams) == {"scene", "wrist"}
    np.testing.assert_allclose(streams["wrist"].time, stamps[2:8])
    with h5py.File(store.path(name), "r") as f:
        assert f["cameras/wrist"].attrs["dropped"] == 3 and f["cameras/wrist"].attrs["rate"] == 30.0
        assert f["cameras/wrist/frames"].chunks == (1, setup.height, setup.width, 3)
        first = f["cameras/scene/frames"][0]
    export_aloha(store, [name], tmp_path / "act", fps=50)
    with h5py.File(tmp_path / "act/episode_0.hdf5", "r") as f:
        images = f["/observations/images/scene"]
        assert images.shape == (50, setup.height, setup.width, 3)
        np.testing.assert_array_equal(images[0], first)
