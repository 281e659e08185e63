"""The shared-memory state board: what is written is read back whole, never half-written."""

import numpy as np
import pytest

from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.state import StateBoard, board_fields, snapshot


@pytest.fixture
def board():
    b = StateBoard(8, 13, create=True)
    yield b
    b.close()
    b.unlink()


def test_written_fields_are_read_back(board):
    board.begin()
    board.views["scalars"][:3] = (1.5, 0.5, 0.25)
    board.views["follower/present"][:] = (1, 1)
    board.views["follower/values"][2] = np.arange(8)
    board.write_text({"mode": "record", "safety": "ok", "replies": [[3, False, "no"]]})
    board.end()
    arrays, text = board.read_raw()
    snap = snapshot(arrays, text, running=True)
    assert snap.time == 1.5 and snap.mode_time == 0.5 and snap.mode == Mode.RECORD
    assert np.array_equal(snap.units["follower"].reaction_torque, np.arange(8))
    assert "leader" not in snap.units
    assert snap.replies[0].id == 3 and not snap.replies[0].ok and snap.replies[0].message == "no"


def test_a_reader_attached_by_name_sees_the_writer(board):
    reader = StateBoard(8, 13, name=board.name)
    board.begin()
    board.views["stats"][0] = 499.5
    board.end()
    arrays, _ = reader.read_raw()
    assert arrays["stats"][0] == 499.5
    reader.close()


def test_a_writer_stalled_inside_a_publish_does_not_hold_readers_up(board):
    board.begin()
    board.views["scalars"][0] = 1.0
    board.write_text({"mode": "play"})
    board.end()
    # The next publish stops half-way (its process descheduled with the slot's counter odd).
    board.begin()
    board.views["scalars"][0] = 2.0
    k = (int(board._newest[0]) + 1) % len(board._slots)
    board._seq[k] += 1  # what end() does first, and the writer stops there
    board._slots[k][0][:] = 99.0  # the slot half rewritten
    arrays, text = board.read_raw(timeout=0.01)
    assert arrays["scalars"][0] == 1.0 and text["mode"] == "play"  # the last complete publish
    board._seq[k] -= 1
    board.end()  # the writer runs again and finishes the publish
    arrays, text = board.read_raw(timeout=0.01)
    assert arrays["scalars"][0] == 2.0 and text["mode"] == "play"


def test_a_reader_lapped_by_the_writer_retries_and_then_says_so(board):
    k = int(board._newest[0])
    board._seq[k] += 1  # the slot readers are pointed at is being written, and stays so
    with pytest.raises(TimeoutError):
        board.read_raw(timeout=0.01)
    board._seq[k] += 1
    board.read_raw(timeout=0.01)


def test_fields_not_rewritten_in_a_tick_keep_their_values_in_both_slots(board):
    board.begin()
    board.views["follower/hand"][:] = (0.1, 0.2, 0.3)  # written on scene ticks only
    board.write_text({"mode": "record"})
    board.end()
    for tick in range(3):  # the next ticks write other fields only, alternating slots
        board.begin()
        board.views["scalars"][0] = float(tick)
        board.end()
        arrays, text = board.read_raw()
        assert np.array_equal(arrays["follower/hand"], (0.1, 0.2, 0.3)) and text["mode"] == "record"
        assert arrays["scalars"][0] == float(tick)


def test_copies_do_not_change_when_the_board_does(board):
    arrays, _ = board.read_raw()
    board.begin()
    board.views["scalars"][0] = 7.0
    board.end()
    assert arrays["scalars"][0] == 0.0


def test_layout_has_every_unit():
    fields = board_fields(8, 13)
    for unit in ("leader", "follower", "editor"):
        assert fields[f"{unit}/links_pos"] == (13, 3)
