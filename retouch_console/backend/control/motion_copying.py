"""Motion-copying system (paper; spec "The three controllers"): a recording drives the follower.

The follower law of bilateral control with the leader's θ_l, θ̇_l, τ_l read from the recording::

    τ_f_ref = J/2 (K_p + s K_d)(θ_l − θ_f) − 1/2 K_f (τ_l + τ_f) + τ̂_f_dis

The command values of the tick are the recording's row.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control import tick as kernels
from retouch_console.backend.control.controller import Controller
from retouch_console.backend.control.types import CommandValues, UnitReading


class MotionCopyingController(Controller):
    """The recorded leader (a reading with velocity and reaction torque) and the driven follower
    (the law: :func:`.laws.paper_law`)."""

    units = ("leader", "follower")
    driven = ("follower",)
    kind = kernels.COPY

    def _command(self, views: list[np.ndarray], recorded: dict[str, UnitReading], held) -> CommandValues:
        leader = recorded["leader"]
        return CommandValues(leader.angle, leader.velocity, leader.reaction_torque)
