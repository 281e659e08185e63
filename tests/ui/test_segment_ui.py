"""The console's segment edit (simulation, unpaced): a range on the timeline, the edit speed,
ReTouch of the segment, Stop inside it, and a re-timed recording's own timeline."""

import numpy as np
import pytest

from retouch_console.backend.edits.time_warp import SpeedProfile
from retouch_console.backend.runtime.commands import Mode
from retouch_console.ui.segment_panel import STOP_RULE, edited_ranges
from tests.ui.conftest import record_take, settle, wait_for


@pytest.fixture(scope="module")
def long_take(console) -> str:
    return record_take(console, seconds=2.0)


def _segment(console, t0, t1, speed=0.5, blend=0.2):
    panel = console.segment
    panel.enabled.value = True
    panel.range.value = (t0, t1)
    panel.edit_speed.value = speed
    panel.blend.value = blend


def test_retouch_of_a_segment_saves_a_spliced_version_and_shows_its_edited_parts(console, long_take):
    settle(console)
    assert console.select(long_take).ok
    parent = console.store.load(long_take)
    assert console.segment.range.value == (0.0, pytest.approx(parent.duration))
    _segment(console, 0.8, 1.4)
    assert console.set_alpha(0.5).ok
    outcome = console.retouch()
    assert outcome.ok, outcome.message
    wait_for(console, lambda s: s.mode == Mode.RETOUCH and s.phase == "run", what="retouch to run")
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="the segment edit to end")
    wait_for(
        console,
        lambda s: console.loaded is not None and console.loaded.name != long_take,
        what="the new version",
    )
    child = console.store.load(console.loaded.name)
    assert child.meta.parent == long_take and child.meta.segment == (0.8, 1.4)
    assert child.n_samples == parent.n_samples  # edited at ×0.5, the parent's duration
    assert "edited parts:" in console.segment.edited.content
    assert console.segment.range.max == pytest.approx(child.duration)  # the range is remade, marked
    assert STOP_RULE == console.segment.rule.content and "discarded" in STOP_RULE


def test_stop_inside_the_segment_says_alpha_falls_and_splices(console, long_take):
    settle(console)
    assert console.select(long_take).ok
    _segment(console, 0.6, 1.8, speed=0.25)  # slow: the unpaced loop must not pass t1 before Stop
    assert console.retouch().ok
    wait_for(console, lambda s: s.mode == Mode.RETOUCH and s.recording_time > 0.9, what="inside the segment")
    outcome = console.stop()
    # the page says which: inside the segment α falls; past it the post-roll ends; both splice
    assert outcome.ok and "spliced" in outcome.message and "Stop again discards" in outcome.message
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="the fall and the post-roll")
    wait_for(console, lambda s: console.loaded.name != long_take, what="the spliced version")
    child = console.store.load(console.loaded.name).meta
    assert child.parent == long_take and child.segment[1] <= 1.8
    if "α falls" in outcome.message:
        assert child.segment[1] < 1.8


def test_a_bad_segment_is_refused_with_one_line(console, long_take):
    settle(console)
    assert console.select(long_take).ok
    _segment(console, 0.5, 0.5 + 1e-3, speed=0.25)
    console.segment.range.value = (1.0, 0.5)
    outcome = console.retouch()
    assert not outcome.ok and "t1 must come after t0" in outcome.message
    assert console.state.mode == Mode.IDLE
    console.segment.enabled.value = False


def test_play_of_a_re_timed_recording_runs_on_its_own_timeline(console, long_take):
    settle(console)
    name = console.store.retime(long_take, SpeedProfile.parse("0-1:2"))
    console.refresh_recordings()
    assert console.select(name).ok
    timed = console.store.load(name)
    assert console.controls.timeline.max == pytest.approx(timed.duration)
    assert "re-timed by 0-1:2" in console.segment.edited.content
    assert console.play().ok
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="play to end")


def test_edited_ranges_are_the_runs_of_the_mask():
    t = np.arange(10) * 0.5
    mask = np.array([0, 1, 1, 0, 0, 1, 0, 0, 1, 1], dtype=bool)
    assert edited_ranges(t, mask) == [(0.5, 1.0), (2.5, 2.5), (4.0, 4.5)]
    assert edited_ranges(t, None) == []
