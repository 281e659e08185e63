"""What a panel of the console may call on the console that hosts it.

Panels (the Library, the push pad, …) receive the console as a :class:`ConsoleHost`, so they
depend on this small protocol and not on :mod:`retouch_console.ui.app`, which imports them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import viser

from retouch_console.backend.runtime import Command, Reply, StateSnapshot
from retouch_console.backend.store import RecordingStore
from retouch_console.robot.config import RobotConfig


@dataclass(frozen=True)
class Outcome:
    """The result of an action: ok, and the one-line message shown for it."""

    ok: bool
    message: str = ""


class ConsoleHost(Protocol):
    """The console as its panels see it. Actions take the acting client's id (None: the server)."""

    config: RobotConfig
    store: RecordingStore
    server: viser.ViserServer
    state: StateSnapshot
    #: The selected recording as shown (None before one is selected).
    loaded: Any
    #: The timeline's time [s] of the recording (where a scrub left it).
    scrub_time: float
    #: The virtual hand holds a target (a drag, a push).
    holding: bool
    recording_names: list[str]

    def act(
        self, action: str, client: int | None, fn: Callable[[], str], *, anyone: bool = False
    ) -> Outcome: ...
    def send(self, command: Command, **kwargs: Any) -> Reply | None: ...
    def send_target(self, unit: str, position: np.ndarray, wxyz: np.ndarray) -> None: ...
    def select(self, name: str, client: int | None = None) -> Outcome: ...
    def lead_with_policy(self, name: str) -> None: ...
    def refresh_recordings(self, client: int | None = None) -> Outcome: ...
    def latest_name(self) -> str: ...
    def scrub(self, t: float, client: int | None = None) -> Outcome: ...
    def play(self, client: int | None = None) -> Outcome: ...
    def stop(self, client: int | None = None) -> Outcome: ...
    def emergency_stop(self, client: int | None = None) -> Outcome: ...
