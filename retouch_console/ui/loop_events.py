"""viser's message buffers woken from the event loop's own thread, whoever sends.

viser 1.1.1's ``AsyncMessageBuffer.push`` (every widget or scene update, from any thread) calls
``message_event.set()`` on the caller's thread. ``asyncio.Event.set`` walks the event's waiters
(a deque) while the loop thread adds and removes them: from the console's update thread that
raised "deque mutated during iteration" mid-frame, after the flag was already set but before the
waiter was woken, so that page's sender slept for good (the flag stays set, so no later ``set``
wakes it) and the tab froze until a reload. :func:`make_loop_safe` gives the server's broadcast
buffer and each client's buffer an event whose ``set`` from another thread is handed to the loop
(``call_soon_threadsafe``); on the loop's thread it sets at once, as before.
"""

from __future__ import annotations

import asyncio
import logging

import viser

log = logging.getLogger("retouch_console.ui")


class LoopSafeEvent(asyncio.Event):
    """An ``asyncio.Event`` of ``loop`` whose :meth:`set` may be called from any thread."""

    def __init__(self, loop: asyncio.AbstractEventLoop) -> None:
        super().__init__()
        self.home = loop

    def set(self) -> None:
        try:
            running = asyncio.get_running_loop()
        except RuntimeError:
            running = None
        if running is self.home:
            super().set()
            return
        try:
            self.home.call_soon_threadsafe(super().set)
        except RuntimeError:  # the loop is closed (the server stopped): nobody waits any more
            pass


def _swap(buffer) -> None:
    """Give ``buffer`` a loop-safe message event (on the loop's thread), waking any waiter of the old."""
    old = buffer.message_event
    if isinstance(old, LoopSafeEvent):
        return
    new = LoopSafeEvent(buffer.event_loop)
    if old.is_set():
        asyncio.Event.set(new)
    buffer.message_event = new
    asyncio.Event.set(old)  # a sender asleep on the old event wakes and waits on the new one next


def make_loop_safe(server: viser.ViserServer) -> None:
    """Make every message buffer of ``server`` loop-safe: the broadcast buffer now, and each
    client's as it connects (before its sender starts)."""
    infra = server._websock_server
    loop = server.get_event_loop()
    done = asyncio.run_coroutine_threadsafe(_swap_now(infra._broadcast_buffer), loop)
    done.result(timeout=10.0)
    for state in list(infra._client_state_from_id.values()):
        asyncio.run_coroutine_threadsafe(_swap_now(state.message_buffer), loop).result(timeout=10.0)

    def on_connect(connection) -> None:  # the loop's thread, before the client's senders start
        _swap(connection._state.message_buffer)

    infra.on_client_connect(on_connect)


async def _swap_now(buffer) -> None:
    _swap(buffer)


def is_loop_safe(server: viser.ViserServer) -> bool:
    """True when every message buffer of ``server`` has a loop-safe event (for checks and tests)."""
    infra = server._websock_server
    clients = list(infra._client_state_from_id.values())
    buffers = [infra._broadcast_buffer, *(state.message_buffer for state in clients)]
    return all(isinstance(b.message_event, LoopSafeEvent) for b in buffers)
