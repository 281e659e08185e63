"""Segment edits: the α schedule, the splice weight, mapping an edit back, the splice."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from retouch_console.backend.edits.segment import Segment, map_back, splice
from retouch_console.backend.edits.speed_up import speed_up
from retouch_console.errors import RefusedError

PERIOD = 1 / 500


def smooth(n, joints=3, seed=0):
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] * PERIOD
    return np.sin(2 * np.pi * rng.uniform(0.1, 0.6, joints) * t + rng.uniform(0, 6, joints))


segments = st.builds(
    lambda t0, length, blend, speed, alpha: Segment(t0, t0 + length, speed, blend, alpha=alpha),
    st.floats(0.0, 3.0),
    st.floats(0.1, 3.0),
    st.floats(0.0, 1.0),
    st.sampled_from([0.25, 0.5, 1.0, 2.0, 3.0]),
    st.floats(0.0, 1.0),
)


@settings(max_examples=60, deadline=None)
@given(segments)
def test_alpha_rises_and_falls_inside_the_segment_only(seg):
    t = np.arange(0, 8, PERIOD)
    a = seg.alpha_at(t)
    assert (a >= 0).all() and (a <= seg.alpha + 1e-12).all()
    assert (a[(t < seg.start) | (t > seg.end)] == 0).all()
    beta = seg.splice_weight(t, 8.0)
    assert (beta[(t >= seg.start) & (t <= seg.end)] == 1).all()  # α acts only where β = 1
    assert (a[beta < 1] == 0).all()
    # a raised cosine never steps by more than π/2 per ramp width
    if seg.ramp > 0:
        assert np.abs(np.diff(a)).max() <= np.pi / 2 * seg.alpha * PERIOD / seg.ramp + 1e-9


@settings(max_examples=40, deadline=None)
@given(segments, st.floats(-0.3, 0.3))
def test_outside_the_window_the_child_is_the_parent_bit_for_bit_and_continuous_at_its_borders(seg, offset):
    n = int(8 / PERIOD)
    parent = smooth(n)
    i0, i1 = seg.window_rows(n, PERIOD)
    t = np.arange(i0, i1) * PERIOD
    edit = parent[i0:i1] + offset + 0.05 * smooth(i1 - i0, seed=1)
    child = splice(parent, edit, i0, seg.splice_weight(t, n * PERIOD))
    np.testing.assert_array_equal(child[:i0], parent[:i0])
    np.testing.assert_array_equal(child[i1:], parent[i1:])
    # no jump at either border beyond the parent's own largest step there: β and its slope are
    # 0 at the window's edge, so the extra step across it is β(one row in) · |edit − parent|
    # ≈ (π/2 · T / roll)² · |edit − parent| (4e-5 of it for a 0.5 s roll)
    diff = np.abs(edit - parent[i0:i1]).max()
    for a, b, roll in ((i0 - 1, i0 + 1, seg.start - i0 * PERIOD), (i1 - 2, i1, i1 * PERIOD - seg.end)):
        if a >= 0 and b < n and roll > 0:
            parent_step = np.abs(np.diff(parent[a : b + 1], axis=0)).max()
            child_step = np.abs(np.diff(child[a : b + 1], axis=0)).max()
            assert child_step <= parent_step + diff * (np.pi / 2 * PERIOD / roll) ** 2 * 1.5 + 1e-12


def test_an_edit_equal_to_the_parent_gives_the_parent():
    n = 3000
    parent = smooth(n)
    seg = Segment(2.0, 3.0)
    i0, i1 = seg.window_rows(n, PERIOD)
    t = np.arange(i0, i1) * PERIOD
    np.testing.assert_array_equal(splice(parent, parent[i0:i1], i0, seg.splice_weight(t, n * PERIOD)), parent)


@pytest.mark.parametrize("speed", [0.25, 0.5, 1.0, 2.0, 3.0])
def test_an_edit_at_another_speed_maps_back_onto_the_parents_duration(speed):
    window = smooth(1001)  # the window of the parent, 2 s
    velocity = np.gradient(window, PERIOD, axis=0)
    take_angle = speed_up(window, speed, velocity=False)  # what the recorded leader plays
    take_velocity = speed_up(velocity, speed, velocity=True)
    back = map_back(take_angle, speed, velocity=False, rows=1001)
    back_velocity = map_back(take_velocity, speed, velocity=True, rows=1001)
    assert abs(len(back) - 1001) <= max(1, 1 / speed)  # the parent's duration, within a take's row
    m = len(back)
    np.testing.assert_allclose(back, window[:m], atol=1e-4)
    np.testing.assert_allclose(back_velocity[5:-5], velocity[5 : m - 5], rtol=1e-3, atol=2e-3)


@pytest.mark.parametrize(
    "kwargs, problem",
    [
        ({"start": 2.0, "end": 2.0}, "after t0"),
        ({"start": 3.0, "end": 2.0}, "after t0"),
        ({"start": -1.0, "end": 2.0}, "before 0"),
        ({"start": 1.0, "end": 2.0, "edit_speed": 0.0}, "positive"),
        ({"start": 1.0, "end": 2.0, "edit_speed": float("nan")}, "positive"),
        ({"start": 1.0, "end": 2.0, "edit_speed": 10.0}, "outside"),
        ({"start": 1.0, "end": 2.0, "alpha": 1.5}, "alpha"),
        ({"start": 1.0, "end": 2.0, "alpha": -0.1}, "alpha"),
        ({"start": 1.0, "end": 2.0, "blend": -1.0}, "blend"),
        ({"start": float("inf"), "end": 2.0}, "finite"),
    ],
)
def test_bad_segments_are_refused(kwargs, problem):
    with pytest.raises(RefusedError, match=problem):
        Segment(**kwargs)


def test_a_segment_outside_the_recording_is_refused():
    with pytest.raises(RefusedError, match="outside the recording"):
        Segment(20.0, 30.0).check_within(24.0)
