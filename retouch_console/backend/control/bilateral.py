"""Four-channel bilateral control (paper; spec "The three controllers"): leader and follower.

    τ_l_ref = J/2 (K_p + s K_d)(θ_f − θ_l) − 1/2 K_f (τ_l + τ_f) + τ̂_l_dis
    τ_f_ref = J/2 (K_p + s K_d)(θ_l − θ_f) − 1/2 K_f (τ_l + τ_f) + τ̂_f_dis

Differential mode drives θ_l − θ_f → 0, common mode τ_l + τ_f → 0. The follower's command values
(what a recording stores) are the leader's responses θ_l, θ̇_l, τ_l.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control import tick as kernels
from retouch_console.backend.control.controller import Controller
from retouch_console.backend.control.types import CommandValues, UnitReading


class BilateralController(Controller):
    """Leader (row 0) and follower (row 1), both driven (the law: :func:`.laws.paper_law`)."""

    units = ("leader", "follower")
    driven = ("leader", "follower")
    kind = kernels.BILATERAL

    def _command(self, views: list[np.ndarray], recorded: dict[str, UnitReading], held) -> CommandValues:
        rows = self.bank.rows  # the leader's (row 0) angle, velocity, reaction
        return CommandValues(views[rows.angle[0]], views[rows.velocity[0]], views[rows.reaction[0]])
