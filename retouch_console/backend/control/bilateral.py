"""Four-channel bilateral control (paper; spec "The three controllers"): leader and follower.

    τ_l_ref = J/2 (K_p + s K_d)(θ_f − θ_l) − 1/2 K_f (τ_l + τ_f) + τ̂_l_dis
    τ_f_ref = J/2 (K_p + s K_d)(θ_l − θ_f) − 1/2 K_f (τ_l + τ_f) + τ̂_f_dis

Differential mode drives θ_l − θ_f → 0, common mode τ_l + τ_f → 0. The follower's command values
(what a recording stores) are the leader's responses θ_l, θ̇_l, τ_l.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control import compiled
from retouch_console.backend.control.controller import Controller
from retouch_console.backend.control.laws import force_p, position_pd
from retouch_console.backend.control.observer_bank import ObserverBank
from retouch_console.backend.control.types import CommandValues, UnitReading


class BilateralController(Controller):
    """Leader (row 0) and follower (row 1), both driven."""

    units = ("leader", "follower")
    driven = ("leader", "follower")
    kind = compiled.BILATERAL

    def _law(self, bank: ObserverBank, recorded: dict[str, UnitReading]) -> tuple[np.ndarray, CommandValues]:
        g = self.gains
        angle, velocity, reaction = bank.angle, bank.velocity, bank.reaction
        # position_pd(J, K_p, K_d, e, ė, ½) with the ½ folded into the gains (exact)
        position = position_pd(
            bank.inertia, g.kp_half, g.kd_half, angle[::-1] - angle, velocity[::-1] - velocity, 1.0
        )
        torque = position + (force_p(g.kf, reaction[0] + reaction[1], 0.5) + bank.disturbance)
        return torque, CommandValues(angle[0], velocity[0], reaction[0])

    def _command(self, views: list[np.ndarray], recorded: dict[str, UnitReading]) -> CommandValues:
        return CommandValues(views[2], views[4], views[6])  # the leader's angle, velocity, reaction
