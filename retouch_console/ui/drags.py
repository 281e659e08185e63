"""The hand handle's drags, and a drag that outlives the mode it drives.

A browser drags the handle as a gesture: viser reports its "start", an "update" per pointer
move and its "end". The operator may still hold it when the mode it drives ends (Stop, the
recording's end in ReTouch, a safe stop, a Record refused when the hand took hold). The rest of
such a drag drives nothing and is no error: it is ignored, told once (:data:`TELL`), and the
handle goes back to the arm's hand. Each drag is one :class:`Drag` per client; :func:`step`
says what one event of it does, from the drag so far and the mode running now.

viser runs the console's callbacks in a thread pool, so a drag's events may arrive out of
order: an update before its start is a drag's first event, and an update after the end of a
drag that outlived its mode is ignored without a word.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from retouch_console.backend.runtime import Mode

#: What a drag's event does: set the hand's target; let go of the hand; ignore it and say why
#: (the drag's first event after its mode ended); ignore it, putting the handle back at the
#: arm's hand (the end of such a drag); ignore it.
DRIVE, RELEASE, TELL, BACK, IGNORE = "drive", "release", "tell", "back", "ignore"


@dataclass(frozen=True)
class Drag:
    """One client's drag of the handle.

    unit: the unit it drives (None: it began while no mode had a hand to drive); mode: the mode
    it began in; told: its one message was given; ended: its end arrived.
    """

    unit: str | None
    mode: Mode
    told: bool = False
    ended: bool = False


def outlived(drag: Drag, mode: Mode) -> bool:
    """The drag drives nothing in ``mode``: it began in a mode that has ended since, or while no
    mode had a hand to drive."""
    return drag.unit is None or drag.unit != mode.hand_unit


def step(drag: Drag | None, phase: str, mode: Mode) -> tuple[Drag | None, str]:
    """(the client's drag after this event, what the event does), for an event of ``phase``
    ("start", "update" or "end") while ``mode`` runs; ``drag``: the client's drag so far (None:
    it has none)."""
    if phase == "end":
        if drag is None or drag.ended:  # an end without its drag: let go if a hand is driven
            return drag, IGNORE if mode.hand_unit is None else RELEASE
        # the end of a drag that outlived its mode: that mode's end let go already
        return replace(drag, ended=True), BACK if outlived(drag, mode) else RELEASE
    if drag is None or (drag.ended and (phase == "start" or not outlived(drag, mode))):
        drag = Drag(mode.hand_unit, mode)  # a new drag (an update first: its start comes late)
    elif drag.ended:
        return drag, IGNORE  # a late update of a drag that ended after its mode had
    if not outlived(drag, mode):
        return drag, DRIVE
    if drag.told:
        return drag, IGNORE
    return replace(drag, told=True), TELL


def ignored_line(drag: Drag) -> str:
    """The one line that says a drag drives nothing any more, and why."""
    if drag.unit is None:
        return "the hand handle drives the leader in Record or the editor in ReTouch: this drag moves nothing"
    return (
        f"{drag.mode} ended during the drag: the rest of it moves nothing"
        f" (the handle is back at the {drag.unit}'s hand)"
    )
