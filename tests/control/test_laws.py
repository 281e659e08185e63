"""The position and force controllers and the laws made of them, element-wise per joint (the
uncompiled twins of the kernels the controllers' tick runs)."""

import numpy as np

from retouch_console.backend.control import jit, laws

position_pd = jit.uncompiled(laws.position_pd)
force_p = jit.uncompiled(laws.force_p)


def test_position_pd_is_share_times_inertia_times_pd():
    j, kp, kd = np.array([0.1, 0.2]), np.array([256.0, 100.0]), np.array([32.0, 20.0])
    e, de = np.array([0.01, -0.02]), np.array([0.1, 0.3])
    np.testing.assert_allclose(position_pd(j, 0.5 * kp, 0.5 * kd, e, de), 0.5 * j * (kp * e + kd * de))
    np.testing.assert_allclose(position_pd(j, kp, kd, e, de), 2 * position_pd(j, 0.5 * kp, 0.5 * kd, e, de))


def test_force_p_pushes_against_the_sum_of_reaction_torques():
    kf, total = np.full(3, 0.7), np.array([1.0, -2.0, 0.0])
    np.testing.assert_allclose(force_p(kf, total, 0.5), [-0.35, 0.7, 0.0])
    np.testing.assert_allclose(force_p(kf, total, 1 / 3), -0.7 / 3 * total)
