"""The message guard and the Host/Origin check on a real viser server, spoken to by raw
websocket clients as a hostile page would (no console, no loop: the server's own rules).

Each attack is first shown to work on a plain viser server, then to fail on the console's.
"""

from __future__ import annotations

import http.client
import logging
import threading
import time

import msgspec
import pytest
import viser
from viser import _messages as messages
from websockets.exceptions import InvalidStatus
from websockets.sync.client import connect

from retouch_console.errors import ConfigError
from retouch_console.ui.access import OriginCheck, check_origin, guard_of, open_server, stop_server
from retouch_console.ui.guard import MAX_TEXT
from tests.ui.test_fuzz import Client
from tests.waiting import wait_until

SUBPROTOCOL = f"viser-v{viser.__version__}"
CAMERA = {
    "type": "ViewerCameraMessage", "wxyz": [1.0, 0, 0, 0], "position": [1.0, 0, 0.5], "fov": 1.0,
    "near": 0.01, "far": 100.0, "image_height": 600, "image_width": 800, "look_at": [0.0, 0, 0],
    "up_direction": [0.0, 0, 1],
}  # fmt: skip  (a page's report of its view, as Client sends it first)


class Page(Client):
    """A raw viser client (the fuzz's) that sends widget updates and any frame."""

    def send(self, message: dict | bytes | str) -> bool:
        return super().send(message) if isinstance(message, dict) else self.send_frame(message)

    def update(self, uuid: str, **updates) -> None:
        self.send({"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates})


class Widgets:
    """A server with the kinds of widget the console has, and what their callbacks saw."""

    def __init__(self, server: viser.ViserServer) -> None:
        self.server = server
        self.clicks: list[int] = []
        self.presses: list[tuple[int, str]] = []
        self.estop = server.gui.add_button("EMERGENCY STOP")
        self.play = server.gui.add_button("Play")
        self.play.on_click(lambda e: self.clicks.append(e.client_id))
        self.alpha = server.gui.add_slider("α", 0.0, 1.0, 0.01, 0.5)
        self.notes = server.gui.add_text("Notes", "")
        self.choice = server.gui.add_dropdown("Recording", ("a", "b"))
        self.key = server.gui.add_command("Emergency stop", hotkey="escape")
        self.holder: int | None = None

    def clients(self, n: int) -> list[int]:
        return wait_until(
            lambda: sorted(self.server.get_clients()) if len(self.server.get_clients()) >= n else None
        )


@pytest.fixture
def guarded():
    server = open_server("127.0.0.1", 0, None)
    widgets = Widgets(server)
    guard = guard_of(server)
    told: list[tuple[int, str]] = []
    guard.attach(
        lambda client: client == widgets.holder, tell=lambda client, text: told.append((client, text))
    )
    guard.on_press(
        widgets.estop, lambda client: widgets.presses.append((client, threading.current_thread().name))
    )
    guard.on_press(widgets.key, lambda client: widgets.presses.append((client, "key")))
    widgets.told = told
    try:
        yield widgets
    finally:
        stop_server(server)


@pytest.fixture
def plain():
    """A viser server as viser makes it: no guard (to show the attacks are real)."""
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        yield Widgets(server)
    finally:
        server.stop()


def two_pages(widgets: Widgets) -> tuple[Page, Page, int, int]:
    port = widgets.server.get_port()
    holder = Page(port)
    first = widgets.clients(1)[0]
    watcher = Page(port)
    second = [c for c in widgets.clients(2) if c != first][0]
    widgets.holder = first
    return holder, watcher, first, second


def settled(page: Page) -> None:
    """Wait until everything ``page`` sent was read by the server (a round trip after it)."""
    page.ws.ping().wait(30)
    time.sleep(0.05)  # viser's handlers run as tasks after the frame was read


def test_an_unguarded_viser_lets_a_page_empty_a_buttons_callbacks(plain):
    page = Page(plain.server.get_port())
    plain.clients(1)
    page.update(plain.play._impl.uuid, update_cb=[])
    wait_until(lambda: plain.play._impl.update_cb == [], what="viser applying the attack")
    page.close()


def test_no_page_changes_a_widgets_callbacks_or_properties(guarded):
    holder, watcher, first, _ = two_pages(guarded)
    callbacks = list(guarded.play._impl.update_cb)
    props = guarded.alpha._impl.props
    for page in (watcher, holder):
        page.update(guarded.play._impl.uuid, update_cb=[])
        page.update(guarded.estop._impl.uuid, update_cb=[], value=True)
        page.update(guarded.alpha._impl.uuid, props={"min": 5})
        page.update(guarded.alpha._impl.uuid, min=-10.0, max=10.0)
        page.update(guarded.choice._impl.uuid, options=["../x"])
        settled(page)
    assert guarded.play._impl.update_cb == callbacks and guarded.alpha._impl.props is props
    assert (guarded.alpha.min, guarded.alpha.max, guarded.choice.options) == (0.0, 1.0, ("a", "b"))
    assert guarded.presses == []  # a press carries nothing but its click
    holder.update(guarded.play._impl.uuid, value=True)  # the button still works
    wait_until(lambda: guarded.clicks == [first], what="the holder's click")
    assert guard_of(guarded.server).counts["passed"] >= 1
    holder.close()
    watcher.close()


def test_only_the_holder_uses_shared_widgets_and_a_watcher_is_told_why(guarded):
    holder, watcher, first, second = two_pages(guarded)
    to_watcher: list[messages.Message] = []
    connection = guarded.server.get_clients()[second]._websock_connection
    queue = connection.queue_message
    connection.queue_message = lambda message: (to_watcher.append(message), queue(message))
    watcher.update(guarded.play._impl.uuid, value=True)
    watcher.update(guarded.alpha._impl.uuid, value=0.9)
    watcher.update(guarded.notes._impl.uuid, value="the watcher's draft")
    settled(watcher)
    assert guarded.clicks == [] and guarded.alpha.value == 0.5 and guarded.notes.value == ""
    assert [c for c, _ in guarded.told] == [second] * 3 and "Take control" in guarded.told[0][1]
    # the watcher's page shows the server's values again (its edit did not stick)
    assert any(
        isinstance(m, messages.GuiUpdateMessage)
        and m.uuid == guarded.notes._impl.uuid
        and m.updates == {"value": ""}
        for m in to_watcher
    )
    holder.update(guarded.notes._impl.uuid, value="the holder's words")
    wait_until(lambda: guarded.notes.value == "the holder's words", what="the holder's edit")
    holder.close()
    watcher.close()


def test_values_outside_the_servers_bounds_are_refused(guarded):
    holder, watcher, _, _ = two_pages(guarded)
    for value in (float("nan"), 1e308, 1.5, -0.1, "0.5", None, [0.5]):
        holder.update(guarded.alpha._impl.uuid, value=value)
    holder.update(guarded.choice._impl.uuid, value="../../etc/passwd")
    holder.update(guarded.notes._impl.uuid, value="x" * (MAX_TEXT + 1))
    holder.update(guarded.play._impl.uuid, value=False)  # a button is clicked, never set
    settled(holder)
    assert guarded.alpha.value == 0.5 and guarded.choice.value == "a" and guarded.notes.value == ""
    assert guarded.clicks == []
    holder.update(guarded.alpha._impl.uuid, value=0.75)
    wait_until(lambda: guarded.alpha.value == 0.75, what="a value within bounds")
    holder.close()
    watcher.close()


def test_a_page_cannot_use_another_pages_own_widgets(guarded):
    holder, watcher, first, second = two_pages(guarded)
    own = guarded.server.get_clients()[second].gui.add_button("Take control")
    taken: list[int] = []
    own.on_click(lambda e: taken.append(e.client_id))
    holder.update(own._impl.uuid, value=True)  # the holder presses the watcher's button
    settled(holder)
    assert taken == []
    watcher.update(own._impl.uuid, value=True)  # a watcher's own widget is its own
    wait_until(lambda: taken == [second], what="the watcher's own click")
    holder.close()
    watcher.close()


def test_the_estop_is_pressed_on_the_receiving_thread_while_viser_pool_is_busy(guarded):
    holder, watcher, _, second = two_pages(guarded)
    pool = guarded.server.gui._thread_executor
    release = threading.Event()
    busy = [pool.submit(release.wait, 60) for _ in range(64)]  # every worker blocked
    try:
        watcher.update(guarded.estop._impl.uuid, value=True)  # anyone may press it
        watcher.send({"type": "CommandTriggerMessage", "uuid": guarded.key._impl.uuid})  # Esc
        wait_until(lambda: len(guarded.presses) == 2, what="both presses")
        assert guarded.presses[0][0] == second and "ThreadPool" not in guarded.presses[0][1]
        assert guarded.presses[1] == (second, "key")
    finally:
        release.set()
        for future in busy:
            future.result(30)
    holder.close()
    watcher.close()


def test_garbage_is_dropped_without_a_traceback_and_the_page_stays(guarded, caplog):
    holder, watcher, first, _ = two_pages(guarded)
    caplog.set_level(logging.WARNING)
    for frame in ("text, not msgpack", b"\xff\x00garbage", msgspec.msgpack.encode({"type": "NoSuch"}),
                  msgspec.msgpack.encode({"uuid": 3}), msgspec.msgpack.encode([1, 2])):  # fmt: skip
        holder.send(frame)
    for kind in ("ShareUrlRequest", "ShareUrlDisconnect"):
        holder.send({"type": kind})
    holder.send({"type": "FileTransferStartUpload", "source_component_uuid": guarded.play._impl.uuid,
                 "transfer_uuid": "t", "filename": "../../x", "mime_type": "text/plain", "part_count": 1,
                 "size_bytes": 3})  # fmt: skip
    holder.send({"type": "TransformControlsUpdateMessage", "name": "/nowhere", "owner": "",
                 "wxyz": [1.0, 0, 0, 0], "position": [float("nan"), 0, 0]})  # fmt: skip
    holder.send(CAMERA | {"fov": float("nan"), "image_width": -1})
    holder.update(guarded.play._impl.uuid, value=True)  # and then a real click
    wait_until(lambda: guarded.clicks == [first], what="the click after the garbage")
    assert not holder.closed.is_set()
    counts = guard_of(guarded.server).counts
    assert counts["malformed"] >= 4
    assert any("tunnel" in key for key in counts) and any("uploads" in key for key in counts)
    assert any("camera" in key for key in counts)
    assert not [r for r in caplog.records if r.exc_info], "a frame logged a traceback"
    warned = [r for r in caplog.records if "refused" in r.getMessage()]
    holder.send("text again")
    settled(holder)
    assert len([r for r in caplog.records if "refused" in r.getMessage()]) == len(warned)  # told once
    holder.close()
    watcher.close()


# ----------------------------------------------------------------------------- Host and Origin
def get(port: int, host: str, origin: str | None = None) -> tuple[int, str]:
    connection = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
    headers = {"Host": host} | ({"Origin": origin} if origin else {})
    connection.request("GET", "/", headers=headers)
    response = connection.getresponse()
    return response.status, response.read().decode(errors="replace")


def test_a_foreign_host_or_origin_is_refused_on_the_page_and_the_websocket():
    server = open_server("127.0.0.1", 0, None, allow_origins=["https://proxy.lab"])
    port = server.get_port()
    try:
        for host in (f"127.0.0.1:{port}", f"localhost:{port}", "proxy.lab"):
            assert get(port, host)[0] == 200, host
        status, body = get(port, f"rebind.example:{port}")  # a site's name resolved to 127.0.0.1
        assert status == 403 and "rebind.example" in body and body.count("\n") == 1
        assert get(port, f"127.0.0.1:{port}", origin="http://evil.example")[0] == 403
        with pytest.raises(InvalidStatus) as refused:
            connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], origin="http://evil.example")
        assert refused.value.response.status_code == 403
        for origin in (f"http://127.0.0.1:{port}", "https://proxy.lab"):
            connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL], origin=origin).close()
        connect(f"ws://127.0.0.1:{port}", subprotocols=[SUBPROTOCOL]).close()  # no Origin: not a page
    finally:
        stop_server(server)


def test_the_origin_check_by_its_rules():
    check = OriginCheck("127.0.0.1", ["http://lab-pc:8080"])
    ok = lambda host, origin=None: check.problem({"Host": host} | ({"Origin": origin} if origin else {}))  # noqa: E731
    assert ok("127.0.0.1:8000") is None and ok("[::1]:8000") is None and ok("10.0.0.5:8000") is None
    assert ok("localhost:8000", "http://localhost:8000") is None
    assert ok("lab-pc:8080", "http://lab-pc:8080") is None
    assert "not a name" in ok("evil.example:8000")
    assert "may not use" in ok("127.0.0.1:8000", "http://127.0.0.1:9000")  # another port: another site
    assert "may not use" in ok("127.0.0.1:8000", "https://127.0.0.1:8000")
    assert "not a web page" in ok("127.0.0.1:8000", "null")
    assert "no valid Host" in check.problem({})
    assert check_origin("HTTP://Lab-PC") == "http://lab-pc:80"
    for bad in ("lab-pc:8080", "ftp://x", "http://x/path", "http://x:99999", "*"):
        with pytest.raises(ConfigError, match="--allow-origin"):
            check_origin(bad)
