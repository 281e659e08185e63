"""The loop's publisher: the values at every tick, the scene (link poses, hands) a part per tick."""

import numpy as np
import pytest

from retouch_console.backend.runtime import RuntimeOptions, SetHandTarget, SetMode
from retouch_console.backend.runtime.state import UNITS, StateBoard, snapshot
from retouch_console.backend.runtime.timing import LoopClock
from retouch_console.backend.runtime.worker import SCENE_EVERY, Publisher, build_engine


@pytest.fixture
def published(tmp_path):
    engine = build_engine(RuntimeOptions(data_root=str(tmp_path), paced=False))
    board = StateBoard(engine.n, len(engine.config.links), create=True)
    clock = LoopClock(engine.period, paced=False)
    yield engine, board, clock, Publisher(board, engine, clock, fifo=False)
    engine.stop()
    board.close()
    board.unlink()


def state(board):
    return snapshot(*board.read_raw(), running=True)


def test_the_first_publish_has_the_whole_scene_and_every_part_follows_within_a_cycle(published):
    engine, board, clock, publisher = published
    publisher.publish()  # before the first tick (the loop's process does so, then reports ready)
    first = state(board)
    for unit in UNITS:
        positions, quats = engine.arms[unit].link_poses()
        assert np.array_equal(first.link_poses[unit][0], positions)
        assert np.array_equal(first.link_poses[unit][1], quats)
        assert np.array_equal(first.hands[unit], engine.arms[unit].hand_pose()[0])
    engine.handle(SetMode("record"))
    engine.handle(SetHandTarget("leader", first.hands["leader"] + np.array([0.0, 0.0, 0.05])))
    for _ in range(30):  # the hand pulls the leader up: every arm moves
        clock.wait()
        engine.tick()
        publisher.publish()
        clock.done()
    for _ in range(SCENE_EVERY):  # every part is rewritten once more, with no tick between
        clock.wait()
        publisher.publish()
        clock.done()
    last = state(board)
    for unit in UNITS:
        positions, _ = engine.arms[unit].link_poses()
        assert np.array_equal(last.link_poses[unit][0], positions)
        assert np.array_equal(last.units[unit].angle, engine.values[unit].angle)  # every tick
    assert not np.array_equal(last.link_poses["leader"][0], first.link_poses["leader"][0])
    assert last.hand_targets["leader"] is not None and last.mode == "record"
