"""What a new user hit in the first hour, through the console's Python side (simulation, unpaced)."""

import math

import numpy as np
import pytest

from retouch_console.ui.library import origin_label
from tests.ui.conftest import record_take, settle, wait_for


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


def test_at_speed_2_the_timeline_and_cursor_are_in_recording_time(console, take):
    settle(console)
    assert console.select(take).ok and console.set_speed(2.0).ok
    assert console.play().ok
    state = wait_for(console, lambda s: s.phase == "run" and s.recording_time > 0.2, what="play at ×2")
    console.frame()
    t = console.controls.timeline.value
    assert t == pytest.approx(console.state.recording_time * 2.0, abs=0.05)
    assert console.plots.cursor == pytest.approx(t, abs=0.05)
    assert f"/ {console.loaded.duration:.2f} s (wall" in console.status.content
    assert state.recording_duration == pytest.approx(console.loaded.duration / 2, abs=0.01)
    wait_for(console, lambda s: s.mode == "idle", what="the end of play")
    assert console.set_speed(1.0).ok


def test_starting_during_a_motion_says_why_not_the_speed(console, take):
    settle(console)
    assert console.select(take).ok and console.play().ok
    for action in (console.retouch, console.play):
        outcome = action()
        assert not outcome.ok and "while play runs; Stop first" in outcome.message
        assert "speed" not in outcome.message
    console.stop()


def test_an_emergency_stop_is_said_once(console):
    settle(console)
    before = len(console.events.items)
    assert console.emergency_stop().ok
    wait_for(console, lambda s: s.safety.state == "off", what="torque off")
    console.frame()
    said = console.events.items[before:]
    assert [level for level, _ in said] == ["stop"], said
    assert "emergency stop" in said[0][1]
    settle(console)


def test_a_save_is_said_once_naming_the_new_recording(console):
    settle(console)
    before = len(console.events.items)
    name = record_take(console, seconds=0.5)
    said = [m for _, m in console.events.items[before:] if "saved" in m]
    assert len(said) == 1 and f"'{name}'" in said[0] and "recorded" in said[0], said


def test_status_follows_the_scrub_and_names_the_take_during_record(console, take):
    settle(console)
    assert console.select(take).ok
    t = round(0.5 * console.loaded.duration, 2)
    assert console.scrub(t).ok
    console.frame()
    assert f"at {t:.2f} / {console.loaded.duration:.2f} s" in console.status.content
    # one time in the recording's own seconds; the mode's are named as the mode's
    assert "**t**" not in console.status.content and "**Mode** idle for " in console.status.content
    assert console.record().ok
    console.frame()
    assert "**Take** not started" in console.status.content and take not in console.status.content
    console.stop()


def test_origins_are_named_by_what_made_them(console, take):
    settle(console)
    assert console.select(take).ok and console.set_speed(2.0).ok
    assert console.speed_up().ok
    # one name for it in the page and in `list`: the file's own
    assert "sped-up" in console.controls.info.content and "re-timed" not in console.controls.info.content
    assert "sped-up" in console.library.listing.content
    meta = console.store.load(take).meta
    assert origin_label(meta) == "recorded"
    assert origin_label(meta.with_(operation="recorded", controller="motion-copying")) == "copied"
    assert origin_label(meta.with_(operation="copied")) == "copied"


def test_the_push_pad_pushes_the_leader_with_the_force_asked(console):
    settle(console)
    assert not console.push_pad.start("+y").ok  # nothing to push while idle: refused
    assert console.record().ok
    limit = console.config.virtual_hand
    for hold in (math.nan, 1e308, 0.0, limit.max_push_seconds + 0.5):  # a push that never ends, ...
        console.push_pad.hold.value = hold  # (the page's value, were it not screened)
        assert not console.push_pad.start("+y", force=4.0).ok, hold
    console.push_pad.hold.value = 3.0
    for force in (math.nan, 1e308, limit.max_push + 0.5):
        assert not console.push_pad.start("+y", force=force).ok, force
    assert console.push_pad.push is None
    kinematics = console.push_pad.kinematics
    start = kinematics.hand_pose(console.state.units["leader"].angle)[0]
    assert console.push_pad.start("+y", force=4.0).ok
    first = wait_for(console, lambda s: s.hand_targets["leader"] is not None, what="the push").hand_targets
    base = console._unit_base["leader"][0]
    # the first target: the hand where it was, plus F / k along +y (the hand's spring pulls with F)
    offset = np.asarray(first["leader"].position) - (base + start)
    assert offset == pytest.approx([0.0, 4.0 / console.push_pad.stiffness, 0.0], abs=0.002)
    state = wait_for(console, lambda s: s.phase == "run" and s.mode_time > 0.8, what="the push to act")
    moved = kinematics.hand_pose(state.units["leader"].angle)[0] - start
    assert moved[1] > 0.01 and abs(moved[1]) > 3 * max(abs(moved[0]), abs(moved[2])), moved
    assert console.push_pad.stop_push().ok and console.push_pad.push is None
    console.stop()


def test_force_arrows_show_the_hands_force(console, take):
    settle(console)
    assert console.select(take).ok
    loaded = console.loaded
    k = int(np.argmax(np.abs(loaded.torque[:, 1])))
    assert console.scrub(float(loaded.time[k])).ok
    force = console.force_arrows.forces.get("leader")
    assert force is not None
    position, expected = console.force_arrows.force.at(loaded.angle[k], loaded.torque[k])
    assert np.allclose(force, expected)
