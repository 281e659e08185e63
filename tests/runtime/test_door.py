"""The runtime's door: the loop in its own process, paced in real time, for a few seconds.

No timing is asserted (the machine may be busy); the test checks that the loop runs, answers
commands, refuses what it must, publishes state and stops cleanly.
"""

import time

import numpy as np
import pytest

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
        for k in range(40):
            runtime.send(SetHandTarget("leader", hand + np.array([0.0, 0.001 * k, 0.0])), wait=False)
            time.sleep(0.025)
        state = runtime.state()
        assert state.mode == Mode.RECORD and state.alpha == 0.3
        assert state.hand_targets["leader"] is not None
        assert state.stats.ticks > 100 and state.stats.rate_hz > 0
        send(runtime, Stop())
        deadline = time.monotonic() + 5
        while runtime.state().last_saved is None and time.monotonic() < deadline:
            time.sleep(0.01)
        saved = runtime.state().last_saved
        assert saved is not None and list(tmp_path.glob("*.h5"))
        send(runtime, SelectRecording(saved))
        assert runtime.state().recording == saved
        send(runtime, SetMode(Mode.PLAY))
        time.sleep(0.3)
        state = runtime.state()
        assert state.mode == Mode.PLAY and state.phase == "ease-in" and state.recording_duration > 0
        send(runtime, Stop())
        with pytest.raises(RecordingError, match="no-such"):
            send(runtime, SelectRecording("no-such"))
        send(runtime, EmergencyStop())
        assert runtime.state().safety.state in ("stopping", "off")
        assert runtime.state().safety.reason == "emergency stop"
        time.sleep(0.8)
        send(runtime, ResetSafety())
        assert runtime.state().safety.state == "ok"
    finally:
        runtime.stop()
    assert not runtime.running
    with pytest.raises(RefusedError):
        runtime.send(Stop())
