"""First-order low-pass discretization shared by the pseudo-differentiator, the DOB and the RFOB.

The continuous low-pass g/(s+g) is discretized exactly for a piecewise-constant input held over
one period T (zero-order hold): ``y_k = a y_{k−1} + (1 − a) u_k`` with ``a = exp(−g T)``. Its
step response matches the continuous one sample for sample (at most one period late), at any T.

The step functions are :func:`~.jit.kernel` s: the tick (:mod:`.tick`) runs them per joint on
floats; called from Python they work element-wise on arrays as well.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control.jit import kernel


def lowpass_pole(cutoff: np.ndarray, period: float) -> np.ndarray:
    """The discrete pole a = exp(−g T) per joint; cutoff g [rad/s], period T [s]."""
    return np.exp(-np.asarray(cutoff, dtype=float) * period)


@kernel(inline=True)
def lowpass_step(state, value, pole, rest):
    """One step of the low-pass: ``a·state + (1 − a)·value``; pole a, rest 1 − a."""
    return pole * state + rest * value


@kernel(inline=True)
def pseudo_differentiate(velocity, angle, previous_angle, pole, rest_over_period):
    """One step of θ̇ = g s/(s+g) θ: the low-pass of the backward difference (θ_k − θ_{k−1})/T.

    velocity: last estimate [rad/s]; angle, previous_angle [rad]; pole: exp(−g_v T);
    rest_over_period: (1 − pole)/T [1/s]. Returns the new estimate [rad/s] (a ramp's slope is
    reproduced exactly in steady state).
    """
    return pole * velocity + rest_over_period * (angle - previous_angle)
