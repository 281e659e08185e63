"""Shared fixtures of the console's tests: one console on the simulation, as fast as possible.

The console's Python side is driven through :class:`ConsoleApp`'s action methods (the same
ones the page's widgets call), with the runtime unpaced so a take lasts a fraction of a second.
"""

from __future__ import annotations

import socket
import time
from contextlib import contextmanager

import numpy as np
import pytest

from retouch_console.backend.runtime import Runtime, RuntimeOptions
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.camera_file import CameraFileWriter, attach_cameras
from retouch_console.robot import load_robot
from retouch_console.ui.access import open_server
from retouch_console.ui.app import ConsoleApp
from retouch_console.ui.session import TASK_SCENE
from tests.ui.chromium import CHROMIUM


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def profile_for(config) -> str | None:
    """The configured nominal-model profile, or the paper's while the simulated one is not made yet."""
    return None if config.profile_path().exists() else "paper"


def wait_for(app: ConsoleApp, predicate, timeout: float = 60.0, what: str = "condition"):
    """Run console frames until ``predicate(state)`` holds; fail after ``timeout`` s (a hang guard)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        app.frame()
        if predicate(app.state):
            return app.state
        time.sleep(0.005)
    raise AssertionError(f"timed out waiting for {what}: mode {app.state.mode}, safety {app.state.safety}")


def settle(app: ConsoleApp, timeout: float = 60.0) -> None:
    """Back to idle with safety ok, whatever the previous test left."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        app.frame()
        state = app.state
        if state.mode == Mode.IDLE and state.safety.state == "ok":
            return
        if state.safety.state == "off":
            app.reset_safety()
        elif state.safety.state == "ok" and state.mode != Mode.IDLE:
            app.stop()
        time.sleep(0.01)
    raise AssertionError(f"could not settle: mode {app.state.mode}, safety {app.state.safety}")


def record_take(app: ConsoleApp, seconds: float = 1.0, push=(0.03, 0.0, -0.02)) -> str:
    """Record a bilateral take by dragging the leader's handle; returns the saved name."""
    settle(app)
    outcome = app.home()
    assert outcome.ok, outcome.message
    wait_for(app, lambda s: s.mode == Mode.IDLE, what="home")
    outcome = app.record()
    assert outcome.ok, outcome.message
    start = app.state.mode_time
    position, wxyz = app.scene.handle.position.copy(), app.scene.handle.wxyz.copy()
    assert app.move_hand(position + np.asarray(push), wxyz).ok
    # A hang guard, not a timing margin: an unpaced take on a loaded machine may run slower than real time.
    guard = max(60.0, 10.0 * seconds)
    wait_for(app, lambda s: s.mode_time - start >= seconds, timeout=guard, what="the take")
    outcome = app.save()
    assert outcome.ok, outcome.message
    return app.loaded.name


#: The cameras of the test recordings, and the size of their frames (H, W, 3).
CAMERAS = ("scene", "wrist")
FRAME_SHAPE = (120, 160, 3)


def frame_colour(camera: int, k: int) -> tuple[int, int, int]:
    """The flat colour of frame ``k`` of camera number ``camera`` in a test recording: every frame
    of every camera its own, so a frame on the page names its index."""
    return ((40 * k + 20) % 256, (255 - 7 * k) % 256, 60 + 120 * camera)


def held(stamps: np.ndarray, t: float) -> int:
    """The frame in effect at ``t`` [s], counted plainly: the last taken at or before it, else the first."""
    taken = [k for k, stamp in enumerate(stamps) if stamp <= t]
    return taken[-1] if taken else 0


def add_cameras(store: RecordingStore, name: str, side, rate: float = 30.0) -> np.ndarray:
    """Give saved recording ``name`` the streams of :data:`CAMERAS` at ``rate`` [Hz], as a take
    gets them (a side file, one gzip chunk per frame, then attached to the recording); ``side``
    is a folder for the side file. Returns the frames' time stamps [s] (one clock for both)."""
    time = store.load(name).time
    stamps = time[0] + 0.004 + np.arange(int((time[-1] - time[0]) * rate)) / rate
    path = side / f"{name}.cameras.h5"
    writer = CameraFileWriter(path, CAMERAS, FRAME_SHAPE, rate)
    for k, stamp in enumerate(stamps):
        images = {cam: np.full(FRAME_SHAPE, frame_colour(c, k), np.uint8) for c, cam in enumerate(CAMERAS)}
        writer.append(float(stamp), images)
    writer.close()
    attach_cameras(store.path(name), path)
    return stamps


@contextmanager
def running_console(root, *, paced: bool, cameras=None):
    """A console on its own runtime and viser server (no update thread: tests call ``frame``).

    The overrun watchdog is off: tests share a loaded machine and assert no timings. cameras:
    the runtime's ``CameraChoice`` (None: no cameras).
    """
    config = load_robot()
    store = RecordingStore(root)
    runtime = Runtime(
        RuntimeOptions(
            data_root=str(root),
            paced=paced,
            scene=TASK_SCENE,
            profile=profile_for(config),
            overrun_watchdog=False,
            cameras=cameras,
        )
    )
    runtime.start(timeout=60.0 if cameras is None else 120.0)  # the camera process starts too
    server = open_server("127.0.0.1", 0, None)
    try:
        app = ConsoleApp(runtime, store, server, config, scene=TASK_SCENE)
        yield app
        app.close()
    finally:
        server.stop()
        runtime.stop()


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    """The simulation as fast as possible (headless tests)."""
    with running_console(tmp_path_factory.mktemp("recordings"), paced=False) as app:
        yield app


@pytest.fixture(scope="module")
def take(console) -> str:
    """A bilateral take recorded through the console."""
    return record_take(console)


@pytest.fixture(scope="module")
def browser(kept):
    """The headless Chromium of the browser modules (see tests/ui/chromium.py)."""
    return CHROMIUM.open(kept)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_teardown(item, nextitem):
    """After a test's teardown: close the shared browser unless the next test, in this module
    (whose pages may still be open) or in the next, uses it."""
    try:
        return (yield)
    finally:
        if nextitem is None or (
            nextitem.getparent(pytest.Module) is not item.getparent(pytest.Module)
            and "browser" not in nextitem.fixturenames
        ):
            CHROMIUM.close()


@pytest.hookimpl(trylast=True)
def pytest_sessionfinish(session):
    """A run that stopped early (``-x``, Ctrl-C) skipped the close above: close it here."""
    CHROMIUM.close()
