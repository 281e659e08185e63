"""First-order low-pass discretization shared by the pseudo-differentiator, the DOB and the RFOB.

The continuous low-pass g/(s+g) is discretized exactly for a piecewise-constant input held over
one period T (zero-order hold): ``y_k = a y_{k−1} + (1 − a) u_k`` with ``a = exp(−g T)``. Its
step response matches the continuous one sample for sample (at most one period late), at any T.
"""

from __future__ import annotations

import numpy as np


def lowpass_pole(cutoff: np.ndarray, period: float) -> np.ndarray:
    """The discrete pole a = exp(−g T) per joint; cutoff g [rad/s], period T [s]."""
    return np.exp(-np.asarray(cutoff, dtype=float) * period)


def pseudo_differentiate(
    velocity: np.ndarray, angle: np.ndarray, previous_angle: np.ndarray, pole: np.ndarray, period: float
) -> np.ndarray:
    """One step of θ̇ = g s/(s+g) θ: the low-pass of the backward difference (θ_k − θ_{k−1})/T.

    velocity: last estimate [rad/s]; angle, previous_angle [rad]; pole: exp(−g T); period T [s].
    Returns the new estimate [rad/s] (a ramp's slope is reproduced exactly in steady state).
    """
    return pole * velocity + (1.0 - pole) * (angle - previous_angle) / period
