"""Takes off the loop: the row ring, and the recorder process that journals and saves them."""

import numpy as np
import pytest
from waiting import wait_until

from retouch_console.backend.control import CommandValues, TickResult, UnitResponse
from retouch_console.backend.runtime.recorder import RING_ROWS, Recorder, RowRing, may_hold_items


def tick_result(n: int, value: float, units: tuple[str, ...]) -> TickResult:
    """A tick's result whose every value is ``value``, for ``units`` of ``n`` joints."""
    row = np.full(n, float(value))
    responses = {u: UnitResponse(row, row, row) for u in units}
    return TickResult({u: row for u in units}, responses, CommandValues(row, row, row))


def wait_for_saves(recorder: Recorder, count: int) -> list[tuple]:
    """The recorder's replies up to its ``count``-th "saved" one."""
    replies: list[tuple] = []
    wait_until(
        lambda: replies.extend(recorder.poll()) or sum(r[0] == "saved" for r in replies) == count,
        60.0,
        f"{count} takes to be saved",
    )
    return replies


def test_ring_keeps_rows_in_order_across_the_wrap_and_counts_drops():
    ring = RowRing(create=True)
    try:
        part = np.arange(3.0)
        for k in range(RING_ROWS - 2):
            ring.push([part + k], k * 0.5)
        ring.pop_take(4)
        for k in range(5):  # wraps round the end of the block
            ring.push([part + 100 + k], 100.0 + k)
        rows = ring.pop_take(4)
        assert rows[:, 0].tolist() == [100.0, 101.0, 102.0, 103.0, 104.0]
        assert np.array_equal(rows[2, 1:], [102.0, 103.0, 104.0])
        for k in range(RING_ROWS + 3):
            ring.push([part], float(k))
        assert ring.dropped == 3 and ring.pop_take(4).shape == (RING_ROWS, 4)
    finally:
        ring.close()
        ring.shm.unlink()


def test_a_row_of_parts_of_a_known_width_is_the_same_row():
    ring = RowRing(create=True)
    try:
        parts = [np.arange(3.0), np.arange(3.0, 5.0)]
        ring.push(parts, 1.0, (9.0,))
        ring.push(parts, 2.0, (9.0,), parts_width=5)
        rows = ring.pop_take(7)
        assert rows[0].tolist() == [1.0, 0.0, 1.0, 2.0, 3.0, 4.0, 9.0]
        assert np.array_equal(rows[1, 1:], rows[0, 1:])
    finally:
        ring.close()
        ring.shm.unlink()


def test_a_queue_is_looked_into_only_once_something_was_put():
    import multiprocessing as mp

    q = mp.get_context("spawn").Queue()
    try:
        assert not may_hold_items(q)
        q.put("command")
        assert may_hold_items(q)
        assert q.get(timeout=5.0) == "command"
        assert not may_hold_items(q)
    finally:
        q.close()
        q.join_thread()


@pytest.mark.slow
def test_recorder_process_saves_a_take_through_the_store(config, tmp_path):
    from retouch_console.backend.store import RecordingMeta, RecordingStore

    recorder = Recorder(str(tmp_path))
    try:
        meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral")
        take = recorder.begin_take(meta, ("follower", "leader"), config.joint_names, 500.0)
        n = config.n_joints
        for k in range(300):
            row = np.full(n, float(k))
            responses = {u: UnitResponse(row, row * 2, row * 3) for u in ("leader", "follower")}
            result = TickResult(
                {"leader": row * 4, "follower": row * 5}, responses, CommandValues(row, row, row)
            )
            take.append_tick(k * 0.002, result)
        assert take.finish() is None  # the name comes later, the loop never waits
        replies = wait_until(recorder.poll, 60.0, "the recorder to save the take")
        kind, ident, name = replies[0]
        assert kind == "saved" and ident == take.ident
    finally:
        recorder.close()
    rec = RecordingStore(tmp_path).load(name)
    assert rec.n_samples == 300
    assert np.array_equal(rec.units["follower"].torque_ref[:, 0], 5.0 * np.arange(300))
    assert np.array_equal(rec.units["leader"].reaction_torque[:, 0], 3.0 * np.arange(300))


@pytest.mark.slow
def test_recorder_process_keeps_alpha_per_tick_and_marks_a_safe_stop(config, tmp_path):
    from retouch_console.backend.store import RecordingMeta, RecordingStore

    recorder = Recorder(str(tmp_path))
    try:
        meta = RecordingMeta(robot=config.name, backend="simulation", controller="retouch", alpha=0.3)
        units = ("leader", "follower", "editor")
        take = recorder.begin_take(meta, units, config.joint_names, 500.0, scalars=("alpha",))
        row = np.ones(config.n_joints)
        responses = {u: UnitResponse(row, row, row) for u in units}
        result = TickResult({"follower": row, "editor": row}, responses, CommandValues(row, row, row))
        for k in range(200):
            take.append_tick(k * 0.002, result, (0.3 if k < 150 else 0.7,))
        take.finish("follower: torque over the limit")
        replies = wait_until(recorder.poll, 60.0, "the recorder to save the take")
        kind, _, name = replies[0]
        assert kind == "saved", replies
    finally:
        recorder.close()
    rec = RecordingStore(tmp_path).load(name)
    np.testing.assert_array_equal(rec.alpha, [0.3] * 150 + [0.7] * 50)
    assert rec.meta.incomplete and rec.meta.outcome == "safe stop: follower: torque over the limit"
    np.testing.assert_array_equal(rec.units["editor"].torque_ref, 1.0)


@pytest.mark.slow
def test_a_save_waiting_for_its_camera_file_does_not_hold_up_the_next_takes_rows(config, tmp_path):
    """A take's save waits for its camera file (a camera process still drawing, or stuck); the
    next take's rows go on into its journal meanwhile, more of them than the ring holds, and
    the saves arrive in the order the takes finished."""
    from retouch_console.backend.store import RecordingMeta, RecordingStore
    from retouch_console.backend.store.camera_file import CameraFileWriter

    camera_file = tmp_path / ".takes" / "stuck.cameras.h5"
    camera_file.parent.mkdir(parents=True)
    drawing = CameraFileWriter(camera_file, ("front",), (8, 8, 3), 30.0)  # being written: locked
    recorder = Recorder(str(tmp_path))
    n = config.n_joints
    meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral")
    units = ("leader", "follower")
    try:
        first = recorder.begin_take(meta, units, config.joint_names, 500.0, cameras=camera_file)
        for k in range(10):
            first.append_tick(k * 0.002, tick_result(n, k, units))
        first.finish()  # its save now waits for the camera file
        second = recorder.begin_take(meta, units, config.joint_names, 500.0)
        rows = RING_ROWS + 2000
        header = recorder.ring.header
        for k in range(rows):  # more than the ring holds: only a recorder that drains takes them
            if k % 100 == 0:
                # Near full, wait for the recorder (a hang guard: its process may still be
                # starting on a busy machine). Before, stuck in the first save, it drained nothing.
                wait_until(lambda: int(header[0] - header[1]) < RING_ROWS - 200, what="the recorder to drain")
            second.append_tick(k * 0.002, tick_result(n, k, units))
        second.finish()
        assert recorder.ring.dropped == 0
        assert recorder.poll() == []  # the second save waits behind the first: in order
        drawing.append(0.0, {"front": np.zeros((8, 8, 3), np.uint8)})
        drawing.close()  # the camera process finishes the file: both saves go on
        replies = wait_for_saves(recorder, 2)
    finally:
        drawing.close()  # (a no-op once closed)
        recorder.close()
    saved = [r for r in replies if r[0] == "saved"]
    assert [r[1] for r in saved] == [first.ident, second.ident], replies
    store = RecordingStore(tmp_path)
    assert store.load(saved[0][2]).n_samples == 10
    later = store.load(saved[1][2])
    assert later.n_samples == rows
    assert np.array_equal(later.units["follower"].torque_ref[:, 0], np.arange(rows, dtype=float))


def test_each_take_gets_its_own_rows_whenever_the_recorder_reads_them(config, tmp_path):
    """The loop may begin a take, and push its rows, before the recorder has read the last
    take's end (here: all of it before the recorder process has even started): every row still
    lands in its own take, and an aborted take's rows in none."""
    from retouch_console.backend.store import RecordingMeta, RecordingStore

    recorder = Recorder(str(tmp_path))
    n = config.n_joints
    meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral")
    units = ("leader", "follower")

    def take_of(rows: int, start: float):
        take = recorder.begin_take(meta, units, config.joint_names, 500.0)
        for k in range(rows):
            take.append_tick(k * 0.002, tick_result(n, start + k, units))
        return take

    try:
        take_of(10, 0.0).finish()
        take_of(5, 100.0).abort()
        take_of(7, 200.0).finish()
        replies = wait_for_saves(recorder, 2)
    finally:
        recorder.close()
    store = RecordingStore(tmp_path)
    first, last = (store.load(r[2]) for r in replies if r[0] == "saved")
    assert first.units["leader"].angle[:, 0].tolist() == [float(k) for k in range(10)]
    assert last.units["leader"].angle[:, 0].tolist() == [200.0 + k for k in range(7)]


def test_a_take_pops_its_own_rows_past_an_earlier_takes_and_before_a_later_takes():
    ring = RowRing(create=True)
    try:
        for take, values in ((1, (1.0, 2.0)), (2, (3.0, 4.0, 5.0)), (3, (6.0,))):
            for value in values:
                ring.push([np.full(2, value)], value, take=take)
        assert ring.pop_take(3, 2)[:, 0].tolist() == [3.0, 4.0, 5.0]  # take 1's rows dropped
        assert ring.pop_take(3, 2).shape == (0, 3)
        assert ring.pop_take(3, 4).shape == (0, 3)  # take 3's row is no later take's: dropped
        ring.push([np.full(2, 7.0)], 7.0, take=5)
        assert ring.pop_take(3, 4).shape == (0, 3)  # a later take's row stays
        assert ring.pop_take(3, 5)[:, 0].tolist() == [7.0]
    finally:
        ring.close()
        ring.shm.unlink()
