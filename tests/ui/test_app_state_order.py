"""The console's view of the loop never goes back: a frame that waited while an action ran must
not apply a state older than the one the action left.

Save holds the console's lock until the recorder has saved the take. A frame that read the
state in that window (the loop idle, the take not saved yet) and applied it afterwards took the
save before for a new one: it opened that older take again and selected it in the loop, so the
next Play played it and a Select during that Play was refused (the soak's errors).
"""

import json
import os
import signal
import threading
from pathlib import Path

import numpy as np

from retouch_console.backend.runtime.commands import Mode
from tests.ui.conftest import settle, wait_for
from tests.waiting import wait_until


class WatchedLock:
    """The console's lock, noting which threads are waiting to take it."""

    def __init__(self, lock) -> None:
        self.lock, self.waiting = lock, set()

    def __enter__(self):
        me = threading.get_ident()
        self.waiting.add(me)
        self.lock.acquire()
        self.waiting.discard(me)
        return self

    def __exit__(self, *exc) -> None:
        self.lock.release()


def recorder_pid(app) -> int:
    """The recorder's process (the ledger names the loop's and the recorder's)."""
    pids = json.loads(Path(app.runtime.ledger_path).read_text())["pids"]
    return next(pid for pid in pids if pid != app.runtime.pid)


def test_a_frame_that_waited_on_save_does_not_reopen_the_take_before(console, take):
    app = console
    settle(app)
    assert app.select(take).ok
    before = app.runtime.state().last_saved
    assert before is not None  # the take the stale frame would re-open
    assert app.home().ok
    wait_for(app, lambda s: s.mode == Mode.IDLE, what="home")
    assert app.record().ok
    handle = app.scene.handle
    assert app.move_hand(handle.position + np.array([0.02, 0.0, -0.01]), handle.wxyz).ok
    wait_for(app, lambda s: s.phase == "run" and s.mode_time >= 0.2, what="the take")

    lock = app._lock = WatchedLock(app._lock)
    recorder = recorder_pid(app)
    saved, told = [], len(app.events.items)
    os.kill(recorder, signal.SIGSTOP)  # the take cannot be saved: Save waits, holding the lock
    try:
        saver = threading.Thread(target=lambda: saved.append(app.save()))
        saver.start()
        wait_until(lambda: app.runtime.state().mode == Mode.IDLE, what="Save's Stop")
        assert app.runtime.state().last_saved == before  # the window: stopped, not saved yet
        framer = threading.Thread(target=app.frame)
        framer.start()
        wait_until(lambda: framer.ident in lock.waiting, what="the frame to wait for the lock")
    finally:
        os.kill(recorder, signal.SIGCONT)
    saver.join(60)
    framer.join(60)
    app._lock = lock.lock

    assert saved and saved[0].ok, saved
    new = app.runtime.state().last_saved
    assert new != before and app.loaded.name == new
    assert [m for _, m in app.events.items[told:]] == [saved[0].message]  # the new take's, once
    wait_for(app, lambda s: s.recording == new, what="the loop to keep the new take selected")
