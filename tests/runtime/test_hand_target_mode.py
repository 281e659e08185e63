"""A hand target sent for a mode that has ended by the time it arrives is ignored, not refused.

The console tags its drag's targets with the mode it drives (SetHandTarget.mode): one that
reaches the loop after Stop, the recording's end or a safe stop would otherwise hold an arm
that nothing drives any more. Refusals that say something is wrong stay refusals.
"""

import numpy as np
import pytest
from runtime_helpers import make_engine, run

from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.errors import RefusedError


def test_a_target_for_the_mode_that_runs_is_set_and_one_for_an_ended_mode_is_ignored(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    hand = engine.rig.hands["leader"]
    target = tuple(engine.arms["leader"].hand_pose()[0] + np.array([0.0, 0.01, 0.0]))
    engine.handle(c.SetMode(Mode.RECORD))
    assert engine.handle(c.SetHandTarget("leader", target, mode=Mode.RECORD)) == "leader hand target set"
    run(engine, 0.1)
    assert engine.writer is not None  # the hold started the take
    engine.handle(c.Stop())
    hand.release()  # as the console lets go at a mode's end
    reply = engine.handle(c.SetHandTarget("leader", target, mode=Mode.RECORD))
    assert reply == "leader hand target ignored: sent for record, idle now"
    assert hand.target is None
    assert engine.handle(c.SetHandTarget("leader", None, mode="record")).endswith("idle now")
    assert engine.handle(c.SetHandTarget("leader", target)) == "leader hand target set"  # untagged: any mode
    engine.trip("test")
    assert "ignored" in engine.handle(c.SetHandTarget("leader", target, mode=Mode.RECORD))


def test_what_is_wrong_is_still_refused_whatever_the_mode(config, params, store):
    engine = make_engine(config, params, store, units=("follower",))
    with pytest.raises(RefusedError, match="no virtual hand"):
        engine.handle(c.SetHandTarget("leader", (0.1, 0.0, 0.2), mode=Mode.RECORD))
    engine = make_engine(config, params, store, units=("leader", "follower"))
    with pytest.raises(RefusedError, match="unknown mode 'dance'"):
        engine.handle(c.SetHandTarget("leader", (0.1, 0.0, 0.2), mode="dance"))
    engine.handle(c.SetMode(Mode.RECORD))
    with pytest.raises(RefusedError, match="finite"):
        engine.handle(c.SetHandTarget("leader", (np.nan, 0.0, 0.2), mode=Mode.RECORD))
