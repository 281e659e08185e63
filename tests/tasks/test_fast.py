"""`evaluate --fast`'s schedule and its last line (the simulation runs in the slow tests)."""

import numpy as np
import pytest

from retouch_console.backend.edits.time_warp import SpeedProfile
from retouch_console.backend.store.derive import retime_recording
from retouch_console.backend.tasks.evaluation import ConditionResult
from retouch_console.backend.tasks.fast import FastPrepared, FastSchedule, fast_line, segment_in
from retouch_console.errors import ConfigError
from retouch_console.tools.synthetic import synthetic_recording


def test_the_schedule_of_the_task_file_beats_the_papers_8_s_within_the_velocity_limit():
    schedule = FastSchedule.load()
    profile = SpeedProfile.parse(schedule.profile, schedule.border)
    demo = synthetic_recording(int(24 * 500), units=("follower",), seed=0).with_meta(name="demo")
    fast = retime_recording(demo, profile)
    assert fast.duration <= 6.0  # the whole task, every phase, none cut
    assert profile.uniform_factor is None and min(i.factor for i in profile.intervals) > 1.0
    assert 0.25 <= schedule.edit_speed < 1.0 and 0.0 < schedule.alpha <= 1.0
    t0, t1 = segment_in(fast, schedule.segment)
    assert 0 < t0 < t1 < fast.duration


def test_a_broken_fast_table_is_one_config_error():
    with pytest.raises(ConfigError, match=r"\[fast\]"):
        FastSchedule.load({"fast": {"profile": "0-1:2"}})
    with pytest.raises(ConfigError, match=r"lacks the \[fast\]"):
        FastSchedule.load({})


def test_segment_times_map_onto_the_re_timed_recording():
    demo = synthetic_recording(5000, units=("follower",), seed=0).with_meta(name="demo")
    fast = retime_recording(demo, SpeedProfile.parse("0-4:2", border=0.0))
    t0, t1 = segment_in(fast, (5.0, 6.0))
    assert t0 == pytest.approx(2.0 + 1.0, abs=0.01) and t1 == pytest.approx(4.0, abs=0.01)


def test_the_last_line_has_the_contract_form():
    from retouch_console.backend.tasks.detector import Verdict
    from retouch_console.backend.tasks.trial import TrialResult

    def trials(successes, n=10):
        out = []
        for i in range(n):
            outcome = "success" if i < successes else "wrong position"
            out.append(
                TrialResult(
                    i, Verdict(outcome, 0, 0, 0, None), None, np.zeros(0), np.zeros((0, 8)), np.zeros((0, 8))
                )
            )
        return out

    results = []
    for key, n in (("copy", 0), ("realtime-retouch", 2), ("re-timed", 10), ("time-domain", 9)):
        r = ConditionResult(key, key, key)
        r.trials = trials(n)
        results.append(r)
    prepared = FastPrepared({}, {}, 5.87, 4.09)
    assert (
        fast_line(prepared, results)
        == "fast: task 5.87 s, copy 0/10, realtime-retouch 2/10, time-domain 9/10"
    )
