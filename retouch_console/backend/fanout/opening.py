"""Which fan-out a command gets: serial, a local Ray, or a Ray cluster."""

from __future__ import annotations

from retouch_console.backend.fanout.base import Fanout
from retouch_console.backend.fanout.serial import SerialFanout


def open_fanout(workers: int | None = None, address: str | None = None) -> Fanout:
    """Serial without ``workers`` or ``address``; else Ray: a local Ray of ``workers`` CPUs, or
    the running cluster at ``address``. One line when Ray is missing or the address is dead."""
    if workers is None and not address:
        return SerialFanout()
    from retouch_console.backend.fanout.ray_fanout import RayFanout

    return RayFanout(workers, address)
