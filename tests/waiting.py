"""Waiting in tests: poll a condition until it holds, with a deadline that is a hang guard only.

A test that sleeps a fixed time and then asserts races the machine: on a busy 2-core machine the
other side (a loop process, a server thread) may not have got there yet. Polling asks for the
condition itself and waits as long as the machine needs, up to a generous deadline.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")

#: Default deadline [s]: long enough for a loaded shared machine, short enough to end a hang.
TIMEOUT_S = 30.0


def wait_until(
    predicate: Callable[[], T],
    timeout: float = TIMEOUT_S,
    what: str = "the condition",
    interval: float = 0.005,
    describe: Callable[[], object] | None = None,
) -> T:
    """Call ``predicate()`` every ``interval`` [s] until it returns something true, and return
    that; after ``timeout`` [s] fail with an AssertionError naming ``what`` (and, if given,
    what ``describe()`` says about the state then). The predicate is asked once more at the
    deadline, so a slow last poll cannot fail a condition that holds."""
    deadline = time.monotonic() + timeout
    while True:
        expired = time.monotonic() >= deadline
        value = predicate()
        if value:
            return value
        if expired:
            said = f" ({describe()})" if describe is not None else ""
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}{said}")
        time.sleep(interval)
