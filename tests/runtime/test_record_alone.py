"""Record with nobody holding the simulated leader: the pair stays where it is, no take is written.

Left alone, a four-channel bilateral pair has no stiffness in its common mode (force control
towards zero), and the DOB's lag on gravity makes it a negative damping at the home pose: the
pair used to fall from J2 ≈ 0.17 to ≈ 1.57 rad within a few seconds of Record. Now Record waits
for the leader's hand (both arms held, no take) and, when a drag ends during the take, the hand
rests on the arm where it is.
"""

import numpy as np
from runtime_helpers import run

from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.controllers import load_params
from retouch_console.backend.runtime.engine import RUN, WAIT_HAND, Engine
from retouch_console.backend.runtime.rig import build_sim_rig
from retouch_console.backend.store import RecordingStore


def gravity_engine(config, root):
    """The console's set-up: the simulated arms with gravity and the configured profile."""
    params, _ = load_params(config)
    rig = build_sim_rig(config, units=("leader", "follower"), period=params.period)
    return Engine(rig, params, RecordingStore(root))


def test_record_waits_for_the_leader_and_the_arms_stay(config, tmp_path):
    engine = gravity_engine(config, tmp_path)
    start = engine.arms["leader"].angle.copy()
    assert "starts when the leader is held" in engine.handle(c.SetMode(Mode.RECORD))
    run(engine, 6.0)  # the pair used to fall within ≈ 3.3 s
    assert engine.mode == Mode.RECORD and engine.phase == WAIT_HAND
    assert engine.writer is None, "no take is written while nobody holds the leader"
    for unit in ("leader", "follower"):
        assert np.max(np.abs(engine.arms[unit].angle[:7] - start[:7])) < 0.01
    engine.handle(c.Stop())
    assert engine.last_saved is None and not list(tmp_path.glob("*.h5"))


def test_the_take_starts_when_the_hand_holds_and_rests_after_the_drag(config, tmp_path):
    engine = gravity_engine(config, tmp_path)
    engine.handle(c.SetMode(Mode.RECORD))
    run(engine, 0.5)
    hand = engine.arms["leader"].hand_pose()[0]
    engine.handle(c.SetHandTarget("leader", tuple(hand + np.array([0.0, 0.02, 0.0]))))
    run(engine, 1.0)
    assert engine.phase == RUN and engine.writer is not None
    assert engine.time - engine.mode_start < 1.0 + 2 * engine.period  # the take starts with the hold
    reply = engine.handle(c.SetHandTarget("leader", None))
    assert "rests" in reply
    after = engine.arms["leader"].angle.copy()
    run(engine, 6.0)
    assert engine.safety.state == "ok"
    assert np.max(np.abs(engine.arms["leader"].angle[:7] - after[:7])) < 0.01
    engine.handle(c.Stop())
    assert engine.last_saved is not None
