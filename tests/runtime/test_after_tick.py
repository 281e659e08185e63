"""The simulated world stepping in its own thread gives what a step inside the tick gives."""

import numpy as np
import pytest
from runtime_helpers import make_engine, sideways_script

from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.after_tick import AfterTickThread, after_tick_thread
from retouch_console.backend.runtime.commands import Mode


def record_with_a_moving_hand(engine, after, ticks=600):
    """The loop's order (commands, tick, publish, the world's step): a take pushed sideways by the
    leader's hand, a new hand target every 17 ticks; every arm's state and reading per tick."""
    engine.handle(c.SetMode(Mode.RECORD))
    leader = engine.arms["leader"]
    start = leader.hand_pose()[0]
    trace = []
    for k in range(ticks):
        if after is not None:
            after.settle()
        if k % 17 == 0:
            engine.handle(c.SetHandTarget("leader", tuple(start + [0.0, 0.0002 * k, 0.0])))
        engine.tick()
        trace.append(np.concatenate([engine.values[u].torque_ref for u in engine.arms]))
        if after is not None:
            after.start()
    if after is not None:
        after.settle()
    state = np.concatenate([np.concatenate([a.data.qpos, a.data.qvel]) for a in engine.arms.values()])
    return np.array(trace), state


def test_the_world_in_its_thread_steps_to_the_bit_what_the_tick_stepped(config, params, store):
    inline = make_engine(config, params, store)
    threaded = make_engine(config, params, store)
    after = after_tick_thread(threaded.rig)
    try:
        expected = record_with_a_moving_hand(inline, None)
        got = record_with_a_moving_hand(threaded, after)
        assert after.steps == 600
    finally:
        after.close()
        inline.discard("test over")
        threaded.discard("test over")
    assert np.array_equal(expected[0], got[0])
    assert np.array_equal(expected[1], got[1])
    assert np.abs(expected[1]).max() > 0.0  # the arms moved: the comparison compares something
    p50, p99, _ = after.cpu_percentiles()
    assert 0.0 < p50 <= p99


def test_a_reader_waits_for_the_step_and_an_unstarted_step_runs_where_it_is_read(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    leader, follower = engine.arms["leader"], engine.arms["follower"]
    engine.rig.hands["leader"].follow(sideways_script(leader, distance=0.05, seconds=0.2))
    after = AfterTickThread([leader])
    torque = np.full(config.n_joints, 0.05)
    try:
        leader.apply(torque)
        assert leader.pending  # the stepper takes it at start()
        before = leader.data.time
        leader.read()  # read before start(): the step runs here, in the reader's thread
        assert not leader.pending and leader.data.time == pytest.approx(before + engine.period)
        leader.apply(torque)
        after.start()
        leader.read()  # waits for the thread's step
        assert not after.busy and after.steps == 1
        assert leader.data.time == pytest.approx(before + 2 * engine.period)
    finally:
        after.close()
    assert leader._stepper is None
    follower.apply(np.zeros(config.n_joints))  # an arm never handed over steps inside apply
    assert not follower.pending


def test_what_the_step_raises_is_raised_at_the_settle(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    leader = engine.arms["leader"]

    def broken(arm):
        raise RuntimeError("hook broke")

    leader.add_hook(broken)
    after = AfterTickThread([leader])
    try:
        leader.apply(np.zeros(config.n_joints))
        after.start()
        with pytest.raises(RuntimeError, match="hook broke"):
            after.settle()
        leader.remove_hook(broken)
        leader.apply(np.zeros(config.n_joints))  # the thread goes on after a failed step
        after.start()
        after.settle()
        assert after.steps == 2
    finally:
        after.close()


def test_the_jobs_run_before_the_step_and_a_failed_job_is_raised_while_the_world_still_steps(
    config, params, store
):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    leader = engine.arms["leader"]
    seen = []
    failing = [True]

    def job():
        seen.append((leader.pending, leader.data.time))  # before the world's step
        if failing[0]:
            raise RuntimeError("publish broke")

    after = AfterTickThread([leader], jobs=[job])
    try:
        leader.apply(np.zeros(config.n_joints))
        before = leader.data.time
        after.start()
        with pytest.raises(RuntimeError, match="publish broke"):
            after.settle()
        assert seen == [(True, before)]
        assert not leader.pending and leader.data.time == pytest.approx(before + engine.period)
        failing[0] = False
        after.start()  # jobs alone: the period still owes them without a step
        after.settle()
        assert len(seen) == 2 and after.steps == 2
    finally:
        after.close()
