"""Speed-up by k and the ReTouch output."""

import numpy as np
import pytest

from retouch_console.backend.edits.retouch_output import retouch_output
from retouch_console.backend.edits.speed_up import speed_up, speed_up_time
from retouch_console.errors import RefusedError

RATE = 500.0


def take(seconds=24.0, joints=8, seed=0):
    rng = np.random.default_rng(seed)
    n = int(round(seconds * RATE))
    t = np.arange(n) / RATE
    return t, rng.normal(size=(n, joints))


def test_speed_up_by_3_of_24_s_gives_8_s_velocities_times_3():
    t, x = take()
    t3 = speed_up_time(t, 3)
    assert len(t3) / RATE == pytest.approx(8.0)
    assert t3[1] - t3[0] == pytest.approx(1 / RATE)
    angles, velocities = speed_up(x, 3, velocity=False), speed_up(x, 3, velocity=True)
    assert angles.shape == (len(t3), 8)
    np.testing.assert_array_equal(angles, x[::3])
    np.testing.assert_allclose(velocities, 3 * x[::3])


def test_speed_up_by_1_is_the_identity_and_a_copy():
    _, x = take(2.0)
    out = speed_up(x, 1, velocity=True)
    np.testing.assert_array_equal(out, x)
    out[0, 0] += 1.0
    assert out[0, 0] != x[0, 0]


def test_non_integer_speed_up_resamples_a_ramp_exactly():
    n = 1000
    x = np.tile(np.arange(n, dtype=float)[:, None], (1, 8))
    out = speed_up(x, 2.5, velocity=False)
    assert len(out) == int((n - 1) // 2.5) + 1
    np.testing.assert_allclose(out[:, 0], 2.5 * np.arange(len(out)))
    np.testing.assert_allclose(speed_up(np.ones((n, 8)), 2.5, velocity=True), 2.5)


@pytest.mark.parametrize("k", [0, -1, float("nan"), float("inf"), "fast"])
def test_bad_speed_factor_is_refused(k):
    with pytest.raises(RefusedError):
        speed_up(np.zeros((10, 8)), k, velocity=False)


def test_retouch_output_is_the_internal_division_and_the_torque_sum():
    rng = np.random.default_rng(1)
    l_a, l_v, l_t, e_a, e_v, e_t = rng.normal(size=(6, 8))
    out = retouch_output(l_a, l_v, l_t, e_a, e_v, e_t, 0.25)
    np.testing.assert_allclose(out.angle, 0.25 * e_a + 0.75 * l_a)
    np.testing.assert_allclose(out.velocity, 0.25 * e_v + 0.75 * l_v)
    np.testing.assert_allclose(out.torque, l_t + e_t)
    with pytest.raises(RefusedError):
        retouch_output(l_a, l_v, l_t, e_a, e_v, e_t, 1.5)


def test_retouch_output_takes_one_alpha_per_tick():
    rng = np.random.default_rng(2)
    rows = rng.normal(size=(6, 5, 8))
    alpha = np.linspace(0, 1, 5)
    out = retouch_output(*rows, alpha)
    np.testing.assert_allclose(out.angle[0], rows[0][0])
    np.testing.assert_allclose(out.angle[-1], rows[3][-1])
