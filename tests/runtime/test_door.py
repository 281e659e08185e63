"""The runtime's door: the loop in its own process, paced in real time, for a few seconds.

No timing is asserted (the machine may be busy); the test checks that the loop runs, answers
commands, refuses what it must, publishes state and stops cleanly. What takes time (ticks to
pass, a take to be saved, the safe stop's damping) is waited for by polling the published state
up to a deadline that is a hang guard only.
"""

import time

import numpy as np
import pytest
from waiting import wait_until

from retouch_console.backend.runtime import (
    EmergencyStop,
    ResetSafety,
    Runtime,
    RuntimeOptions,
    SelectRecording,
    SetAlpha,
    SetHandTarget,
    SetMode,
    Stop,
)
from retouch_console.backend.runtime.commands import Mode
from retouch_console.errors import RecordingError, RefusedError


def send(runtime, command, **kwargs):
    """Commands with a long answer time: the machine running the tests may be busy."""
    kwargs.setdefault("timeout", 15.0)
    return runtime.send(command, **kwargs)


@pytest.mark.slow
def test_paced_runtime_runs_answers_and_stops(tmp_path):
    # The watchdog is off: on a busy machine missed deadlines would stop the loop mid-test.
    runtime = Runtime(RuntimeOptions(data_root=str(tmp_path), paced=True, overrun_watchdog=False))
    before = time.time()
    runtime.start()
    try:
        first = runtime.state()
        assert first.running and first.mode == Mode.IDLE and first.stats.paced
        # Stamped with the loop's wall clock when published (comparable with this process's).
        assert before <= first.wall_time <= time.time()
        assert set(first.units) == {"leader", "follower", "editor"}
        assert first.link_poses["follower"][0].shape == (len(first.link_names), 3)
        reply = send(runtime, SetAlpha(0.3))
        assert reply.ok
        with pytest.raises(RefusedError, match="alpha"):
            send(runtime, SetAlpha(2.0))
        with pytest.raises(RefusedError, match="select a recording"):
            send(runtime, SetMode(Mode.PLAY))
        send(runtime, SetMode(Mode.RECORD))
        hand = runtime.state().hands["leader"]
        last = hand + np.array([0.0, 0.039, 0.0])
        for k in range(40):
            runtime.send(SetHandTarget("leader", hand + np.array([0.0, 0.001 * k, 0.0])), wait=False)
            time.sleep(0.025)  # a hand moving for a second: pacing the input, not waiting for a result

        def moved():
            state = runtime.state()
            target = state.hand_targets["leader"]
            arrived = target is not None and np.allclose(target.position, last)
            return state if arrived and state.stats.ticks > 100 else None

        state = wait_until(moved, what="the last hand target and 100 ticks", describe=runtime.state)
        assert state.mode == Mode.RECORD and state.alpha == 0.3
        assert state.stats.rate_hz > 0
        # The whole run's figures, the tick's CPU time among them, are published about once a second.
        def figured():
            stats = runtime.state().stats
            return stats if stats.tick_cpu_p99_ms > 0 else None

        stats = wait_until(figured, what="the whole run's tick figures")
        assert 0 < stats.tick_cpu_p50_ms <= stats.tick_cpu_p99_ms <= stats.tick_cpu_max_ms + 1e-3
        assert 0 < stats.compute_p50_ms <= stats.compute_p99_ms
        send(runtime, Stop())
        saved = wait_until(lambda: runtime.state().last_saved, what="the take to be saved")
        assert list(tmp_path.glob("*.h5"))
        send(runtime, SelectRecording(saved))
        assert runtime.state().recording == saved
        send(runtime, SetMode(Mode.PLAY))
        state = runtime.state()  # the reply comes with the state that carried it out
        assert state.mode == Mode.PLAY and state.phase == "ease-in" and state.recording_duration > 0
        send(runtime, Stop())
        with pytest.raises(RecordingError, match="no-such"):
            send(runtime, SelectRecording("no-such"))
        send(runtime, EmergencyStop())
        assert runtime.state().safety.state in ("stopping", "off")
        assert runtime.state().safety.reason == "emergency stop"
        # The safe stop damps for its configured time, then switches torque off: reset after that.
        wait_until(lambda: runtime.state().safety.state == "off", what="torque off after the damping")
        send(runtime, ResetSafety())
        assert runtime.state().safety.state == "ok"
    finally:
        runtime.stop()
    assert not runtime.running
    with pytest.raises(RefusedError):
        runtime.send(Stop())
