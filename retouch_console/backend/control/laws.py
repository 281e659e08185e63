"""The position and force controllers of the paper and the laws made of them, per joint.

Position: ``J/2 (K_p + s K_d)(θ_cmd − θ)`` = ``J·(½K_p (θ_cmd − θ) + ½K_d (θ̇_cmd − θ̇))``: the
callers pass the gains already scaled by the law's share (½ in bilateral control, motion copying
and ReTouch, 1 in unilateral control; scaling by ½ is exact). Force: P on the sum of reaction
torques, ``−share·K_f Σ τ_res`` (½ bilateral and copying, ⅓ ReTouch).

These are the kernels the tick (:mod:`.tick`) runs per joint; from Python they work element-wise
on arrays as well.
"""

from __future__ import annotations

from retouch_console.backend.control.jit import kernel


@kernel(inline=True)
def position_pd(inertia, kp, kd, angle_error, velocity_error):
    """Position controller torque [N·m]: J (K_p e + K_d ė); e [rad], ė [rad/s], J [kg·m²]."""
    return inertia * (kp * angle_error + kd * velocity_error)


@kernel(inline=True)
def force_p(kf, torque_sum, share):
    """Force controller torque [N·m]: −share · K_f · Σ τ_res (drives the sum towards zero)."""
    return -share * kf * torque_sum


@kernel(inline=True)
def paper_law(inertia, kp_half, kd_half, kf, share, angle_error, velocity_error, torque_sum, disturbance):
    """The paper's law of one driven unit [N·m]: ``J/2 (K_p e + K_d ė) − share·K_f Σ τ + τ̂_dis``.

    Bilateral control (e = θ_other − θ, share ½), motion copying (e = θ_l − θ_f, share ½) and
    ReTouch (e = α θ_other + (1 − α) θ_l − θ, share ⅓); kp_half, kd_half: ½ K_p, ½ K_d.
    """
    position = position_pd(inertia, kp_half, kd_half, angle_error, velocity_error)
    return position + (force_p(kf, torque_sum, share) + disturbance)


@kernel(inline=True)
def unilateral_law(inertia, kp, kd, angle_error, velocity_error, acceleration, disturbance):
    """Unilateral control [N·m]: ``J (K_p e + K_d ė + θ̈_cmd) + τ̂_dis`` (full gains)."""
    return position_pd(inertia, kp, kd, angle_error, velocity_error) + inertia * acceleration + disturbance


@kernel(inline=True)
def clamp(torque, lower, upper):
    """``torque`` [N·m] limited to [lower, upper]."""
    return min(max(torque, lower), upper)
