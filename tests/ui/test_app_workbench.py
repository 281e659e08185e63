"""What a new user hit in the first hour, through the console's Python side (simulation, unpaced)."""

import numpy as np

from tests.ui.conftest import settle, wait_for


def test_record_with_nobody_holding_the_leader_keeps_the_arms_still(console):
    settle(console)
    assert console.home().ok
    wait_for(console, lambda s: s.mode == "idle", what="home")
    before = len(console.store.list())
    start = console.state.units["leader"].angle.copy()
    outcome = console.record()
    assert outcome.ok and "starts when the leader is held" in outcome.message
    t0 = console.state.mode_time
    state = wait_for(console, lambda s: s.mode_time - t0 >= 5.0, what="5 s of Record")  # fell in ≈ 3 s
    assert state.mode == "record" and "waiting" in state.phase and state.safety.state == "ok"
    for unit in ("leader", "follower"):
        assert np.max(np.abs(state.units[unit].angle[:7] - start[:7])) < 0.01, unit
    assert "waiting for the leader" in console.status.content
    console.stop()
    assert len(console.store.list()) == before, "no junk take"


def test_the_take_starts_with_the_drag_and_the_arm_rests_after_it(console):
    settle(console)
    assert console.record().ok
    handle = console.scene.handle
    assert console.move_hand(handle.position + np.array([0.0, 0.02, 0.0]), handle.wxyz).ok
    wait_for(console, lambda s: s.phase == "run", what="the take to start")
    assert console.move_hand(handle.position, handle.wxyz, phase="end").ok
    rested = wait_for(console, lambda s: s.mode_time > 1.0, what="the drag's end").units["leader"].angle
    state = wait_for(console, lambda s: s.mode_time > 5.0, what="4 s after the drag")
    assert state.safety.state == "ok"
    moved = np.abs(state.units["leader"].angle - rested)
    # shoulder and elbow stay; the wrist's redundant twists settle a little in the hand's null space
    assert moved[:4].max() < 0.01 and moved[4:7].max() < 0.06, moved
    assert console.save().ok
