"""The *Cameras* tab says how old the live frame is: the state's loop time minus the frame's
stamp (both on the loop's clock), in red with a notice from STALE_S on, or when the frames stop
coming while the loop goes on. The camera's name is data: it goes through the markdown sink."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import viser

from retouch_console.errors import RetouchError
from retouch_console.ui.camera_panel import STALE_COLOUR, STALE_S, CameraPanel, live_line
from retouch_console.ui.host import Outcome
from retouch_console.ui.text import as_markdown_text
from tests.ui.conftest import free_port


def test_a_fresh_frame_says_its_age():
    line = live_line("scene", 4.00, 4.12)
    assert line == "live **scene** · 0.12 s old (loop t 4.00 s)"
    assert STALE_COLOUR not in line


def test_a_stale_frame_is_a_warning():
    line = live_line("scene", 4.00, 4.00 + STALE_S + 2.4)
    assert line.startswith(f"<span style='color:{STALE_COLOUR}'>**live scene · 3.4 s old**</span>")
    assert "lag behind or stopped" in line


def test_a_frame_newer_than_the_state_is_no_negative_age_and_an_unknown_time_tells_none():
    assert "· 0.00 s old" in live_line("scene", 4.05, 4.00)
    assert live_line("scene", 4.00, None) == "live **scene**, loop t 4.00 s"


@pytest.mark.parametrize("name", ["<img src=x onerror=alert(1)>", "**bold** [a](javascript:x)", "a\nb"])
def test_the_cameras_name_goes_through_the_markdown_sink(name):
    for now in (4.1, 9.0):  # fresh and stale
        line = live_line(name, 4.0, now)
        assert as_markdown_text(name) in line
        assert "<img" not in line and "](" not in line and "\n" not in line


class Door:
    """The door's two camera methods, one camera, its newest frame set by the test."""

    def __init__(self) -> None:
        self.frame: tuple[float, np.ndarray] | None = None

    def camera_names(self) -> tuple[str, ...]:
        return ("scene",)

    def latest_camera_frame(self, name: str):
        return self.frame


class Host:
    """The console as the panel sees it: nothing selected, and the state it draws (its loop time)."""

    loaded = None
    store = None

    def __init__(self) -> None:
        self.state = SimpleNamespace(time=0.0)

    def act(self, action, client, fn, *, anyone=False) -> Outcome:
        try:
            return Outcome(True, fn())
        except RetouchError as exc:
            return Outcome(False, str(exc))


@pytest.fixture(scope="module")
def server():
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield server
    server.stop()


def test_frames_that_stop_coming_turn_the_line_into_a_warning(server):
    host, door = Host(), Door()
    panel = CameraPanel(server.gui, host, door)
    image = np.zeros((8, 8, 3), np.uint8)
    for k in range(5):  # a frame every 0.1 s, drawn 0.05 s behind the state
        host.state.time = 2.0 + 0.1 * k
        door.frame = (host.state.time - 0.05, image)
        panel.update(0.0, running=True)
        assert panel.summary.content.endswith(f"live **scene** · 0.05 s old (loop t {door.frame[0]:.2f} s)")
    stamp = door.frame[0]
    sent = panel.sent
    host.state.time = stamp + STALE_S + 0.5  # the loop goes on, no new frame: the same one stays
    panel.update(0.0, running=True)
    assert panel.sent == sent and panel.live.visible  # the last frame is still shown, not resent
    assert f"color:{STALE_COLOUR}" in panel.summary.content and "1.5 s old" in panel.summary.content
    door.frame = (host.state.time - 0.02, image)  # frames again: fresh again
    panel.update(0.0, running=True)
    assert panel.summary.content.endswith(f"· 0.02 s old (loop t {door.frame[0]:.2f} s)")
