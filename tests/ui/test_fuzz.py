"""A hostile page: thousands of GUI messages from real websocket clients, and the console holds.

Two raw websocket clients speak viser's protocol (msgpack messages) to a console on the
simulation: the first to connect holds control, the second watches. The watcher sends every
widget but the emergency stop (which anyone may press, and which lets a simulated arm sag once
torque is off) hostile values (NaN, ±inf, 1e308, wrong types, unknown choices, changed widget
bounds, the drag handle's pose) and repeated clicks: nothing it sends may reach the loop, and no
arm moves. Then the holder sends the same, the emergency stop and worse (malformed frames, which
the console's guard drops without closing the connection): every value that reaches the loop is
within the console's own bounds, the console keeps running, and Play still works afterwards.
(tests/ui/test_fuzz_protocol.py fuzzes every message type of the protocol.)

The figures (messages sent, refused, crashes) are printed; docs/safety.md quotes them.
"""

from __future__ import annotations

import logging
import math
import random
import threading
import time
from concurrent.futures import Future

import msgspec
import numpy as np
import pytest
import viser
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import connect

from retouch_console.backend.runtime import SetAlpha, SetHandTarget, SetSpeed
from retouch_console.backend.runtime.commands import Mode
from retouch_console.ui import checks
from retouch_console.ui.scene import HANDLE_NODE
from tests.ui.conftest import record_take, running_console, settle, wait_for

pytestmark = pytest.mark.slow

SUBPROTOCOL = f"viser-v{viser.__version__}"
MESSAGES_PER_PHASE = 2500
HOSTILE = [
    math.nan, math.inf, -math.inf, 1e308, -1e308, 0, -1, 0.5, 1, 2.5, 7, 1e9, -0.0,
    "abc", "", "1e3", "../../etc/passwd", "x" * 5000, None, True, False, [], {}, [1, 2, 3],
]  # fmt: skip


class Client:
    """A raw viser client: sends msgpack messages; a thread drains what the server streams."""

    def __init__(self, port: int) -> None:
        self.ws = connect(
            f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], open_timeout=60, max_size=None
        )
        self.closed = threading.Event()
        threading.Thread(target=self._drain, daemon=True).start()
        # viser counts a client as connected once its viewer reports a camera, as a page does.
        self.send(
            {"type": "ViewerCameraMessage", "wxyz": [1.0, 0, 0, 0], "position": [1.0, 0, 0.5], "fov": 1.0,
             "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800,
             "look_at": [0.0, 0, 0], "up_direction": [0.0, 0, 1]}
        )  # fmt: skip

    def _drain(self) -> None:
        try:
            while True:
                self.ws.recv()
        except (ConnectionClosed, OSError):
            self.closed.set()

    def send(self, message: dict) -> bool:
        """False when the server has dropped this connection."""
        try:
            self.ws.send(msgspec.msgpack.encode(message))
            return True
        except (ConnectionClosed, OSError):
            return False

    def send_frame(self, frame: bytes | str) -> bool:
        """Send one frame as it is (a message or not); False when the server dropped us."""
        try:
            self.ws.send(frame)
            return True
        except (ConnectionClosed, OSError):
            return False

    def close(self) -> None:
        self.ws.close()


def targets(app, *, estop: bool) -> dict[str, tuple[str, list]]:
    """Widget uuid -> (what it is, the values a page could claim for it)."""
    c = app.controls
    labels = ["Record", "Play", "ReTouch", "Home", "Stop", "Save", "Speed up", "Open", "Close", "Let go"]
    uuid = {
        name: getattr(c, name)._impl.uuid for name in ("speed", "alpha", "timeline", "recording", "joint")
    }
    return {
        uuid["speed"]: ("speed", [0.25, 1.0, 2.0, 5.0, 0.2, 5.01]),
        uuid["alpha"]: ("alpha", [0.0, 0.3, 1.0, 1.01, -0.01]),
        uuid["timeline"]: ("timeline", [0.0, 0.2, 1e6, -5.0]),
        uuid["recording"]: ("recording", [app.loaded.name, "no-such-take", "../x"]),
        uuid["joint"]: ("joint", list(c.joint_options) + ["J9 nothing"]),
        c.mode_buttons._impl.uuid: ("mode", labels),
        c.take_buttons._impl.uuid: ("take", labels),
        c.gripper._impl.uuid: ("hand", labels),
        c.reset._impl.uuid: ("reset", [None]),
        c.refresh._impl.uuid: ("refresh", [None]),
        **({app.estop._impl.uuid: ("estop", [None])} if estop else {}),
        **{box._impl.uuid: ("view", [True, False]) for box in c.show.values()},
    }


def is_malformed(message: dict) -> bool:
    """A message viser cannot parse (the guard drops it; plain viser dropped the connection)."""
    known = message.get("type") in ("GuiUpdateMessage", "TransformControlsUpdateMessage")
    position = message.get("position", [])
    return not known or "updates" not in message and any(isinstance(v, str) for v in position)


def hostile_message(rng: random.Random, widgets: dict, malformed: bool) -> dict:
    """One message: a widget update, a handle pose, a changed widget bound, or (holder) garbage."""
    roll = rng.random()
    if malformed and roll < 0.01:
        return rng.choice([{"type": "NoSuchMessage"}, {"type": "GuiUpdateMessage"}, {"uuid": 3}])
    if roll < 0.25:
        # Numbers only: viser itself drops a connection whose pose is not numbers (malformed).
        pick = lambda: rng.choice([rng.uniform(-1, 1), *HOSTILE[:13]])  # noqa: E731
        position, wxyz = [pick() for _ in range(3)], [pick() for _ in range(4)]
        if malformed and rng.random() < 0.04:
            position = ["abc", 0.0, 0.0]
        return {"type": "TransformControlsUpdateMessage", "name": HANDLE_NODE, "wxyz": wxyz,
                "position": position, "owner": ""}  # fmt: skip
    uuid = rng.choice(list(widgets))
    if roll < 0.3:
        prop = rng.choice(["min", "max", "options", "disabled", "no_such_prop"])
        return {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {prop: rng.choice(HOSTILE)}}
    kind, fair = widgets[uuid]
    value = rng.choice(fair) if rng.random() < 0.5 else rng.choice(HOSTILE)
    return {"type": "GuiUpdateMessage", "uuid": uuid, "updates": {"value": value}}


def quiet(app, counter, timeout: float = 240.0) -> None:
    """Wait until the console has handled what was sent (no action for 2 s; a hang guard)."""
    deadline = time.monotonic() + timeout
    last, still = counter[0], time.monotonic()
    while time.monotonic() < deadline:
        time.sleep(0.2)
        if counter[0] != last:
            last, still = counter[0], time.monotonic()
        elif time.monotonic() - still > 2.0:
            return
    raise AssertionError("the console kept acting for the whole timeout")


class Crashes(logging.Handler):
    """Counts the console's crashes: a callback that raised out of viser's thread pool, or an
    exception the console logged as a bug (not a refusal)."""

    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.count = 0
        self.seen: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        if record.exc_info:
            self.count += 1
            self.seen.append(record.getMessage())

    def future_done(self, future: Future) -> None:
        if not future.cancelled() and future.exception() is not None:
            self.count += 1
            self.seen.append(repr(future.exception()))


@pytest.fixture(scope="module")
def crashes():
    import viser._gui_api
    import viser._scene_api
    import viser._viser

    counter = Crashes()
    logging.getLogger("retouch_console").addHandler(counter)
    with pytest.MonkeyPatch.context() as patch:
        for module in (viser._gui_api, viser._scene_api, viser._viser):
            patch.setattr(module, "print_threadpool_errors", counter.future_done)
        yield counter
    logging.getLogger("retouch_console").removeHandler(counter)


def connect_holder(app, port: int) -> Client:
    """A new client, given control (client ids only grow: the newest is this one)."""
    newest = max(app.arbiter.clients, default=-1)
    client = Client(port)
    wait_for(app, lambda s: max(app.arbiter.clients, default=-1) > newest, what="the new client")
    app.arbiter.take(max(app.arbiter.clients))
    return client


@pytest.fixture(scope="module")
def fuzzed(tmp_path_factory, crashes):
    with running_console(tmp_path_factory.mktemp("fuzz"), paced=False) as app:
        record_take(app, seconds=0.5)
        app.start()
        sent_commands: list[tuple[int, object]] = []
        phase = [0]
        send = app.runtime.send

        def recording_send(command, **kwargs):
            sent_commands.append((phase[0], command))
            return send(command, **kwargs)

        app.runtime.send = recording_send
        acted, refused = [0], [0]
        act, tell = app.act, app._tell

        def counting_act(*args, **kwargs):
            acted[0] += 1
            return act(*args, **kwargs)

        def counting_tell(client, level, message):
            refused[0] += level == "error" and client is not None
            return tell(client, level, message)

        app.act, app._tell = counting_act, counting_tell
        yield app, sent_commands, phase, acted, refused


def test_a_watcher_cannot_move_anything(fuzzed, crashes):
    app, sent_commands, phase, acted, refused = fuzzed
    port = app.server.get_port()
    holder = Client(port)
    until_clients = lambda n: wait_for(app, lambda s: len(app.arbiter.clients) >= n, what="clients")  # noqa: E731
    until_clients(1)
    watcher = Client(port)
    until_clients(2)
    holder_id = app.arbiter.clients[0]
    assert app.arbiter.holder == holder_id
    before = {u: s.angle.copy() for u, s in app.runtime.state().units.items()}
    phase[0], start_refused = 1, refused[0]
    rng = random.Random(16)
    widgets = targets(app, estop=False)
    for _ in range(MESSAGES_PER_PHASE):
        assert watcher.send(hostile_message(rng, widgets, malformed=False))
    quiet(app, acted)
    watcher_commands = [c for p, c in sent_commands if p == 1]
    assert watcher_commands == [], watcher_commands[:5]
    assert app.arbiter.holder == holder_id and not watcher.closed.is_set()
    state = app.runtime.state()
    assert state.mode in (Mode.IDLE,) and app.runtime.running
    # Nothing reached the loop (above); the arms only settle in their idle hold (≈ 0.01 rad).
    for unit, angle in before.items():
        assert np.abs(state.units[unit].angle - angle).max() < 0.05, unit
    print(
        f"\nwatcher: {MESSAGES_PER_PHASE} messages, {refused[0] - start_refused} refused with a message, "
        f"{len(watcher_commands)} commands reached the loop, crashes {crashes.count}"
    )
    assert crashes.count == 0, crashes.seen[:3]
    holder.close()
    watcher.close()


def test_the_holder_gets_only_checked_values_through_and_the_console_keeps_running(fuzzed, crashes):
    app, sent_commands, phase, acted, refused = fuzzed
    settle(app)
    port = app.server.get_port()
    phase[0], start_refused, malformed = 2, refused[0], 0
    rng = random.Random(61)
    widgets = targets(app, estop=True)
    client = connect_holder(app, port)
    start_acted = acted[0]
    guard = app.guard
    dropped_before = guard.counts["malformed"]
    for _ in range(MESSAGES_PER_PHASE):
        message = hostile_message(rng, widgets, malformed=True)
        malformed += is_malformed(message)
        assert client.send(message), message  # the guard drops a bad frame, never the connection
    quiet(app, acted)
    assert not client.closed.is_set()
    dropped = guard.counts["malformed"] - dropped_before  # also poses viser cannot read
    assert dropped >= malformed > 0
    assert app.runtime.running and app._thread.is_alive()
    reach = app.max_hand_distance + 1.0  # world frame: the base is within a metre of the origin
    for _, command in (pc for pc in sent_commands if pc[0] == 2):
        if isinstance(command, SetAlpha):
            assert 0.0 <= command.alpha <= 1.0
        elif isinstance(command, SetSpeed):
            assert checks.SPEED_RANGE[0] <= command.speed <= checks.SPEED_RANGE[1]
        elif isinstance(command, SetHandTarget) and command.position is not None:
            assert np.all(np.isfinite(command.position)) and np.linalg.norm(command.position) < reach
            assert np.all(np.isfinite(command.rotation))
    low, high = checks.SPEED_RANGE
    assert 0.0 <= app.alpha_value <= 1.0 and low <= app.speed_factor <= high
    reached = sum(1 for p, _ in sent_commands if p == 2)
    print(
        f"\nholder: {MESSAGES_PER_PHASE} messages ({dropped} not viser's messages: dropped by the guard), "
        f"{acted[0] - start_acted} actions, {refused[0] - start_refused} refused with a message, "
        f"{reached} checked commands reached the loop, crashes {crashes.count}"
    )
    assert crashes.count == 0, crashes.seen[:3]
    client.close()
    # Still a working console: back to idle, then a Play of the selected recording.
    settle(app)
    assert app.select(app.latest_name()).ok
    outcome = app.play()
    assert outcome.ok, outcome.message
    wait_for(app, lambda s: s.mode == Mode.IDLE, what="the play to end")
