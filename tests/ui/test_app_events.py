"""The console acts on the loop's typed events, never on the words of its messages.

Every line the loop says (its message, its replies, its events' lines, a safe stop's reason) is
reworded on the console's side of the door: Record still says the take waits for the leader, a
script's Save still waits for the take and opens it, a refusal no reply told is still told as
an error, and Reset safety still names the next step.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from retouch_console.backend.runtime import SetHandTarget, StateSnapshot
from retouch_console.backend.runtime.commands import Mode
from retouch_console.ui.app import RESET_NEXT
from tests.ui.conftest import record_take, settle, wait_for


def reword(text: str | None) -> str | None:
    """The same line in other words: none of its phrases is left."""
    return f"«{text[::-1]}»" if text else text


def reworded(state: StateSnapshot) -> StateSnapshot:
    def lines(events):
        return tuple(replace(e, text=reword(e.text)) for e in events)

    replies = tuple(replace(r, message=reword(r.message), events=lines(r.events)) for r in state.replies)
    safety = replace(state.safety, reason=reword(state.safety.reason))
    message = reword(state.message)
    return replace(state, message=message, replies=replies, events=lines(state.events), safety=safety)


@pytest.fixture
def rewording(console, monkeypatch):
    """The console whose runtime's states (and so its replies) say everything in other words."""
    settle(console)
    read = console.runtime.state
    monkeypatch.setattr(console.runtime, "state", lambda: reworded(read()))
    yield console
    monkeypatch.undo()
    settle(console)


def test_rewording_the_loops_lines_changes_nothing_the_console_does(rewording):
    app = rewording
    assert app.home().ok
    wait_for(app, lambda s: s.mode == Mode.IDLE, what="home")
    outcome = app.record()
    # the loop's line that the take waits for the leader is told, in whatever words
    assert outcome.ok and outcome.message.startswith("«"), outcome
    handle = app.scene.handle
    assert app.move_hand(handle.position + np.array([0.02, 0.0, -0.01]), handle.wxyz).ok
    start = wait_for(app, lambda s: s.phase == "run", what="the take to start").mode_time
    wait_for(app, lambda s: s.mode_time - start >= 0.3, what="the take")
    outcome = app.save()  # the script's Save waits for the recorder, then opens the take
    assert outcome.ok and outcome.message.startswith("saved '"), outcome
    assert app.loaded.name == app.runtime.state().last_saved
    app.frame()
    assert "Saving the take" not in app.status.content

    told = len(app.events.items)
    target = tuple(app.state.hands["leader"] + np.array([0.0, 0.01, 0.0]))
    app.send(SetHandTarget("leader", target, mode="no such mode"), wait=False)  # no reply tells it
    wait_for(app, lambda s: any(lv == "error" for lv, _ in app.events.items[told:]), what="the refusal")
    errors = [m for lv, m in app.events.items[told:] if lv == "error"]
    assert len(errors) == 1 and errors[0].startswith("«"), errors

    assert app.emergency_stop().ok
    wait_for(app, lambda s: s.safety.state == "off", what="the safe stop")
    outcome = app.reset_safety()
    assert outcome.ok and outcome.message == RESET_NEXT, outcome


def test_a_safe_stop_that_discards_a_segment_edit_is_told_at_once(console):
    """Nothing of a segment edit cut short is saved (TAKE_DISCARDED comes with the safe stop):
    the stop is told in the frame that sees it, not after a wait for a save that never comes."""
    name = record_take(console, seconds=2.0)
    settle(console)
    assert console.select(name).ok
    panel = console.segment
    panel.enabled.value, panel.range.value = True, (0.6, 1.8)
    panel.edit_speed.value, panel.blend.value = 0.25, 0.2  # slow: Stop comes inside the segment
    before = set(console.store.names())
    try:
        assert console.retouch().ok
        wait_for(console, lambda s: s.mode == Mode.RETOUCH and s.recording_time > 0.9, what="the segment")
        told = len(console.events.items)
        assert console.emergency_stop().ok
        wait_for(console, lambda s: s.safety.state != "ok", what="the safe stop")
        stops = [m for lv, m in console.events.items[told:] if lv == "stop"]
        assert len(stops) == 1 and "not saved yet" not in stops[0], console.events.items[told:]
        assert set(console.store.names()) == before  # nothing saved
    finally:
        panel.enabled.value = False
        settle(console)
