"""The simulated world stepping in its own thread gives what a step inside the tick gives."""

import numpy as np
import pytest
from runtime_helpers import make_engine, sideways_script

from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.after_tick import AfterTickThread, after_tick_thread
from retouch_console.backend.runtime.commands import Mode


def record_with_a_moving_hand(engine, threaded: bool, ticks=600):
    """The loop's order (commands, tick, results and publish, the world's step): a take pushed
    sideways by the leader's hand, a new hand target every 17 ticks. Returns every unit's
    torque reference per tick (as the publish sees it), every arm's final state, the saved
    take and the after-tick thread (None without one)."""
    trace = []

    def publish() -> None:
        trace.append(np.concatenate([engine.values[u].torque_ref for u in engine.arms]))

    after = None
    if threaded:  # as the loop hands it over (worker.hand_over_after_tick)
        engine.defer_results = True
        after = after_tick_thread(engine.rig, jobs=(engine.finish_tick, publish))
    try:
        engine.handle(c.SetMode(Mode.RECORD))
        leader = engine.arms["leader"]
        start = leader.hand_pose()[0]
        for k in range(ticks):
            if after is not None:
                after.settle()
            if k % 17 == 0:
                engine.handle(c.SetHandTarget("leader", tuple(start + [0.0, 0.0002 * k, 0.0])))
            engine.tick()
            if after is not None:
                after.start()
            else:
                publish()
        if after is not None:
            after.settle()
        engine.stop()  # the last tick's row goes into the take first
    finally:
        if after is not None:
            after.close()
    state = np.concatenate([np.concatenate([a.data.qpos, a.data.qvel]) for a in engine.arms.values()])
    return np.array(trace), state, engine.store.load(engine.last_saved), after


def test_the_after_tick_thread_makes_to_the_bit_what_the_tick_made(config, params, store):
    """The world's step, the tick's results (the units' values, the take's rows) and the publish
    made in the after-tick thread are those of a tick that does it all itself."""
    inline = record_with_a_moving_hand(make_engine(config, params, store), threaded=False)
    threaded = record_with_a_moving_hand(make_engine(config, params, store), threaded=True)
    assert threaded[3].steps == 600
    assert np.array_equal(inline[0], threaded[0])
    assert np.array_equal(inline[1], threaded[1])
    assert np.abs(inline[1]).max() > 0.0  # the arms moved: the comparison compares something
    takes = inline[2], threaded[2]
    assert takes[0].n_samples == takes[1].n_samples > 500
    for unit in ("leader", "follower"):
        for field in ("angle", "velocity", "reaction_torque", "torque_ref"):
            assert np.array_equal(getattr(takes[0].units[unit], field), getattr(takes[1].units[unit], field))
    assert np.array_equal(takes[0].command.angle, takes[1].command.angle)
    p50, p99, _ = threaded[3].cpu_percentiles()
    assert 0.0 < p50 <= p99


def test_a_deferred_tick_s_results_are_made_before_anything_reads_them(config, params, store):
    """With deferred results a tick leaves its values and row for finish_tick; what reads or
    changes them (a command, the next tick, stop) makes them first, once."""
    engine = make_engine(config, params, store)
    engine.defer_results = True
    engine.handle(c.SetMode(Mode.RECORD))
    engine.handle(c.SetHandTarget("leader", tuple(engine.arms["leader"].hand_pose()[0])))
    engine.tick()  # the take begins at this tick
    engine.tick()
    torque = engine.values["follower"].torque_ref
    assert engine.writer.n_rows == 1  # the second tick's row waits
    engine.finish_tick()
    assert engine.writer.n_rows == 2 and engine.values["follower"].torque_ref is not torque
    engine.finish_tick()  # made once
    assert engine.writer.n_rows == 2
    engine.tick()
    engine.stop()  # the third row first, then the save
    assert store.load(engine.last_saved).n_samples == 3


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
