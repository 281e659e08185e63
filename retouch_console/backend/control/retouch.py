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

import numpy as np

from retouch_console.backend.control import tick as kernels
from retouch_console.backend.control.controller import Controller
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.types import CommandValues, UnitReading, checked_alpha


class RetouchController(Controller):
    """Follower (row 0) and editor (row 1) driven; the leader is a recording. ``alpha`` ∈ [0, 1]
    (the law: :func:`.laws.paper_law`; the command values are computed by the tick)."""

    units = ("leader", "follower", "editor")
    driven = ("follower", "editor")
    kind = kernels.RETOUCH

    def __init__(self, params: ControlParams, alpha: float | None = None) -> None:
        super().__init__(params)
        self.alpha = params.alpha
        self.set_alpha(params.alpha if alpha is None else alpha)

    def set_alpha(self, alpha: float) -> None:
        """Set the internal-division ratio α (0: the recording dominates, 1: the editor); it takes
        effect at the next :meth:`step`. Refuses anything outside [0, 1]."""
        self.alpha = checked_alpha(alpha)

    def _command(self, views: list[np.ndarray], recorded: dict[str, UnitReading], held) -> CommandValues:
        angle, velocity, torque = self.bank.rows.command
        return CommandValues(views[angle], views[velocity], views[torque])
