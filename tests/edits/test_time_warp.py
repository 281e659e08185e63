"""Time warps: the uniform case is the paper's speed-up; profiles are smooth and monotone."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from retouch_console.backend.edits.speed_up import speed_up
from retouch_console.backend.edits.time_warp import (
    SpeedInterval,
    SpeedProfile,
    resample_rows,
    uniform_positions,
    warp,
    warp_positions,
)
from retouch_console.errors import RefusedError

PERIOD = 1 / 500


@given(st.sampled_from([1.0, 2.0, 3.0, 1.5, 2.5, 0.5, 0.25]), st.integers(10, 400))
def test_the_uniform_profile_is_the_speed_up(k, n):
    x = np.random.default_rng(n).normal(size=(n, 3))
    positions, factor = warp_positions(SpeedProfile.uniform(k), n, PERIOD)
    np.testing.assert_array_equal(warp(x, positions, None), speed_up(x, k, velocity=False))
    np.testing.assert_array_equal(warp(x, positions, factor), speed_up(x, k, velocity=True))


def test_integer_positions_copy_rows_bit_for_bit():
    x = np.random.default_rng(0).normal(size=(30, 2))
    np.testing.assert_array_equal(resample_rows(x, np.array([0.0, 3.0, 29.0])), x[[0, 3, 29]])
    mixed = resample_rows(x, np.array([1.0, 1.5]))
    np.testing.assert_array_equal(mixed[0], x[1])
    np.testing.assert_allclose(mixed[1], 0.5 * (x[1] + x[2]))


intervals = st.lists(
    st.tuples(st.floats(0.05, 2.0), st.floats(0.1, 3.0), st.floats(0.3, 6.0)), min_size=1, max_size=4
)


def _profile(spec, border):
    t, out = 0.0, []
    for gap, length, k in spec:
        t0 = t + gap
        out.append(SpeedInterval(t0, t0 + length, k))
        t = t0 + length
    return SpeedProfile(tuple(out), border), t + 0.5


@settings(max_examples=40, deadline=None)
@given(intervals, st.sampled_from([0.0, 0.1, 0.25, 0.5]))
def test_a_profile_is_monotone_consistent_and_its_factor_smooth(spec, border):
    profile, duration = _profile(spec, border)
    n = int(duration / PERIOD)
    positions, factor = warp_positions(profile, n, PERIOD)
    steps = np.diff(positions)
    assert (steps > 0).all()  # source time strictly increasing
    assert positions[0] == 0.0 and positions[-1] <= n - 1 + 1e-9
    if border > 0:  # the step in parent rows per child row is the local speed factor (ds/dτ = k)
        np.testing.assert_allclose(steps, 0.5 * (factor[1:] + factor[:-1]), rtol=0.05, atol=0.02)
    # duration: ∫ ds / k over the parent, within a row
    k_rows = profile.factor_on(n, PERIOD)
    expected = np.sum(0.5 * (1 / k_rows[1:] + 1 / k_rows[:-1]))
    assert abs((len(positions) - 1) - expected) <= 1.0
    if border >= 0.1:
        # no velocity jump: the factor's slope is a raised cosine over the border's width, so it
        # changes per row by at most 2 · Δk / width rows
        jumps = [abs(b.factor - a.factor) for a, b in zip(profile.intervals, profile.intervals[1:])]
        biggest = max([*jumps, *(abs(i.factor - 1) for i in profile.intervals)])
        width = border / PERIOD
        assert np.abs(np.diff(k_rows)).max() <= 2 * biggest / width * 1.05 + 1e-12


def test_profile_text_round_trip_and_uncovered_time_keeps_x1():
    profile = SpeedProfile.parse("0-5.5:4, 7-9:1.5", border=0.0)
    assert str(profile) == "0-5.5:4,7-9:1.5"
    k = profile.factor_on(5000, PERIOD)
    assert k[0] == 4 and k[int(6 / PERIOD)] == 1 and k[int(8 / PERIOD)] == 1.5 and k[-1] == 1


@pytest.mark.parametrize(
    "text, problem",
    [
        ("0-2:0", "positive"),
        ("0-2:-3", "positive"),
        ("0-2:nan", "positive"),
        ("0-2:inf", "positive"),
        ("2-1:3", "after its start"),
        ("0-2:3,1-3:2", "overlaps"),
        ("3-4:2,0-2:3", "overlaps"),
        ("0-2", "T0-T1:K"),
        ("a-b:2", "numbers"),
        ("", "intervals"),
        ("0-2:100", "outside"),
    ],
)
def test_bad_profiles_are_refused(text, problem):
    with pytest.raises(RefusedError, match=problem):
        SpeedProfile.parse(text)


def test_a_profile_beyond_the_recording_is_refused():
    with pytest.raises(RefusedError, match="beyond"):
        SpeedProfile.parse("0-30:2").check_within(24.0)


def test_uniform_positions_match_the_paper():
    assert len(uniform_positions(12000, 3)) == 4000
    np.testing.assert_array_equal(uniform_positions(10, 3), [0, 3, 6, 9])


def test_a_border_wider_than_the_recording_is_refused_before_any_allocation():
    """The border is a window of rows: 1e9 s would be terabytes. The default fits any recording."""
    with pytest.raises(RefusedError, match="border 1e\\+09 s is wider than the recording"):
        SpeedProfile.parse("0-1:2", border=1e9).check_within(4.0)
    SpeedProfile.parse("0-0.1:2").check_within(0.1)  # shorter than the default border: allowed


@pytest.mark.parametrize("spec", ["0-2:2", "1-3:0.5,3.5-4:4", "0-4:0.05"])
def test_the_child_duration_is_known_before_the_warp(spec):
    """What an edit would write is computed from the profile alone (the size check before work)."""
    profile = SpeedProfile.parse(spec, border=0.0)
    n = 2001  # 4 s at 500 Hz
    positions, _ = warp_positions(profile, n, PERIOD)
    assert profile.child_duration(4.0) == pytest.approx((len(positions) - 1) * PERIOD, rel=0.01)
