"""The serial fan-out: every call in this process, one after the other (the default)."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from typing import Any

from retouch_console.backend.fanout.base import Fanout


class SerialFanout(Fanout):
    """Calls ``fn`` here, in the calls' order."""

    workers = 1

    def completed(
        self, fn: Callable[..., Any], calls: Sequence[tuple], retry: bool = True
    ) -> Iterator[tuple[int, Any]]:
        for index, call in enumerate(calls):
            yield index, fn(*call)
