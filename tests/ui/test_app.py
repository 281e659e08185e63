"""Every control action through the console's Python side, on the simulation (as fast as possible)."""

import numpy as np
import pytest

from retouch_console.backend.runtime.commands import Mode
from tests.ui.conftest import record_take, settle, wait_for


def test_record_drag_and_save_makes_a_recording(console, take):
    assert console.loaded.name == take
    meta = console.store.load(take).meta
    assert meta.operation == "recorded" and meta.controller == "bilateral"
    assert take in console.recording_names
    assert any("saved" in m for _, m in console.events.items)


def test_the_handle_follows_the_mode(console, take):
    settle(console)
    assert console.scene.handle_unit is None and not console.scene.handle.visible
    outcome = console.move_hand(np.zeros(3), np.array([1.0, 0, 0, 0]))
    assert not outcome.ok and "Record" in outcome.message


def test_dragging_sets_the_leaders_virtual_hand_target(console):
    settle(console)
    assert console.record().ok
    assert console.scene.handle_unit == "leader" and console.scene.handle.visible
    target = console.scene.handle.position + np.array([0.0, 0.02, 0.0])
    assert console.move_hand(target, console.scene.handle.wxyz).ok
    expected = console._unit_base["leader"][0] + target

    def reached(s):
        return s.hand_targets["leader"] is not None and np.allclose(
            s.hand_targets["leader"].position, expected
        )

    wait_for(console, reached, what="the hand target")
    assert console.set_gripper(True).ok
    wait_for(console, lambda s: s.hand_targets["leader"].gripper == 1.0, what="the gripper")
    settle(console)


def test_play_while_recording_is_refused(console):
    settle(console)
    assert console.record().ok
    outcome = console.play()
    assert not outcome.ok and "record" in outcome.message
    assert console.state.mode == Mode.RECORD
    assert console.events.items[-1][0] == "error"
    console.stop()


def test_select_and_scrub_pose_the_ghost(console, take):
    settle(console)
    assert console.select(take).ok
    loaded = console.loaded
    t = 0.6 * loaded.duration
    assert console.scrub(t).ok
    assert np.array_equal(console.scene.arms["leader"].angles, loaded.angle[loaded.index(t)])
    assert console.plots.cursor == pytest.approx(t)
    assert console.controls.timeline.value == pytest.approx(t, abs=0.01)
    first = console.scene.arms["leader"].angles.copy()
    assert console.scrub(0.0).ok
    assert not np.array_equal(console.scene.arms["leader"].angles, first)


def test_scrub_without_a_motion_only(console, take):
    settle(console)
    console.select(take)
    assert console.play().ok
    outcome = console.scrub(0.1)
    assert not outcome.ok and "no motion runs" in outcome.message
    console.stop()


def test_play_moves_the_follower_and_the_timeline(console, take):
    settle(console)
    assert console.select(take).ok
    before = console.state.units["follower"].angle.copy()
    assert console.play().ok
    state = wait_for(console, lambda s: s.mode == Mode.PLAY and s.phase == "run", what="play to run")
    state = wait_for(console, lambda s: s.recording_time > 0.2, what="play to advance")
    assert np.max(np.abs(state.units["follower"].angle - before)) > 1e-3
    console.frame()
    assert console.controls.timeline.value > 0.0
    assert console.plots.live.time, "live samples are collected while playing"
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="play to end")


def test_retouch_alpha_is_live_and_save_keeps_the_lineage(console, take):
    settle(console)
    assert console.select(take).ok
    assert console.set_alpha(0.5).ok
    assert console.retouch().ok
    assert console.scene.handle_unit == "editor"
    wait_for(console, lambda s: s.mode == Mode.RETOUCH and s.phase == "run", what="retouch to run")
    assert console.set_alpha(0.3).ok
    wait_for(console, lambda s: s.alpha == pytest.approx(0.3), what="the new alpha")
    outcome = console.set_alpha(1.5)
    assert not outcome.ok and "between 0 and 1" in outcome.message
    assert console.runtime.state().alpha == pytest.approx(0.3)
    handle = console.scene.handle.position + np.array([0.0, 0.0, 0.02])
    assert console.move_hand(handle, console.scene.handle.wxyz).ok
    wait_for(console, lambda s: s.hand_targets["editor"] is not None, what="the editor's target")
    outcome = console.save()
    assert outcome.ok, outcome.message
    saved = console.store.load(console.loaded.name).meta
    assert saved.parent == take and saved.operation == "retouched"
    assert saved.alpha == pytest.approx(0.5)  # the α the take started with


def test_save_with_nothing_to_save_is_refused(console):
    settle(console)
    outcome = console.save()
    assert not outcome.ok and "nothing to save" in outcome.message


def test_speed_up_saves_a_derived_recording(console, take):
    settle(console)
    console.select(take)
    assert console.set_speed(2.0).ok
    outcome = console.speed_up()
    assert outcome.ok, outcome.message
    derived = console.store.load(console.loaded.name)
    assert derived.meta.parent == take and derived.meta.operation == "sped-up"
    assert derived.meta.speed_factor == pytest.approx(2.0)
    assert console.controls.speed.value == 1.0
    assert not console.set_speed(0.0).ok and console.set_speed(0.5).ok  # slower is valid, not zero
    assert console.set_speed(1.0).ok


def test_emergency_stop_from_any_client_then_reset(console):
    settle(console)
    console.arbiter.connect(901)
    console.arbiter.connect(902)
    console.arbiter.take(901)
    assert console.play(902).ok is False  # a watcher cannot act...
    assert console.emergency_stop(902).ok  # ...but can always stop the robot
    state = wait_for(console, lambda s: s.safety.state != "ok", what="the safe stop")
    assert "emergency stop" in state.safety.reason
    assert not console.record().ok
    console.arbiter.disconnect(901)
    console.arbiter.disconnect(902)
    settle(console)
    assert console.state.safety.state == "ok"


def test_a_watcher_acts_after_taking_control(console, take):
    settle(console)
    console.arbiter.connect(911)
    console.arbiter.connect(912)
    console.arbiter.take(911)
    outcome = console.select(take, 912)
    assert not outcome.ok and "Take control" in outcome.message
    assert console.take_control(912).ok
    assert console.select(take, 912).ok
    console.arbiter.disconnect(911)
    console.arbiter.disconnect(912)


def test_a_bad_file_is_a_message_and_the_console_keeps_running(console):
    settle(console)
    (console.store.root / "broken.h5").write_bytes(b"not an hdf5 file at all")
    assert console.refresh_recordings().ok
    assert "unreadable" in console.controls.listing.content
    outcome = console.select("broken")
    assert not outcome.ok and "broken" in outcome.message
    console.frame()
    assert console.runtime.running and console.state.mode == Mode.IDLE


def test_a_second_take_is_a_new_file(console, take):
    second = record_take(console, seconds=0.5)
    assert second != take and console.store.exists(take)


def test_a_drag_that_ends_rests_the_hand_on_the_leader(console):
    """In Record a drag's end leaves the hand resting on the leader where it is (a bilateral
    pair left alone falls: docs/runtime.md); so does Let go."""
    settle(console)
    assert console.record().ok
    handle = console.scene.handle
    dragged = handle.position + np.array([0.0, 0.03, 0.0])
    assert console.move_hand(dragged, handle.wxyz).ok
    expected = console._unit_base["leader"][0] + dragged
    wait_for(console, lambda s: s.phase == "run", what="the take to start")
    assert console.move_hand(dragged, handle.wxyz, phase="end").ok

    def rests(s):
        target = s.hand_targets["leader"]
        return target is not None and not np.allclose(target.position, expected)

    wait_for(console, rests, what="the hand to rest where the arm is")
    assert console.set_gripper(False).ok and console.holding
    assert console.let_go().ok and not console.holding
    wait_for(console, rests, what="Let go: the hand rests")
    settle(console)
