"""A drag of the hand handle still held when its mode ends: no burst of red notices.

The operator drags the editor (ReTouch) or the leader (Record) and the mode ends under the
mouse: the recording's end, Stop (the K key), a safe stop. The page goes on sending the drag's
updates until the mouse is released. Before, every one of them was refused in red ("the hand
handle drives the leader in Record or the editor in ReTouch"), tens a second. Now the rest of
such a drag moves nothing and is said once, calmly; the handle goes back to the arm's hand; a
hand target that reaches the loop after its mode ended is ignored there; real refusals stay.

A raw websocket client speaks viser's protocol here as a page does (drag start, updates, end,
through viser's own dispatch and thread pool), and the notifications the console sends it are
counted. The runtime is paced: a ReTouch lasts as long as its recording, so the drag begins
while it runs whatever the machine's speed.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from retouch_console.backend.runtime import SetAlpha, SetHandTarget
from retouch_console.backend.runtime.commands import Mode
from retouch_console.errors import RefusedError
from retouch_console.ui.scene import HANDLE_NODE
from tests.ui.conftest import running_console, settle, wait_for
from tests.ui.test_fuzz import connect_holder
from tests.waiting import wait_until

#: A page sends a drag's updates at about this rate [Hz] (viser throttles pointer moves).
DRAG_RATE = 30.0
#: Updates sent after the mode ended (the operator has not let go yet).
LATE_UPDATES = 12
IGNORED = "moves nothing"


@pytest.fixture(scope="module")
def console(tmp_path_factory):
    """A paced console (real time), so a mode lasts as long as it would for an operator."""
    with running_console(tmp_path_factory.mktemp("recordings"), paced=True) as app:
        yield app


class Page:
    """A raw client holding control that drags the handle as a page does, and what it was told.

    Every event waits until the console has handled it (a hang guard, not a timing), and the
    drag's updates go out at :data:`DRAG_RATE`.
    """

    def __init__(self, app, monkeypatch) -> None:
        self.app = app
        self.client = connect_holder(app, app.server.get_port())
        self.id = app.arbiter.holder
        self.told: list[tuple[str, str]] = []  # (level, message) of every notification it got
        self.handled: list[tuple[str, bool, str]] = []  # (phase, ok, message) of each drag event
        notify, move_hand = app._notify, app.move_hand

        def counted_notify(handle, level, message):
            if handle.client_id == self.id:
                self.told.append((level, message))
            notify(handle, level, message)

        def counted_move(position, wxyz, client=None, phase=None):
            outcome = move_hand(position, wxyz, client, phase)
            if client == self.id:
                self.handled.append((phase, outcome.ok, outcome.message))
            return outcome

        monkeypatch.setattr(app, "_notify", counted_notify)
        monkeypatch.setattr(app, "move_hand", counted_move)
        self.position = self.wxyz = None

    def _send(self, message: dict) -> None:
        before = len(self.handled)
        assert self.client.send({**message, "name": HANDLE_NODE, "owner": ""})
        wait_until(lambda: len(self.handled) > before, what=f"the console to handle {message['type']}")

    def start(self) -> None:
        """Grab the handle where it is drawn."""
        self.position = self.app.scene.handle.position.copy()
        self.wxyz = self.app.scene.handle.wxyz.copy()
        self._send({"type": "TransformControlsDragStartMessage"})

    def move(self, offset) -> None:
        """Drag the handle ``offset`` [m] (3,) from where the drag started."""
        time.sleep(1.0 / DRAG_RATE)  # a pointer's pace, not a wait for anything
        position = self.position + np.asarray(offset, dtype=float)
        pose = {"wxyz": self.wxyz.tolist(), "position": position.tolist()}
        self._send({"type": "TransformControlsUpdateMessage", **pose})

    def end(self) -> None:
        """Release the mouse."""
        self._send({"type": "TransformControlsDragEndMessage"})

    def since(self, k: int) -> list[tuple[str, str]]:
        return self.told[k:]

    def close(self) -> None:
        self.client.close()
        wait_until(lambda: self.id not in self.app.arbiter.clients, what="the page to leave")


@pytest.fixture
def page(console, monkeypatch):
    page = Page(console, monkeypatch)
    yield page
    page.close()


def loop_settled(app):
    """The loop's state once every command sent so far was applied (a reply comes after them)."""
    app.runtime.send(SetAlpha(app.alpha_value))
    return app.runtime.state()


def drag_until_the_mode_ends(page: Page, mode: Mode, end_it=None, timeout: float = 120.0) -> int:
    """Drag (slowly up) while ``mode`` runs, until it ends by itself or by ``end_it()`` (called
    once the drag drives the hand); returns the updates sent. Fails if the drag never drove."""
    app, unit = page.app, mode.hand_unit
    page.start()
    deadline = time.monotonic() + timeout
    k = drove = 0
    while app.runtime.state().mode == mode:
        assert time.monotonic() < deadline, "the mode did not end"
        k += 1
        page.move([0.0, 0.0, 0.0005 * min(k, 30)])
        if app.runtime.state().hand_targets.get(unit) is not None:
            drove += 1
            if end_it is not None and drove == 3:
                end_it()
        app.frame()
    assert drove, f"the drag never drove the {unit}"
    return k


def finish_the_drag(page: Page) -> None:
    """The mode has ended: a console frame sees it; the operator drags on, then lets go."""
    app = page.app
    wait_for(app, lambda s: s.mode == Mode.IDLE, what="idle")
    for k in range(LATE_UPDATES):
        page.move([0.0, 0.003 * k, 0.015])
    page.end()
    app.frame()


def assert_one_calm_line(told: list[tuple[str, str]], mode: Mode) -> None:
    errors = [m for level, m in told if level == "error"]
    assert not errors, f"{len(errors)} red notices for a drag after its mode ended: {errors[:3]}"
    calm = [(level, m) for level, m in told if IGNORED in m]
    assert len(calm) == 1, told
    assert calm[0][0] == "info" and f"{mode} ended during the drag" in calm[0][1], calm


def assert_handle_at_the_hand(app, unit: str) -> None:
    state = loop_settled(app)
    assert state.hand_targets[unit] is None, "a stale target holds the arm after its mode"
    hand, _ = app.scene.kin.hand_pose(state.units[unit].angle)
    assert np.allclose(app.scene.handle.position, hand, atol=2e-3), (app.scene.handle.position, hand)


def test_a_drag_held_past_the_recordings_end_is_said_once_calmly(console, page, take):
    settle(console)
    assert console.select(take).ok and console.set_speed(0.5).ok  # the 1 s take lasts 2 s
    try:
        assert console.retouch(page.id).ok
        wait_for(console, lambda s: s.mode == Mode.RETOUCH and s.phase == "run", what="retouch to run")
        told = len(page.told)
        drag_until_the_mode_ends(page, Mode.RETOUCH)
        finish_the_drag(page)
        said = page.since(told)
        assert_one_calm_line(said, Mode.RETOUCH)
        assert any(level == "info" and "saved" in m for level, m in said), said  # the take, as ever
        late = [ok for phase, ok, _ in page.handled[-LATE_UPDATES - 1 :]]
        assert all(late), page.handled[-LATE_UPDATES - 1 :]
        assert_handle_at_the_hand(console, "editor")
    finally:
        assert console.set_speed(1.0).ok


def test_stop_pressed_mid_drag_in_record(console, page):
    settle(console)
    assert console.home().ok
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="home")
    assert console.record(page.id).ok
    told = len(page.told)
    stopped = []

    def press_k():  # the play/stop key, pressed with the mouse still down
        stopped.append(console.push_pad.play_or_stop(page.id))

    drag_until_the_mode_ends(page, Mode.RECORD, press_k)
    assert stopped and stopped[0].ok, stopped
    finish_the_drag(page)
    said = page.since(told)
    assert_one_calm_line(said, Mode.RECORD)
    assert any("saved" in m for _, m in said), said
    assert_handle_at_the_hand(console, "leader")


def test_a_safe_stop_mid_drag_is_one_safe_stop_notice_and_one_calm_line(console, page, take):
    settle(console)
    assert console.select(take).ok and console.set_speed(0.5).ok
    try:
        assert console.retouch(page.id).ok
        wait_for(console, lambda s: s.mode == Mode.RETOUCH and s.phase == "run", what="retouch to run")
        told = len(page.told)
        drag_until_the_mode_ends(page, Mode.RETOUCH, lambda: console.emergency_stop())
        finish_the_drag(page)
        wait_for(console, lambda s: s.safety.state == "off", what="torque off")
        # the safe stop's one notice waits for the take it cut short to be saved
        wait_for(console, lambda s: any(level == "stop" for level, _ in page.since(told)), what="its notice")
        said = page.since(told)
        assert_one_calm_line(said, Mode.RETOUCH)
        assert [level for level, _ in said].count("stop") == 1, said
    finally:
        settle(console)
        assert console.set_speed(1.0).ok


def test_a_drag_that_never_ended_does_not_hold_back_the_next_mode(console, page, take):
    """A drag whose end was lost (a page gone mid-drag, a script) is forgotten when a mode that
    drives a hand starts: the next drag drives that mode's hand."""
    settle(console)
    assert console.select(take).ok and console.retouch(page.id).ok
    wait_for(console, lambda s: s.mode == Mode.RETOUCH and s.phase == "run", what="retouch to run")
    drag_until_the_mode_ends(page, Mode.RETOUCH, lambda: console.stop(page.id))
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="idle")
    page.move([0.0, 0.0, 0.01])  # the editor's drag goes on, and its end never comes
    assert console.home(page.id).ok
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="home")
    assert console.record(page.id).ok
    told = len(page.told)
    page.start()
    page.move([0.0, 0.01, 0.0])
    wait_for(console, lambda s: s.hand_targets["leader"] is not None, what="the new drag to hold the leader")
    page.end()
    assert not [m for _, m in page.since(told) if IGNORED in m or "drives the leader" in m], page.since(told)
    console.stop()


def test_real_refusals_of_a_drag_are_still_shown(console, page):
    settle(console)
    assert console.record(page.id).ok
    for _ in range(2):  # told once per drag (not per pointer move), and again in the next drag
        told = len(page.told)
        page.start()
        page.move([0.0, 0.0, 5.0])  # far beyond the arm's reach
        page.move([0.0, 0.0, 5.5])  # further: the same refusal with other figures
        page.end()
        beyond = [(level, m) for level, m in page.since(told) if "beyond reach" in m]
        assert [level for level, _ in beyond] == ["error"], page.since(told)
        assert [ok for phase, ok, _ in page.handled[-3:-1]] == [False, False]  # both moves refused
    console.stop()
    settle(console)
    outcome = console.move_hand(np.zeros(3), np.array([1.0, 0, 0, 0]))  # not a drag: refused, as ever
    assert not outcome.ok and "Record" in outcome.message


def test_a_watchers_drag_is_refused_once_per_drag(console, page, monkeypatch):
    """A watcher's drag never reaches the console (the guard refuses it where it arrives) and
    the watcher is told once per drag, at its start."""
    settle(console)
    watcher = Page(console, monkeypatch)  # connects and takes control ...
    console.arbiter.take(page.id)  # ... and gives it back: it watches
    guard = console.guard

    def refusals() -> int:
        return sum(guard.counts.values()) - guard.counts["passed"]

    try:
        for _ in range(2):
            told, handled = len(watcher.told), len(watcher.handled)
            refused = refusals()
            position = console.scene.handle.position
            messages = [{"type": "TransformControlsDragStartMessage"}]
            messages += [
                {"type": "TransformControlsUpdateMessage", "wxyz": [1.0, 0, 0, 0],
                 "position": (position + [0.0, 0.0, 0.005 * k]).tolist()}
                for k in range(4)
            ]  # fmt: skip
            messages.append({"type": "TransformControlsDragEndMessage"})
            for message in messages:
                assert watcher.client.send({**message, "name": HANDLE_NODE, "owner": ""})
            goal = refused + len(messages)
            wait_until(lambda g=goal: refusals() >= g, what="the guard's refusals")
            wait_until(lambda t=told: len(watcher.told) > t, what="the notice")
            red = [m for level, m in watcher.since(told) if level == "error"]
            assert len(red) == 1 and "holds control" in red[0], watcher.since(told)
            assert len(watcher.handled) == handled  # nothing of it reached the console's drag code
    finally:
        watcher.close()


def test_the_loop_ignores_a_hand_target_meant_for_a_mode_that_ended(console):
    """A target the console sent while its state still said ReTouch reaches the loop after the
    take ended: the reply says it was ignored, and the hand stays free."""
    settle(console)
    hand = tuple(console.runtime.state().hands["editor"] + np.array([0.0, 0.0, 0.03]))
    reply = console.runtime.send(SetHandTarget("editor", hand, mode=Mode.RETOUCH))
    assert "ignored" in reply.message and "retouch" in reply.message, reply
    state = console.runtime.state()
    assert state.hand_targets["editor"] is None and not (state.message or "").startswith("refused")
    console.runtime.send(SetHandTarget("editor", hand, mode=Mode.RETOUCH), wait=False)
    state = loop_settled(console)
    assert state.hand_targets["editor"] is None and not (state.message or "").startswith("refused")
    with pytest.raises(RefusedError, match="unknown mode"):
        console.runtime.send(SetHandTarget("editor", hand, mode="dance"))
