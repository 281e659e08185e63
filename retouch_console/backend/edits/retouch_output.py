"""What a ReTouch session records (spec, "What a ReTouch session records").

The follower's command values of the follower law, ``θ_cmd = α θ_e + (1−α) θ_l``,
``θ̇_cmd = α θ̇_e + (1−α) θ̇_l``, ``τ_cmd = τ_l + τ_e``.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control.types import CommandValues, checked_alpha


def retouch_output(
    leader_angle: np.ndarray,
    leader_velocity: np.ndarray,
    leader_torque: np.ndarray,
    editor_angle: np.ndarray,
    editor_velocity: np.ndarray,
    editor_torque: np.ndarray,
    alpha: float | np.ndarray,
) -> CommandValues:
    """The ReTouch session's recorded command values from the leader's and editor's responses.

    Works on one tick (n,) or a whole take (N, n); alpha a scalar or one value per tick (N,).
    Angles [rad], velocities [rad/s], torques [N·m].
    """
    a = np.asarray(checked_alpha(alpha, per_tick=True), dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    return CommandValues(
        angle=a * np.asarray(editor_angle) + (1.0 - a) * np.asarray(leader_angle),
        velocity=a * np.asarray(editor_velocity) + (1.0 - a) * np.asarray(leader_velocity),
        torque=np.asarray(leader_torque) + np.asarray(editor_torque),
    )
