"""Who may act: one connected browser holds control, the others watch and may take it.

The rule is pure state (:class:`ControlArbiter`), so it is tested without a browser. The
console's own Python side (scripts, tests) acts as client ``None`` and is always allowed.
"""

from __future__ import annotations

import threading

from retouch_console.errors import RefusedError


class ControlArbiter:
    """Tracks connected clients and the one holding control; thread-safe.

    The first client to connect holds control; when the holder leaves, the longest-connected
    remaining client gets it. ``take(client)`` hands control to that client at once.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._clients: list[int] = []
        self.holder: int | None = None

    @property
    def clients(self) -> tuple[int, ...]:
        with self._lock:
            return tuple(self._clients)

    def connect(self, client: int) -> None:
        with self._lock:
            if client not in self._clients:
                self._clients.append(client)
            if self.holder is None:
                self.holder = client

    def disconnect(self, client: int) -> None:
        with self._lock:
            if client in self._clients:
                self._clients.remove(client)
            if self.holder == client:
                self.holder = self._clients[0] if self._clients else None

    def take(self, client: int) -> None:
        """Give control to ``client`` (a connected client)."""
        with self._lock:
            if client not in self._clients:
                raise RefusedError(f"client {client} is not connected")
            self.holder = client

    def may_act(self, client: int | None) -> bool:
        """True for the holder and for the console itself (``None``)."""
        return client is None or client == self.holder

    def check(self, client: int | None, action: str) -> None:
        """Raise :class:`RefusedError` unless ``client`` may do ``action`` now."""
        if not self.may_act(client):
            raise RefusedError(f"{action}: client {self.holder} holds control; press 'Take control' first")

    def describe(self, client: int | None) -> str:
        """One line for ``client``'s page: who holds control."""
        if self.holder is None:
            return "nobody holds control"
        if client == self.holder:
            return f"you hold control (client {client})"
        return f"client {self.holder} holds control; you are watching"
