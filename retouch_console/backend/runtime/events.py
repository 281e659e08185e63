"""What happened in the loop, as numbered, typed events: what a reader acts on.

The state's ``message`` is a line for people, and its words may change. What a reader decides
on (a take saved, a refusal no reply answers, a safe stop) is published as a :class:`LoopEvent`
in the state's ``events``: the last :data:`EVENTS_KEPT`, numbered from 1 in the order they
happened, so that a reader that polls tells which it has seen, and whether it missed some. A
command's reply carries the events that command made (``Reply.events``).

An event is made only when something happens (a mode starts, a take ends), never per tick. It
crosses the process boundary in the state board's JSON region as a row (:meth:`LoopEvent.row`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

#: Events the state carries (the newest): a reader that polls at 30 Hz sees every one.
EVENTS_KEPT = 16


class EventKind(StrEnum):
    """What happened; a ``str``, so a row of JSON carries it as its value.

    The fields each kind fills (the others are ""): see :class:`LoopEvent`.
    """

    #: name: the recording the take was saved as
    TAKE_SAVED = "take saved"
    #: reason: why (its journal failed: what reached the disk is kept for recovery)
    TAKE_NOT_SAVED = "take not saved"
    #: a take that ended is being written by the recorder; mode: the mode it was taken in. Its
    #: TAKE_SAVED (or TAKE_NOT_SAVED) comes later
    SAVING = "saving"
    #: reason: why a take was dropped unsaved (a segment edit stopped before its segment, or cut
    #: short by a safe stop; a take that ended before its first row)
    TAKE_DISCARDED = "take discarded"
    #: a refusal that no reply tells (a fire-and-forget command, a mode the loop refused when its
    #: ease-in ended or the leader took hold); name: what was refused (a command's class, a
    #: mode), reason: why. A command whose reply is waited for is refused by that reply instead
    REFUSED = "refused"
    #: reason: the cause; name: the take so far, when it was saved at once (else its TAKE_SAVED
    #: comes later, or TAKE_NOT_SAVED / TAKE_DISCARDED comes with it)
    SAFE_STOP = "safe stop"
    #: a finished safe stop was cleared: the units hold where they are, idle
    SAFETY_RESET = "safety reset"
    #: the mode or its phase changed; mode: the mode, name: its phase (a ``Phase`` value)
    PHASE = "phase changed"
    #: Record waits: the take starts when the unit ``name`` (the leader) is held; both arms
    #: hold still until then
    WAITING = "waiting"


@dataclass(frozen=True)
class LoopEvent:
    """One thing that happened in the loop.

    number: its place in the loop's events (1, 2, …; never reused while the loop runs). kind:
    what happened. name, reason, mode: as the kind says (:class:`EventKind`). text: the line
    said with it, for people (a reader shows it, never parses it).
    """

    number: int
    kind: EventKind
    name: str = ""
    reason: str = ""
    mode: str = ""
    text: str = ""

    def row(self) -> list:
        """The event as a JSON row (the state board's text region)."""
        return [self.number, str(self.kind), self.name, self.reason, self.mode, self.text]

    @classmethod
    def from_row(cls, row: Sequence) -> LoopEvent | None:
        """The event of a :meth:`row`; None for a row that names no known kind."""
        try:
            number, kind, name, reason, mode, text = row
            return cls(int(number), EventKind(kind), str(name), str(reason), str(mode), str(text))
        except (TypeError, ValueError):
            return None


def events_of(rows) -> tuple[LoopEvent, ...]:
    """The events of JSON rows (those that name no known kind are left out)."""
    events = (LoopEvent.from_row(row) for row in rows or ())
    return tuple(e for e in events if e is not None)


class EventLog:
    """The loop's events, numbered as they are added; the newest :data:`EVENTS_KEPT` are kept."""

    def __init__(self, kept: int = EVENTS_KEPT) -> None:
        self.kept = kept
        self.number = 0  #: the newest event's number (0 before the first)
        self.events: tuple[LoopEvent, ...] = ()

    def add(
        self, kind: EventKind, *, name: str = "", reason: str = "", mode: str = "", text: str = ""
    ) -> LoopEvent:
        """Number and keep a new event (the oldest kept goes once :attr:`kept` are)."""
        self.number += 1
        event = LoopEvent(self.number, kind, str(name), str(reason), str(mode), text)
        self.events = (*self.events[-(self.kept - 1) :], event) if self.kept > 1 else (event,)
        return event

    @property
    def newest(self) -> LoopEvent | None:
        return self.events[-1] if self.events else None

    def since(self, number: int) -> tuple[LoopEvent, ...]:
        """The kept events after event ``number``."""
        return tuple(e for e in self.events if e.number > number)

    def rows(self) -> list[list]:
        return [e.row() for e in self.events]
