"""What each event of a drag of the hand handle does (drags.py), in every order viser may give."""

from retouch_console.backend.runtime.commands import Mode
from retouch_console.ui.drags import BACK, DRIVE, IGNORE, RELEASE, TELL, Drag, ignored_line, step


def run(events, drag=None):
    """Feed (phase, mode) events to one client's drag; the actions, and the drag after them."""
    actions = []
    for phase, mode in events:
        drag, action = step(drag, phase, mode)
        actions.append(action)
    return actions, drag


def test_a_drag_within_its_mode_drives_then_lets_go():
    actions, drag = run([(phase, Mode.RETOUCH) for phase in ("start", "update", "update", "end")])
    assert actions == [DRIVE, DRIVE, DRIVE, RELEASE]
    assert drag == Drag("editor", Mode.RETOUCH, ended=True)


def test_a_drag_past_its_modes_end_is_told_once_then_silent():
    events = [("start", Mode.RECORD), ("update", Mode.RECORD)] + [("update", Mode.IDLE)] * 20
    actions, drag = run(events + [("end", Mode.IDLE)])
    assert actions[:2] == [DRIVE, DRIVE]
    assert actions[2:].count(TELL) == 1 and actions[2] == TELL
    assert set(actions[3:-1]) == {IGNORE} and actions[-1] == BACK
    assert "record ended during the drag" in ignored_line(drag) and "leader" in ignored_line(drag)


def test_a_drag_into_another_hand_mode_drives_nothing():
    """Its mode ended and another began before a console frame saw it: not that mode's hand."""
    actions, _ = run([("start", Mode.RETOUCH), ("update", Mode.RECORD), ("update", Mode.RECORD)])
    assert actions == [DRIVE, TELL, IGNORE]


def test_an_update_before_its_start_begins_the_drag():
    actions, drag = run([("update", Mode.RETOUCH), ("start", Mode.RETOUCH), ("update", Mode.RETOUCH)])
    assert actions == [DRIVE, DRIVE, DRIVE] and not drag.ended
    actions, _ = run([("update", Mode.IDLE), ("start", Mode.IDLE), ("update", Mode.IDLE)])
    assert actions == [TELL, IGNORE, IGNORE], "one line, not one for the update and one for the start"


def test_a_late_update_after_the_end_of_an_outlived_drag_is_silent():
    late = [("update", Mode.IDLE), ("end", Mode.IDLE), ("update", Mode.IDLE)]
    actions, _ = run([("start", Mode.RETOUCH), *late])
    assert actions == [DRIVE, TELL, BACK, IGNORE]


def test_a_drag_begun_with_no_hand_to_drive_is_told_once():
    actions, drag = run([("start", Mode.PLAY), ("update", Mode.PLAY), ("end", Mode.PLAY)])
    assert actions == [TELL, IGNORE, BACK]
    assert "drives the leader in Record or the editor in ReTouch" in ignored_line(drag)


def test_a_new_drag_after_an_end_in_a_hand_mode_drives():
    events = [("start", Mode.RECORD), ("end", Mode.RECORD), ("update", Mode.RECORD), ("start", Mode.RECORD)]
    actions, drag = run(events)
    assert actions == [DRIVE, RELEASE, DRIVE, DRIVE] and not drag.ended


def test_an_end_without_a_drag_lets_go_only_when_a_hand_is_driven():
    assert step(None, "end", Mode.RECORD) == (None, RELEASE)
    assert step(None, "end", Mode.IDLE) == (None, IGNORE)
