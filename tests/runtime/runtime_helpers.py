"""Helpers of the runtime tests: a model without gravity, an engine on a rig, running it."""

import numpy as np

from retouch_console.backend.control import ControlParams, NominalModel
from retouch_console.backend.control.nominal import paper_inertia_tables
from retouch_console.backend.plants.virtual_hand import WaypointScript
from retouch_console.backend.runtime.engine import Engine
from retouch_console.backend.runtime.rig import build_sim_rig


def weightless_params(config):
    """The paper's inertia and friction without gravity, for a plant without gravity.

    Used until the simulated arm's identified profile exists: the runtime's wiring is tested on
    a plant whose nominal model fits (a wrong gravity model shows up as a fake reaction force).
    """
    tables = paper_inertia_tables(config, "weightless", {})
    return ControlParams.from_config(config, NominalModel.from_tables(config, tables))


def make_engine(config, params, store, units=("leader", "follower", "editor"), **kwargs):
    """An engine on a simulated rig of ``units`` (desk scene); no gravity for a weightless model."""
    rig = build_sim_rig(config, units=units, period=params.period)
    if params.model.name == "weightless":
        for arm in rig.arms.values():
            arm.model.opt.gravity[:] = 0.0
    return Engine(rig, params, store, **kwargs)


def run(engine, seconds):
    for _ in range(int(round(seconds / engine.period))):
        engine.tick()


def sideways_script(arm, distance=0.04, seconds=1.0, hold=0.5):
    """Hand waypoints: from the hand's pose now, ``distance`` [m] along world y and back."""
    start = arm.hand_pose()[0]
    side = start + np.array([0.0, distance, 0.0])
    return WaypointScript([0.0, seconds, seconds + hold, 2 * seconds + hold], [start, side, side, start])


def start_take(engine):
    """Record, with the leader's virtual hand holding it where it is (a take starts once held)."""
    from retouch_console.backend.runtime import commands as c
    from retouch_console.backend.runtime.commands import Mode

    engine.handle(c.SetMode(Mode.RECORD))
    engine.handle(c.SetHandTarget("leader", tuple(engine.arms["leader"].hand_pose()[0])))
