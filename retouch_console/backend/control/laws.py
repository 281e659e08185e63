"""The position and force controllers of the paper, element-wise per joint.

Position: ``J/2 (K_p + s K_d)(θ_cmd − θ)`` = ``share·J·(K_p (θ_cmd − θ) + K_d (θ̇_cmd − θ̇))``;
bilateral and ReTouch use share = 1/2, a unilateral controller share = 1. Force: P on the sum of
reaction torques, ``−share·K_f Σ τ_res`` (1/2 bilateral, 1/3 ReTouch).
"""

from __future__ import annotations

import numpy as np


def position_pd(
    inertia: np.ndarray,
    kp: np.ndarray,
    kd: np.ndarray,
    angle_error: np.ndarray,
    velocity_error: np.ndarray,
    share: float = 0.5,
) -> np.ndarray:
    """Position controller torque [N·m]: share · J (K_p e + K_d ė); e [rad], ė [rad/s], J [kg·m²]."""
    if share != 1.0:  # callers on the hot path fold the share into kp, kd
        inertia = share * inertia
    return inertia * (kp * angle_error + kd * velocity_error)


def force_p(kf: np.ndarray, torque_sum: np.ndarray, share: float = 0.5) -> np.ndarray:
    """Force controller torque [N·m]: −share · K_f · Σ τ_res (drives the sum towards zero)."""
    return -share * kf * torque_sum
