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


def test_a_read_during_a_write_waits_for_the_write_to_end(board):
    board.begin()  # the writer is inside a write (odd counter) and never finishes
    with pytest.raises(TimeoutError):
        board.read_raw(timeout=0.01)
    board.end()
    board.read_raw(timeout=0.01)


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
