"""Motion-copying system (paper; spec "The three controllers"): a recording drives the follower.

The follower law of bilateral control with the leader's θ_l, θ̇_l, τ_l read from the recording::

    τ_f_ref = J/2 (K_p + s K_d)(θ_l − θ_f) − 1/2 K_f (τ_l + τ_f) + τ̂_f_dis

The command values of the tick are the recording's row.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control import compiled
from retouch_console.backend.control.controller import Controller
from retouch_console.backend.control.laws import force_p, position_pd
from retouch_console.backend.control.observer_bank import ObserverBank
from retouch_console.backend.control.types import CommandValues, UnitReading


class MotionCopyingController(Controller):
    """The recorded leader (a reading with velocity and reaction torque) and the driven follower."""

    units = ("leader", "follower")
    driven = ("follower",)
    kind = compiled.COPY

    def _law(self, bank: ObserverBank, recorded: dict[str, UnitReading]) -> tuple[np.ndarray, CommandValues]:
        g = self.gains
        leader = recorded["leader"]
        angle, velocity = leader.angle, leader.velocity
        # one driven row: work on (n,) views (an (n,) with (1, n) operation costs 3× one of equal shapes)
        position = position_pd(
            bank.inertia[0],
            g.kp_half[0],
            g.kd_half[0],
            angle - bank.angle[0],
            velocity - bank.velocity[0],
            1.0,
        )
        torque = (
            position + force_p(g.kf, leader.reaction_torque + bank.reaction[0], 0.5) + bank.disturbance[0]
        )
        return torque[None, :], CommandValues(angle, velocity, leader.reaction_torque)

    def _command(self, views: list[np.ndarray], recorded: dict[str, UnitReading]) -> CommandValues:
        leader = recorded["leader"]
        return CommandValues(leader.angle, leader.velocity, leader.reaction_torque)
