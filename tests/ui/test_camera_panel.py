"""The *Cameras* tab: the selected recording's frame in effect at the timeline's instant, read one
at a time from the file; the follower's live frames from the runtime's door while a motion runs
(a fake door here: the door's two camera methods may be missing); one line when there is nothing."""

from __future__ import annotations

import numpy as np
import pytest
import viser

from retouch_console.backend.runtime.commands import Mode
from retouch_console.errors import RetouchError
from retouch_console.ui import camera_panel
from retouch_console.ui.camera_panel import NO_CAMERAS, CameraPanel, fit, frame_at
from retouch_console.ui.host import Outcome
from tests.ui.conftest import (
    CAMERAS,
    FRAME_SHAPE,
    add_cameras,
    frame_colour,
    free_port,
    held,
    record_take,
    running_console,
    settle,
    wait_for,
)


def flat(camera: int, k: int) -> np.ndarray:
    return np.full(FRAME_SHAPE, frame_colour(camera, k), np.uint8)


def test_the_frame_in_effect_is_the_last_at_or_before():
    stamps = np.array([0.1, 0.2, 0.3])
    # before the first frame: none (a frame from after an instant never shows it)
    assert [frame_at(stamps, t) for t in (0.0, 0.1, 0.15, 0.2, 0.299, 0.3, 9.0)] == [None, 0, 0, 1, 1, 2, 2]


def test_wide_frames_are_subsampled_to_the_panel():
    image = np.arange(480 * 640 * 3, dtype=np.uint32).astype(np.uint8).reshape(480, 640, 3)
    small = fit(image, 400)
    assert small.shape == (240, 320, 3) and np.array_equal(small, image[::2, ::2])
    assert fit(image[:, :400], 400).shape == (480, 400, 3)  # narrow enough: as it is


# Before the tests of the module's console: that one's loop, unpaced, keeps a core busy even
# while idle, and this take's paced loop and camera process need both.
@pytest.mark.slow
def test_a_take_with_the_runtimes_cameras_shows_them_live_then_recorded(tmp_path):
    """The real door: the wrist camera drawn by the runtime's camera process (skipped where it
    cannot draw), live during a Record take, then in the saved take, by index."""
    from retouch_console.backend.runtime.cameras import CameraChoice
    from retouch_console.backend.store.cameras import camera_streams

    with running_console(tmp_path, paced=True, cameras=CameraChoice(("wrist",))) as app:
        if not app.runtime.camera_names():
            pytest.skip(app.runtime.state().message or "cameras off")
        panel = app.cameras
        settle(app)
        assert app.home().ok
        wait_for(app, lambda s: s.mode == Mode.IDLE, what="home")
        assert app.record().ok
        position, wxyz = app.scene.handle.position.copy(), app.scene.handle.wxyz.copy()
        assert app.move_hand(position + np.array([0.02, 0.0, -0.02]), wxyz).ok
        state = wait_for(app, lambda s: s.phase == "run", what="the take to start")
        began = state.time - state.mode_time  # the take's first tick on the loop's clock [s]

        def drawn_in_the_take(s) -> bool:  # a frame of the take itself, not one drawn before it
            if not app.runtime.camera_names():
                return True  # they failed: skipped below
            return panel.live_shown is not None and panel.live_shown[1] >= began

        wait_for(app, drawn_in_the_take, timeout=240.0, what="a live frame of the take in the panel")
        if not app.runtime.camera_names():  # the camera process failed: the message says why
            pytest.skip(app.runtime.state().message or "cameras off")
        assert panel.camera == "wrist" and panel.live.visible
        assert panel.live.image.shape == (240, 320, 3) and panel.live.image.dtype == np.uint8
        assert app.save().ok
        name = app.loaded.name
        streams = camera_streams(app.store.path(name))
        assert "wrist" in streams, app.runtime.state().message
        stamps = streams["wrist"].time
        start = app.loaded.time[0]
        k = len(stamps) // 2
        assert app.scrub(stamps[k] - start).ok
        app.frame()
        assert not panel.live.visible and panel.shown == camera_panel.Shown("wrist", k, float(stamps[k]))
        assert panel.summary.content.startswith(f"**wrist** frame {k + 1} / {len(stamps)}")


@pytest.fixture(scope="module")
def filmed(console, tmp_path_factory) -> tuple[str, np.ndarray]:
    """A take given two cameras at 30 Hz, long enough that its replay shows many frames:
    (name, the frames' time stamps [s])."""
    name = record_take(console, seconds=4.0)
    stamps = add_cameras(console.store, name, tmp_path_factory.mktemp("camera-side"))
    assert console.refresh_recordings().ok
    return name, stamps


def test_select_and_scrub_show_the_frame_in_effect_by_index(console, filmed):
    settle(console)
    name, stamps = filmed
    assert console.select(name).ok
    panel = console.cameras
    start = console.loaded.time[0]
    # the timeline's 0 is before the first frame (4 ms in): no frame of a later instant shows it
    assert panel.camera == CAMERAS[0] and panel.shown is None and not panel.recorded.visible
    instants = [stamps[7] - start, stamps[7] - start - 1e-6, 0.5 * (stamps[12] + stamps[13]) - start]
    instants += [stamps[0] - start, console.loaded.duration]
    for t in instants:
        assert console.scrub(t).ok
        console.frame()
        k = held(stamps, start + console.scrub_time)
        assert panel.shown.index == k, (t, panel.shown)
        assert np.array_equal(panel.recorded.image, flat(0, k))
        assert f"frame {k + 1} / {len(stamps)}" in panel.summary.content
    assert [held(stamps, start + t) for t in instants[:3]] == [7, 6, 12]  # both sides of a frame


def test_frames_are_sent_only_when_the_instant_shows_another(console, filmed):
    settle(console)
    name, stamps = filmed
    assert console.select(name).ok
    start = console.loaded.time[0]
    assert console.scrub(stamps[3] - start + 0.001).ok
    console.frame()
    sent = console.cameras.sent
    assert console.scrub(stamps[3] - start + 0.02).ok  # the same frame is in effect
    console.frame()
    console.frame()
    assert console.cameras.sent == sent
    assert console.scrub(stamps[4] - start).ok
    console.frame()
    assert console.cameras.sent == sent + 1 and console.cameras.shown.index == 4


def test_the_camera_selector_switches_and_refuses_other_names(console, filmed):
    settle(console)
    name, stamps = filmed
    assert console.select(name).ok
    panel = console.cameras
    assert panel.dropdown.visible and tuple(panel.dropdown.options) == CAMERAS
    start = console.loaded.time[0]
    assert console.scrub(stamps[5] - start).ok
    console.frame()
    assert panel.choose("wrist").ok
    assert panel.shown.camera == "wrist" and panel.shown.index == 5
    assert np.array_equal(panel.recorded.image, flat(1, 5))
    outcome = panel.choose("../../etc/passwd", client=0)
    assert not outcome.ok and "not one of the console's choices" in outcome.message
    assert panel.camera == "wrist" and panel.dropdown.value == "wrist"
    assert panel.choose("scene").ok


def test_during_play_the_image_follows_the_replayed_instant(console, filmed):
    settle(console)
    name, stamps = filmed
    assert console.select(name).ok
    start = console.loaded.time[0]
    assert console.play().ok
    shown = set()

    def follows(state) -> bool:
        if state.mode == Mode.PLAY and console.cameras.shown is not None:
            # the frame in effect at the instant the cursor shows, in the same console frame
            assert console.cameras.shown.index == held(stamps, start + console.plots.cursor)
            shown.add(console.cameras.shown.index)
        return len(shown) >= 3 or state.mode == Mode.IDLE

    wait_for(console, lambda s: s.mode == Mode.PLAY, what="play")
    wait_for(console, follows, what="three frames of the replay")
    assert len(shown) >= 3, f"the replay showed frames {sorted(shown)}"
    settle(console)


def test_a_recording_without_cameras_says_so_in_one_line(console, take):
    settle(console)
    errors = sum(level == "error" for level, _ in console.events.items)
    assert console.select(take).ok
    console.frame()
    panel = console.cameras
    assert panel.summary.content == f"'{take}' has {NO_CAMERAS}"
    assert not panel.recorded.visible and not panel.live.visible and not panel.dropdown.visible
    assert sum(level == "error" for level, _ in console.events.items) == errors


def test_a_frame_that_cannot_be_read_is_one_line_and_the_console_goes_on(console, filmed, tmp_path):
    settle(console)
    name, stamps = filmed
    copy = console.store.save(console.store.load(name), f"{name}-gone")
    add_cameras(console.store, copy, tmp_path)
    assert console.refresh_recordings().ok
    assert console.select(copy).ok
    console.store.path(copy).write_bytes(b"not an hdf5 file any more")
    assert console.scrub(stamps[9] - console.loaded.time[0]).ok
    console.frame()
    panel = console.cameras
    assert "cannot be read" in panel.summary.content and "\n" not in panel.summary.content
    assert not panel.recorded.visible and panel.shown is None
    console.frame()
    assert console.runtime.running and console.state.mode == Mode.IDLE


class FakeDoor:
    """The door's two camera methods, fed by the test: newest frame per camera."""

    def __init__(self, names: tuple[str, ...]) -> None:
        self.names = names
        self.frames: dict[str, tuple[float, np.ndarray]] = {}

    def camera_names(self) -> tuple[str, ...]:
        return self.names

    def latest_camera_frame(self, name: str):
        return self.frames.get(name)


def test_while_a_motion_runs_the_followers_live_frame_is_shown(console, take, monkeypatch):
    settle(console)
    door = FakeDoor(("scene", "wrist"))
    monkeypatch.setattr(console.runtime, "camera_names", door.camera_names, raising=False)
    monkeypatch.setattr(console.runtime, "latest_camera_frame", door.latest_camera_frame, raising=False)
    assert console.select(take).ok  # no recorded cameras: the live ones are the choice
    panel = console.cameras
    console.frame()
    assert not panel.live.visible  # idle: no live view
    assert console.play().ok
    wait_for(console, lambda s: s.mode == Mode.PLAY and panel.live_names == door.names, what="live names")
    assert "live: no frame of 'scene' yet" in panel.summary.content
    door.frames["scene"] = (1.25, flat(0, 3))
    wait_for(console, lambda s: panel.live_shown == ("scene", 1.25), what="the live frame")
    assert panel.live.visible and np.array_equal(panel.live.image, flat(0, 3))
    # its age, on the loop's clock: the console's state is past 1.25 s by now
    line = panel.summary.content.splitlines()[-1]
    assert "live" in line and "scene" in line and " s old" in line
    assert panel.choose("wrist").ok
    door.frames["wrist"] = (1.5, flat(1, 4))
    wait_for(console, lambda s: panel.live_shown == ("wrist", 1.5), what="the wrist's frame")
    assert np.array_equal(panel.live.image, flat(1, 4))
    assert console.stop().ok
    console.frame()
    assert not panel.live.visible and "live" not in panel.summary.content


class FakeHost:
    """The console as the panel sees it (:class:`ConsoleHost`), with nothing selected."""

    loaded = None
    store = None

    def act(self, action, client, fn, *, anyone=False) -> Outcome:
        try:
            return Outcome(True, fn())
        except RetouchError as exc:
            return Outcome(False, str(exc))


class NoMethods:
    """A door from before the camera methods: neither is there."""


class Failing(FakeDoor):
    def camera_names(self):
        raise RuntimeError("the camera process is gone")


@pytest.fixture(scope="module")
def server():
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield server
    server.stop()


@pytest.mark.parametrize(
    "door",
    [NoMethods(), FakeDoor(()), Failing(("scene",))],
    ids=["no methods", "no cameras", "raises"],
)
def test_a_door_without_live_cameras_says_no_cameras(server, door):
    panel = CameraPanel(server.gui, FakeHost(), door)
    panel.update(1.0, running=True)
    assert panel.summary.content == f"no recording selected  \nlive: {NO_CAMERAS}"
    assert not panel.live.visible and not panel.recorded.visible and panel.sent == 0
    panel.update(1.0, running=False)
    assert panel.summary.content == "no recording selected"


@pytest.mark.parametrize(
    "given",
    [None, (0.5, np.zeros((4, 4), np.uint8)), (0.5, np.zeros((4, 4, 3), np.float32)), "junk"],
    ids=["none", "grey", "float", "junk"],
)
def test_a_live_frame_that_is_no_rgb_image_is_not_shown(server, given):
    door = FakeDoor(("scene",))
    door.latest_camera_frame = lambda name: given
    panel = CameraPanel(server.gui, FakeHost(), door)
    panel.update(1.0, running=True)
    assert not panel.live.visible and panel.sent == 0
    assert panel.summary.content.endswith("live: no frame of 'scene' yet")


def test_the_live_names_reach_the_selector(server):
    door = FakeDoor(("scene", "wrist"))
    door.frames["wrist"] = (2.0, flat(1, 0))
    panel = CameraPanel(server.gui, FakeHost(), door)
    panel.update(0.0, running=True)
    assert tuple(panel.dropdown.options) == ("scene", "wrist") and panel.dropdown.visible
    assert panel.choose("wrist").ok and panel.live_shown == ("wrist", 2.0)
    assert camera_panel.live_frame(door, "scene") is None
