"""The runtime: the control loop, its process boundary and shared state, the safety monitor.

The console talks to the loop only through this door (:class:`Runtime`): commands in
(:mod:`.commands`), state snapshots out (:mod:`.state`), what happened as typed events in them
(:mod:`.events`: a reader acts on their kinds; the state's message is for people). Headless
commands and tests may run the same loop in their own process with
:class:`~retouch_console.backend.runtime.engine.Engine`.
"""

from retouch_console.backend.runtime.commands import (
    Command,
    EmergencyStop,
    Mode,
    ResetSafety,
    SelectPolicy,
    SelectRecording,
    SetAlpha,
    SetHandTarget,
    SetMode,
    SetSegment,
    SetSpeed,
    Stop,
)
from retouch_console.backend.runtime.door import Runtime, RuntimeOptions
from retouch_console.backend.runtime.events import EventKind, LoopEvent
from retouch_console.backend.runtime.state import (
    CommandState,
    HandTarget,
    LoopStats,
    Phase,
    Reply,
    SafetyState,
    StateSnapshot,
    UnitState,
)

__all__ = [
    "Command",
    "CommandState",
    "EmergencyStop",
    "EventKind",
    "HandTarget",
    "LoopEvent",
    "LoopStats",
    "Mode",
    "Phase",
    "Reply",
    "ResetSafety",
    "Runtime",
    "RuntimeOptions",
    "SafetyState",
    "SelectPolicy",
    "SelectRecording",
    "SetAlpha",
    "SetHandTarget",
    "SetMode",
    "SetSegment",
    "SetSpeed",
    "StateSnapshot",
    "Stop",
    "UnitState",
]
