"""The emergency stop's own line into the loop: a press never waits, the loop sees it every tick.

Commands travel through a queue the loop drains between ticks, behind whatever was queued
before them, and the console's side sends them from code that may hold locks. The e-stop takes
neither: :meth:`EmergencyLine.press` writes a few bytes into a block of shared memory (no lock,
no system call, no allocation), and the loop looks at the block before every tick and between
two queued commands (:meth:`EmergencyLine.taken`), so a press lands in the next tick whatever
the console, its web server or the command queue are doing.

Layout (one anonymous shared block, made by the console's process before the loop's starts):
bytes 0..7 the press count (uint64, written last), then the latest press's reason (UTF-8,
zero-padded, at most ``REASON_BYTES``). Two presses racing may leave the reason of either: each
is a safe stop, and the count never goes back.
"""

from __future__ import annotations

import ctypes
import multiprocessing as mp

import numpy as np

#: The longest reason a press carries [bytes of UTF-8]; longer ones are cut.
REASON_BYTES = 240


class EmergencyLine:
    """A press counter and its reason in shared memory (picklable only while spawning the loop)."""

    def __init__(self, context=None) -> None:
        ctx = context or mp.get_context("spawn")
        self._block = ctx.RawArray(ctypes.c_uint8, 8 + REASON_BYTES)
        self._bind()

    def _bind(self) -> None:
        raw = np.frombuffer(self._block, dtype=np.uint8)
        self._count = raw[:8].view(np.uint64)
        self._reason = raw[8:]
        self._seen = int(self._count[0])

    def __getstate__(self) -> dict:
        return {"block": self._block}

    def __setstate__(self, state: dict) -> None:
        self._block = state["block"]
        self._bind()

    @property
    def presses(self) -> int:
        """How many times the e-stop was pressed since the line was made."""
        return int(self._count[0])

    def press(self, reason: str = "emergency stop") -> None:
        """Ask for a safe stop now. Never blocks, never raises for any text."""
        data = str(reason).encode("utf-8", "replace")[:REASON_BYTES]
        self._reason[: len(data)] = np.frombuffer(data, dtype=np.uint8)
        self._reason[len(data) :] = 0
        self._count[0] = self._count[0] + np.uint64(1)

    def taken(self) -> str | None:
        """The reason of a press this side has not taken yet (then it is taken), else None.

        The loop's check: one read of the count while nobody pressed (well under a µs).
        """
        count = int(self._count[0])
        if count == self._seen:
            return None
        self._seen = count
        text = bytes(self._reason).rstrip(b"\0").decode("utf-8", "replace")
        return text or "emergency stop"
