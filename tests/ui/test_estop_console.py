"""The e-stop waits for nothing: every lock of the console held, a file read that never ends,
viser's thread pool full, and a watcher's press still stops the loop.

Before, the press went through the console's action path (its lock, then the command queue):
a watcher loading a large recording during Play delayed the safe stop by seconds, and a FIFO
in the data folder blocked it for as long as the read waited.
"""

from __future__ import annotations

import os
import threading
import time

import pytest

from retouch_console.backend.runtime.commands import Mode
from retouch_console.ui.access import guard_of
from tests.ui.conftest import record_take, running_console, settle, wait_for
from tests.ui.test_fuzz import Client
from tests.waiting import wait_until

pytestmark = pytest.mark.slow


def every_lock(app) -> list:
    """Every lock the console and its parts hold while they work."""
    return [
        app._lock, app._folder_lock, app.scene._lock, app.plots._lock, app.arbiter._lock,
        app.force_arrows._lock, guard_of(app.server)._lock,
    ]  # fmt: skip


class Stalled:
    """A thread that takes every lock, then reads a FIFO nobody writes (it waits until released)."""

    def __init__(self, app, fifo: str) -> None:
        self.locks, self.fifo = every_lock(app), fifo
        self.holding = threading.Event()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        assert self.holding.wait(30)

    def _run(self) -> None:
        for lock in self.locks:
            lock.acquire()
        self.holding.set()
        try:
            with open(self.fifo, "rb") as stream:  # blocks until a writer opens it
                stream.read()
        finally:
            for lock in reversed(self.locks):
                lock.release()

    def all_held(self) -> bool:
        free = [lock for lock in self.locks if lock.acquire(blocking=False)]
        for lock in free:
            lock.release()
        return not free and self.thread.is_alive()

    def release(self) -> None:
        with open(self.fifo, "wb"):
            pass
        self.thread.join(30)
        assert not self.thread.is_alive()


def test_a_watchers_estop_stops_the_loop_while_the_console_is_stuck(tmp_path):
    with running_console(tmp_path / "data", paced=False) as app:
        record_take(app, seconds=0.5)
        port = app.server.get_port()
        holder = Client(port)
        wait_until(lambda: len(app.arbiter.clients) == 1, what="the holder")
        watcher = Client(port)
        wait_until(lambda: len(app.arbiter.clients) == 2, what="the watcher")
        watcher_id = app.arbiter.clients[1]
        assert app.select(app.latest_name()).ok and app.play().ok
        wait_for(app, lambda s: s.mode == Mode.PLAY, what="the play")
        os.mkfifo(fifo := str(tmp_path / "zz.h5"))
        pool = app.server.gui._thread_executor
        release = threading.Event()
        busy = [pool.submit(release.wait, 120) for _ in range(64)]  # every worker waits
        stalled = Stalled(app, fifo)
        try:
            assert app.runtime.state().safety.state == "ok"
            pressed = time.monotonic()
            watcher.send(
                {"type": "GuiUpdateMessage", "uuid": app.estop._impl.uuid, "updates": {"value": True}}
            )
            wait_until(lambda: app.runtime.state().safety.state != "ok", what="the safe stop")
            took = time.monotonic() - pressed
            assert stalled.all_held()  # it stopped while the console could do nothing
            state = app.runtime.state()
            assert state.safety.reason == f"emergency stop by client {watcher_id}"
            print(f"\ne-stop, every lock held, a FIFO read, the pool full: stopped in {took * 1e3:.1f} ms")
        finally:
            stalled.release()
            release.set()
            for future in busy:
                future.result(60)
        # the console carries on: it tells the safe stop, and resets
        wait_for(app, lambda s: any("emergency stop" in m for _, m in app.events.items), what="the notice")
        settle(app)
        # the e-stop key (Shift+Space), pressed by the holder's page while the console is stuck again
        stalled = Stalled(app, fifo)
        try:
            holder.send({"type": "CommandTriggerMessage", "uuid": app.push_pad.estop_command._impl.uuid})
            wait_until(lambda: app.runtime.state().safety.state != "ok", what="the e-stop key's stop")
            assert stalled.all_held()
        finally:
            stalled.release()
        settle(app)
        holder.close()
        watcher.close()
