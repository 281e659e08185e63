"""A trained policy leads in the console: chosen in the Library's Policies folder, Play runs it in
the loop's process (which reads no file: the door hands the policy over), ReTouch corrects what
it does and the take names it; a recording selected afterwards leads again."""

import numpy as np

from retouch_console.backend.runtime.commands import Mode
from retouch_console.tools.synthetic import synthetic_policy
from tests.ui.conftest import settle, wait_for


def test_a_policy_leads_play_and_retouch_and_a_recording_leads_again(console):
    settle(console)
    synthetic_policy(console.store.root / "policies" / "wander", console.config, duration=0.6)
    assert console.refresh_recordings().ok and "wander" in console.policies.names
    assert "robot       crane_x7" in console.policies.summary.content
    assert not console.policies.lead("no-such").ok  # not one of the listed policies
    assert console.policies.lead("wander").ok and console.leading_policy == "wander"

    assert console.play().ok
    state = wait_for(console, lambda s: s.mode == Mode.PLAY and s.phase == "run", what="the policy to lead")
    leader = state.units["leader"].angle  # the ghost: the policy's prediction
    assert np.all(np.isfinite(leader)) and state.recording == "wander"
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="the policy's run to end")
    assert console.state.safety.state == "ok"

    before = set(console.store.names())
    assert console.retouch().ok
    wait_for(console, lambda s: s.mode == Mode.RETOUCH and s.phase == "run", what="policy-led ReTouch")
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="the ReTouch to end")
    wait_for(console, lambda s: set(console.store.names()) - before, what="the take to be saved")
    (take,) = set(console.store.names()) - before
    meta = console.store.info(take).meta
    assert (meta.operation, meta.policy, meta.parent) == ("retouched", "wander", None)

    shown = lambda s: console.loaded is not None and console.loaded.name == take  # noqa: E731
    wait_for(console, shown, what="the take shown")
    assert console.leading_policy is None  # the saved take is selected: a recording leads again
