"""Cameras beside the loop: the schedule drops late frames (counted), the renderer draws the
robot's configured cameras, frames go into the recording and out through the exports."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from retouch_console.backend.plants.sim_arm import SimArm
from retouch_console.backend.plants.sim_camera import CameraRenderer, add_cameras
from retouch_console.backend.runtime.cameras import CameraRecorder, next_frame
from retouch_console.backend.runtime.rig import desk_scene, home_pose
from retouch_console.backend.store import RecordingMeta, RecordingStore
from retouch_console.backend.store.camera_file import CameraFileWriter, attach_cameras
from retouch_console.backend.store.cameras import camera_streams
from retouch_console.backend.store.export_aloha import export_aloha
from retouch_console.errors import ConfigError
from retouch_console.robot import load_robot
from retouch_console.robot.cameras import load_cameras
from retouch_console.tools.synthetic import synthetic_recording


def test_schedule_takes_on_time_and_drops_what_passed():
    assert next_frame(0.5, 1.0, 1.0) == (False, 0, 1.0)
    assert next_frame(1.0, 1.0, 1.0) == (True, 0, 2.0)
    assert next_frame(3.5, 1.0, 1.0) == (True, 2, 4.0)  # 1 and 2 dropped, 3 taken late


class _SimulatedTime:
    """A wall clock that only moves when told: renders cost ``cost`` s, waits pass at once."""

    def __init__(self, cost: float) -> None:
        self.now, self.cost = 0.0, cost

    def clock(self) -> float:
        return self.now

    def wait(self, seconds: float) -> bool:
        self.now += max(seconds, 0.0)
        return False


class _CostlyRenderer:
    def __init__(self, time: _SimulatedTime) -> None:
        self.time, self.closed = time, False

    def render(self, qpos):
        self.time.now += self.time.cost
        return {"front": np.full((4, 4, 3), int(qpos[0]), np.uint8)}

    def close(self):
        self.closed = True


@pytest.mark.parametrize(("cost_periods", "dropped"), [(0.4, 0), (2.5, 13)])
def test_a_slow_renderer_drops_frames_not_ticks(cost_periods, dropped):
    rate = 30.0
    time = _SimulatedTime(cost_periods / rate)
    renderer = _CostlyRenderer(time)
    taken = []
    recorder = None

    def sink(t, images):
        taken.append((t, int(images["front"][0, 0, 0])))
        if len(taken) == 10:
            recorder.stop()

    def snapshot():
        return time.now, np.array([len(taken)])

    recorder = CameraRecorder(lambda: renderer, snapshot, sink, rate, clock=time.clock, wait=time.wait)
    recorder.run()
    assert recorder.frames == 10 and recorder.dropped == dropped and recorder.error is None
    assert [v for _, v in taken] == list(range(10)) and renderer.closed
    stamps = np.array([t for t, _ in taken])
    assert (np.diff(stamps) > 0).all()
    # every frame instant up to the last one was either taken or counted as dropped
    assert recorder.frames + recorder.dropped == int(np.floor(stamps[-1] * rate + 1e-9)) + 1
    if dropped == 0:
        np.testing.assert_allclose(stamps, np.arange(10) / rate)  # on the camera's beat


def test_a_failing_renderer_is_one_line():
    def broken():
        raise ConfigError("cannot render cameras (no OpenGL)")

    recorder = CameraRecorder(broken, lambda: (0.0, np.zeros(1)), lambda t, i: None, 30.0)
    recorder.run()
    assert recorder.error == "cameras off: cannot render cameras (no OpenGL)" and recorder.frames == 0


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


def test_a_paused_loop_gives_no_repeated_frames():
    time = _SimulatedTime(0.1 / 30)
    renderer = _CostlyRenderer(time)
    taken = []
    recorder = None

    def sink(t, images):
        taken.append(t)
        if len(taken) == 3:
            recorder.stop()

    clock_at = iter([0.0] * 5 + [1.0] * 5 + [2.0] * 1000)  # the loop's time: two pauses
    recorder = CameraRecorder(
        lambda: renderer, lambda: (next(clock_at), np.zeros(1)), sink, 30.0, clock=time.clock, wait=time.wait
    )
    recorder.run()
    assert taken == [0.0, 1.0, 2.0]


def test_camera_process_renders_beside_the_loop(scene, tmp_path):
    import time as wall

    from retouch_console.backend.runtime.camera_process import CameraProcess

    config, setup, arm, _ = scene
    path = tmp_path / "take.cameras.h5"
    cameras = CameraProcess(arm.model, setup, path)
    qpos = arm.data.qpos.copy()
    t = 0.0
    cameras.start(t, qpos)
    published = [t]
    deadline = wall.monotonic() + 240  # a loaded machine may take long to start a process
    while cameras.frames_written < 3 and wall.monotonic() < deadline:
        t += 0.002
        qpos[arm.qpos_adr[0]] = t
        cameras.publish(t, qpos)
        published.append(t)
        wall.sleep(0.002)
    frames, dropped, error = cameras.stop()
    assert error is None and frames >= 3 and dropped >= 0
    with h5py.File(path, "r") as f:
        for name in setup.names:
            times = f[f"cameras/{name}/time"][()]
            assert f[f"cameras/{name}/frames"].shape == (frames, setup.height, setup.width, 3)
            assert (np.diff(times) > 0).all() and set(times) <= set(published)
            assert f[f"cameras/{name}"].attrs["dropped"] == dropped
