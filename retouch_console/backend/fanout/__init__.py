"""The fan-out room: independent calls (trials, edits) run serially or as Ray tasks.

Its door is :func:`open_fanout`; callers hand it a module-level function and a list of argument
tuples (:meth:`Fanout.map`, :meth:`Fanout.in_order`, :meth:`Fanout.completed`) and get the
results by index, so where a call ran never changes what a command prints.
"""

from __future__ import annotations

from retouch_console.backend.fanout.base import Fanout
from retouch_console.backend.fanout.flags import add_fanout_arguments, fanout_of_flags
from retouch_console.backend.fanout.opening import open_fanout
from retouch_console.backend.fanout.serial import SerialFanout

__all__ = ["Fanout", "SerialFanout", "add_fanout_arguments", "fanout_of_flags", "open_fanout"]
