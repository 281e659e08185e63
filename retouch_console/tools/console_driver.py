"""Driving a running console from a script: a free port, waiting on a condition, a scripted drag,
a recording to work on. Shared by ``bench console`` and the screenshots; the console is reached
only through its action methods, its scene's handle and its store.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable

import numpy as np

from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.tasks.demonstrator import DEMO_NAME
from retouch_console.errors import RetouchError


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait(predicate: Callable[[], bool], timeout: float, what: str) -> None:
    """Poll ``predicate`` every 20 ms until it holds; after ``timeout`` [s], raise RetouchError
    naming ``what`` (a script's one-line failure, never a traceback)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise RetouchError(f"timed out after {timeout:g} s waiting for {what}")


class CircleOperator(threading.Thread):
    """Moves the console's handle in a small horizontal circle at 30 Hz (a scripted drag).

    radius [m], period [s] of one circle. dragging: start dragging whenever the console shows
    the handle (else only after :meth:`drag`); :meth:`let_go` ends the drag as an operator's
    hand leaves the handle, before a button such as Save is pressed.
    """

    def __init__(self, app, radius: float = 0.015, period: float = 3.0, *, dragging: bool = True) -> None:
        super().__init__(daemon=True)
        self.app, self.radius, self.period = app, radius, period
        self.stop_event = threading.Event()
        self.dragging = threading.Event()
        if dragging:
            self.dragging.set()
        self._moving = threading.Lock()  # held while a move is on its way to the console
        self._held = False  # a drag of this operator holds the hand

    def drag(self) -> None:
        """Take the handle (from where it is) and circle it, from the next move on."""
        self.dragging.set()

    def let_go(self) -> None:
        """End the drag; returns once no move is on its way and the drag's end was sent."""
        self.dragging.clear()
        with self._moving:
            if self._held:
                handle = self.app.scene.handle
                self.app.move_hand(handle.position.copy(), handle.wxyz.copy(), phase="end")
                self._held = False

    def run(self) -> None:
        centre = None
        start = time.monotonic()
        while not self.stop_event.wait(1 / 30):
            with self._moving:
                if not self.dragging.is_set() or self.app.scene.handle_unit is None:
                    centre = None
                    continue
                if centre is None:
                    centre, wxyz = self.app.scene.handle.position.copy(), self.app.scene.handle.wxyz.copy()
                    start = time.monotonic()
                phase = 2 * math.pi * (time.monotonic() - start) / self.period
                offset = self.radius * np.array([math.cos(phase) - 1.0, math.sin(phase), 0.0])
                self._held = self.app.move_hand(centre + offset, wxyz).ok or self._held


def ensure_recording(app, seconds: float) -> str:
    """The task's demonstration if the store has it, else the newest recording, else a take of
    ``seconds`` [s] recorded now by a scripted leader drag. (Not simply the newest: in a store
    used before, that is the last run's output, and each run would edit the previous one's.)"""
    infos = app.store.list()
    if any(info.name == DEMO_NAME for info in infos):
        return DEMO_NAME
    readable = [info for info in infos if info.meta is not None]
    if readable:
        return max(readable, key=lambda info: info.meta.created).name
    app.home()
    wait(lambda: app.runtime.state().mode == Mode.IDLE, 30, "home")
    outcome = app.record()
    if not outcome.ok:
        raise RetouchError(f"could not record a take: {outcome.message}")
    time.sleep(seconds)
    outcome = app.save()
    if not outcome.ok:
        raise RetouchError(f"could not save the take: {outcome.message}")
    return app.loaded.name
