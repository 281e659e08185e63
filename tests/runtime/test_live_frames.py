"""The console's live camera frame: the newest instant asked for, not a backlog drawn in order;
stamped in the take's time and wall-clock time (its age known); and live frames never take the
room a take's first frame needs. The camera process's consumer is stepped by hand here."""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading

import h5py
import numpy as np
import pytest

from retouch_console.backend.runtime import cameras as c
from retouch_console.backend.runtime.cameras import (
    LIVE_SLOTS,
    CameraFeed,
    FrameBoard,
    FrameConsumer,
    FrameRing,
)

SHAPE = (4, 6, 3)
RATE = 30.0


class _Source:
    """A fake camera: its image's value is qpos[0]; counts what it drew."""

    names = ("front",)

    def __init__(self) -> None:
        self.drawn: list[int] = []

    def render(self, qpos):
        self.drawn.append(int(qpos[0]))
        return {"front": np.full(SHAPE, int(qpos[0]) % 256, np.uint8)}

    def close(self):
        pass


@pytest.fixture
def cams(tmp_path):
    """(ring, feed (paced: a console), consumer with a fake source, board)."""
    from retouch_console.backend.store.camera_file import CameraFileWriter

    ring = FrameRing(mp.RawArray("d", FrameRing.size(1)), 1)
    board = FrameBoard(("front",), SHAPE, create=True)
    path_of = lambda take: tmp_path / f"take-{take}.cameras.h5"  # noqa: E731
    consumer = FrameConsumer(
        ring,
        _Source,
        lambda path, names: CameraFileWriter(path, names, SHAPE, RATE),
        path_of,
        ("front",),
        board,
        queue.Queue(),
        threading.Event(),
    )
    consumer.source = _Source()  # what run() makes first
    feed = CameraFeed(ring, RATE, True, path_of, lambda: True, queue.Queue())
    yield ring, feed, consumer, board
    consumer._close_file()
    board.close()
    board.unlink()


def _live_instants(feed, count: int, start: int = 0) -> None:
    """``count`` camera instants outside a take, the scene moving between them (qpos[0] = 10·k)."""
    for k in range(start, start + count):
        feed.tick(k / RATE, 0.0, np.array([10.0 * (k + 1)]))


def _drain(consumer) -> None:
    while consumer.step():
        pass


def test_the_live_view_draws_the_newest_instant_not_a_backlog(cams):
    ring, feed, consumer, board = cams
    _live_instants(feed, 6)  # the camera process is behind: nothing drawn yet
    assert ring.pending() == LIVE_SLOTS  # live frames stop at half the ring
    _drain(consumer)
    # before: every queued instant was drawn in order, the view showing each late
    assert consumer.source.drawn == [10 * LIVE_SLOTS]
    frame = board.read_frame("front")
    assert int(frame.image[0, 0, 0]) == 10 * LIVE_SLOTS and frame.take_time is None


def test_a_takes_first_frame_finds_room_behind_live_frames(cams):
    ring, feed, consumer, board = cams
    _live_instants(feed, 12)  # before: 8 live requests filled the ring
    path = feed.begin_take(12 / RATE, np.array([999.0]))
    assert path is not None and ring.dropped == 0  # the take's frame at t = 0 is in the ring
    _drain(consumer)
    assert 999 in consumer.source.drawn
    feed.end_take()
    _drain(consumer)
    consumer._close_file()
    with h5py.File(path, "r") as f:
        assert f["cameras/front/time"][0] == 0.0  # the take's first frame is of its first instant


def test_the_live_frame_is_stamped_in_take_and_wall_time(cams):
    ring, feed, consumer, board = cams
    ring.header[c._BEGUN] = 1  # take 1 begun (as the feed's begin_take says it)
    ring.push(100.0, 1, 2.5, np.array([7.0]), wall=1_700_000_000.25)
    _drain(consumer)
    frame = board.read_frame("front")
    assert frame.loop_time == 100.0 and frame.take_time == 2.5 and frame.wall_time == 1_700_000_000.25
    assert frame.age(now=1_700_000_010.0) == pytest.approx(9.75)
    assert board.read("front")[0] == 100.0  # the old reader: loop time, as before
