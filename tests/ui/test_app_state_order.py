"""The console's view of the loop never goes back, and a save never holds the page.

Save once held the console's lock until the recorder had saved the take (up to 30 s, then "not
saved within 30 s" although the file came later): every frame waited, the page froze. Now a
page's Save answers at once ("saving…"), frames go on (the status counts the save), a second
Save says the take is still being saved, and the frame that sees the take's name opens it and
tells it once. A frame that ran in the window (the loop idle, the take not saved yet) must not
take the save before for a new one (re-open that older take and select it in the loop).
"""

import json
import os
import signal
import threading
from pathlib import Path

import numpy as np

from retouch_console.backend.runtime.commands import Mode
from retouch_console.ui.app import SAVING_LINE
from tests.ui.conftest import settle, wait_for

PAGE = 7  # a page's client id (the console's own actions are client None)


def recorder_pid(app) -> int:
    """The recorder's process (the ledger names the loop's and the recorder's)."""
    pids = json.loads(Path(app.runtime.ledger_path).read_text())["pids"]
    return next(pid for pid in pids if pid != app.runtime.pid)


def take_running(app) -> None:
    """Home, then Record with the leader's handle dragged: a take of 0.2 s and running."""
    assert app.home().ok
    wait_for(app, lambda s: s.mode == Mode.IDLE, what="home")
    assert app.record().ok
    handle = app.scene.handle
    assert app.move_hand(handle.position + np.array([0.02, 0.0, -0.01]), handle.wxyz).ok
    wait_for(app, lambda s: s.phase == "run" and s.mode_time >= 0.2, what="the take")


def test_a_pages_save_answers_at_once_and_the_frames_open_the_take_when_saved(console, take):
    app = console
    settle(app)
    assert app.select(take).ok
    before = app.runtime.state().last_saved
    assert before is not None  # the take a stale frame would re-open
    take_running(app)

    app.arbiter.connect(PAGE)
    app.arbiter.take(PAGE)
    recorder = recorder_pid(app)
    told = len(app.events.items)
    os.kill(recorder, signal.SIGSTOP)  # the take cannot be saved while it is stopped
    try:
        outcome = app.save(PAGE)  # returns: it waits for nothing
        assert outcome.ok and outcome.message == SAVING_LINE, outcome
        assert app.runtime.state().mode == Mode.IDLE and app.runtime.state().last_saved == before
        framer = threading.Thread(target=app.frame)
        framer.start()
        framer.join(60)
        assert not framer.is_alive()  # a frame runs while the take is being saved
        assert "Saving the take" in app.status.content
        assert app.loaded.name == take  # nothing re-opened meanwhile
        again = app.save(PAGE)
        assert not again.ok and "still being saved" in again.message
    finally:
        os.kill(recorder, signal.SIGCONT)
        app.arbiter.disconnect(PAGE)
    wait_for(app, lambda s: s.last_saved not in (None, before) and app.loaded.name == s.last_saved, what="it")
    new = app.runtime.state().last_saved
    assert "Saving the take" not in app.status.content
    saved_lines = [m for _, m in app.events.items[told:] if m.startswith("saved '")]
    assert len(saved_lines) == 1 and f"'{new}'" in saved_lines[0]  # told once, with its name
    assert not any("not saved within" in m for _, m in app.events.items[told:])
    wait_for(app, lambda s: s.recording == new, what="the loop to keep the new take selected")


def test_the_consoles_own_save_waits_without_holding_the_lock(console, take):
    app = console
    settle(app)
    take_running(app)
    outcome = app.save()  # a script's Save returns the saved take's line
    assert outcome.ok and outcome.message.startswith("saved '"), outcome
    assert app.loaded.name == app.runtime.state().last_saved
    assert app._lock.acquire(blocking=False)  # released all along
    app._lock.release()
