"""Motion ReTouch (paper, equations of τ_f_ref and τ_e_ref): recorded leader, follower, editor.

    τ_f_ref = J/2 (K_p + s K_d){α θ_e + (1−α) θ_l − θ_f} − 1/3 K_f (τ_l + τ_e + τ_f) + τ̂_f_dis
    τ_e_ref = J/2 (K_p + s K_d){α θ_f + (1−α) θ_l − θ_e} − 1/3 K_f (τ_l + τ_f + τ_e) + τ̂_e_dis

The velocity part uses α θ̇_e + (1−α) θ̇_l − θ̇_f (and the same for the editor). The leader is a
recording: nothing moves it. What the session records is ``edits.retouch_output``:
θ_cmd = α θ_e + (1−α) θ_l, θ̇_cmd likewise, τ_cmd = τ_l + τ_e.

Equilibria (derived, both units at rest, the same nominal J): subtracting the two laws gives
(1 + α)(θ_e − θ_f) = 0, so the follower comes to rest *at the editor*; the follower law then
leaves a common-mode force ``Σ τ = (3/(2 K_f)) J K_p (1 − α)(θ_l − θ_e)``: the recording pulls back
in proportion to the change (the paper's first limitation), vanishing at α = 1. With K_f = 0 the
follower instead settles at the internal division α θ_e + (1 − α) θ_l. See ``docs/control.md``.
"""

from __future__ import annotations

import math

import numpy as np

from retouch_console.backend.control import compiled
from retouch_console.backend.control.controller import Controller
from retouch_console.backend.control.laws import force_p, position_pd
from retouch_console.backend.control.observer_bank import ObserverBank
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.types import CommandValues, UnitReading
from retouch_console.errors import RefusedError


class RetouchController(Controller):
    """Follower (row 0) and editor (row 1) driven; the leader is a recording. ``alpha`` ∈ [0, 1]."""

    units = ("leader", "follower", "editor")
    driven = ("follower", "editor")
    kind = compiled.RETOUCH

    def __init__(self, params: ControlParams, alpha: float | None = None) -> None:
        super().__init__(params)
        self.alpha = params.alpha
        self.set_alpha(params.alpha if alpha is None else alpha)

    def set_alpha(self, alpha: float) -> None:
        """Set the internal-division ratio α (0: the recording dominates, 1: the editor); it takes
        effect at the next :meth:`step`. Refuses anything outside [0, 1]."""
        try:
            value = float(alpha)
        except (TypeError, ValueError):
            raise RefusedError(f"alpha must be a number between 0 and 1, not {alpha!r}") from None
        if not (math.isfinite(value) and 0.0 <= value <= 1.0):
            raise RefusedError(f"alpha must lie between 0 and 1, not {alpha}")
        self.alpha = value

    def _law(self, bank: ObserverBank, recorded: dict[str, UnitReading]) -> tuple[np.ndarray, CommandValues]:
        g, a = self.gains, self.alpha
        leader = recorded["leader"]
        angle, velocity, reaction = bank.angle, bank.velocity, bank.reaction
        # row 0 (follower) aims at α θ_e + (1−α) θ_l, row 1 (editor) at α θ_f + (1−α) θ_l
        target = a * angle[::-1] + (1.0 - a) * leader.angle
        target_velocity = a * velocity[::-1] + (1.0 - a) * leader.velocity
        # position_pd(J, K_p, K_d, e, ė, ½) with the ½ folded into the gains (exact)
        position = position_pd(
            bank.inertia, g.kp_half, g.kd_half, target - angle, target_velocity - velocity, 1.0
        )
        force = force_p(g.kf, leader.reaction_torque + reaction[0] + reaction[1], 1.0 / 3.0)
        torque = position + (force + bank.disturbance)
        command = CommandValues(target[0], target_velocity[0], leader.reaction_torque + reaction[1])
        return torque, command

    def _alpha(self) -> float:
        return self.alpha

    def _command(self, views: list[np.ndarray], recorded: dict[str, UnitReading]) -> CommandValues:
        return CommandValues(views[8], views[9], views[10])  # computed by the kernel (rows 4m..)
