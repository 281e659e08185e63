"""The engine in as-fast-as-possible mode: bilateral takes, motion copying, ReTouch, modes.

The bilateral take presses the follower's fingers on the desk through the leader's virtual
hand, so that reaction forces are large and the law of action and reaction can be checked.
"""

import math

import numpy as np
import pytest
from runtime_helpers import make_engine, run

from retouch_console.backend.plants.virtual_hand import WaypointScript
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.engine import EASE_IN, RUN, min_jerk_path
from retouch_console.errors import RefusedError

PRESS = slice(-200, None)  # the last 0.4 s of the take: the follower pressing the desk


@pytest.fixture(scope="module")
def take(config, params, tmp_path_factory):
    """A bilateral take: the hand pulls the leader down, the follower presses on the desk."""
    from retouch_console.backend.store import RecordingStore

    store = RecordingStore(tmp_path_factory.mktemp("take"))
    engine = make_engine(config, params, store, units=("leader", "follower"))
    hand = engine.rig.hands["leader"]
    engine.handle(c.SetMode(Mode.RECORD))
    start = engine.arms["leader"].hand_pose()[0]
    down = start + np.array([0.0, 0.0, -0.2])
    hand.follow(WaypointScript([0.0, 1.0, 2.0], [start, down, down]))
    pushes = []
    for _ in range(1000):
        engine.tick()
        pushes.append(hand.joint_torque.copy())
    engine.handle(c.Stop())
    recording = store.load(engine.last_saved)
    return store, engine.last_saved, recording, np.array(pushes)


def test_bilateral_take_is_saved_with_both_units(take, config):
    _, name, rec, _ = take
    assert set(rec.units) == {"leader", "follower"}
    assert rec.n_samples == 1000 and rec.meta.controller == "bilateral"
    assert rec.joint_names == tuple(config.joint_names)
    # The follower's command values are the leader's responses.
    assert np.array_equal(rec.command.angle, rec.units["leader"].angle)
    assert np.array_equal(rec.command.torque, rec.units["leader"].reaction_torque)


def test_follower_tracks_the_leader(take):
    rec = take[2]
    error = np.abs(rec.units["leader"].angle - rec.units["follower"].angle)
    moved = np.ptp(rec.units["leader"].angle, axis=0)
    assert moved.max() > 0.3  # the hand really moved the arm
    assert np.sqrt(np.mean(error**2, axis=0)).max() < 0.03  # rad, over the take (impact included)
    assert error[PRESS].max() < 0.01  # rad, settled on the desk


def test_forces_obey_action_and_reaction(take):
    rec, pushes = take[2], take[3]
    leader = rec.units["leader"].reaction_torque[PRESS].mean(axis=0)
    follower = rec.units["follower"].reaction_torque[PRESS].mean(axis=0)
    hand = pushes[PRESS].mean(axis=0)
    strong = np.abs(leader) > 0.5  # joints that carry the press (shoulder tilt, elbow)
    assert strong.sum() >= 2
    # τ_l + τ_f ≈ 0 within 5 % of the force, and the leader's RFOB sees the hand (τ_l = −h).
    assert np.all(np.abs(leader + follower)[strong] < 0.05 * np.abs(leader)[strong])
    assert np.all(np.abs(leader + hand)[strong] < 0.1 * np.abs(leader)[strong])


def test_motion_copying_reproduces_the_take(take, config, params):
    store, name, rec, _ = take
    engine = make_engine(config, params, store, units=("follower",), save_play=True)
    engine.handle(c.SelectRecording(name))
    engine.handle(c.SetMode(Mode.PLAY))
    assert engine.phase == EASE_IN
    run(engine, config.safety.ease_in_seconds + rec.duration + 0.01)
    assert engine.mode == Mode.IDLE and engine.safety.reason is None
    copy = store.load(engine.last_saved)
    assert copy.meta.parent == name and copy.meta.controller == "motion-copying"
    follower = copy.units["follower"]
    assert np.sqrt(np.mean((follower.angle - rec.command.angle) ** 2)) < 0.01
    pressed = follower.reaction_torque[PRESS].mean(axis=0)
    original = rec.units["follower"].reaction_torque[PRESS].mean(axis=0)
    assert np.all(np.abs(pressed - original) < 0.15 * np.abs(original).max())


def start_retouch(config, params, store, name):
    """An engine whose ReTouch of ``name`` at α = 0.5 has eased in and runs."""
    engine = make_engine(config, params, store, units=("follower", "editor"))
    engine.handle(c.SelectRecording(name))
    engine.handle(c.SetAlpha(0.5))
    engine.handle(c.SetMode(Mode.RETOUCH))
    run(engine, config.safety.ease_in_seconds)
    assert engine.phase == RUN
    return engine


def retouch_take(config, params, store, name, push=None, window=(0.0, 0.0)):
    """ReTouch of ``name`` at α = 0.5; ``push`` [N·m] on the editor's joints during ``window`` [s]."""
    engine = start_retouch(config, params, store, name)

    def editor_push(arm):
        if push is not None and window[0] <= engine.recording_time < window[1]:
            arm.add_joint_force(push)

    engine.arms["editor"].add_hook(editor_push)
    run(engine, engine.recording_duration + 0.01)
    assert engine.mode == Mode.IDLE and engine.last_saved != name
    return store.load(engine.last_saved)


def test_retouch_changes_the_output_where_and_only_where_the_editor_is_pushed(take, config, params):
    store, name, rec, _ = take
    push = np.zeros(config.n_joints)
    push[0] = 1.0  # N·m on the shoulder pan: a sideways push the recording never had
    window = (0.3, 0.6)
    plain = retouch_take(config, params, store, name)
    pushed = retouch_take(config, params, store, name, push, window)
    assert pushed.meta.operation == "retouched" and pushed.meta.parent == name and pushed.meta.alpha == 0.5
    # Untouched, the editor rides along: the output is the original motion.
    assert np.sqrt(np.mean((plain.command.angle - rec.command.angle) ** 2)) < 0.01
    t = np.arange(pushed.n_samples) / pushed.rate
    change = np.abs(pushed.command.angle - plain.command.angle)
    before, during = t < window[0], (t > window[0] + 0.1) & (t < window[1])
    assert change[before].max() == 0.0  # nothing changes before the push
    assert change[during, 0].min() > 0.02  # rad: the pushed joint moved
    torque = np.abs(pushed.command.torque - plain.command.torque)[:, 0]
    assert torque[during].mean() > 0.3  # N·m: the editor's force is in the output
    assert change[during, 1:].max() < 0.5 * change[during, 0].max()  # and mainly at that joint


def test_alpha_changes_live_and_bad_alpha_is_refused(take, config, params):
    store, name, _, _ = take
    engine = make_engine(config, params, store, units=("follower", "editor"))
    engine.handle(c.SelectRecording(name))
    engine.handle(c.SetMode(Mode.RETOUCH))
    run(engine, config.safety.ease_in_seconds + 0.02)
    engine.handle(c.SetAlpha(0.9))
    assert engine.controller.alpha == 0.9
    with pytest.raises(RefusedError):
        engine.handle(c.SetAlpha(1.5))
    assert engine.controller.alpha == 0.9
    engine.handle(c.Stop())
    assert engine.mode == Mode.IDLE and store.load(engine.last_saved).meta.operation == "retouched"


def test_record_is_refused_when_the_units_poses_differ(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    q = engine.arms["leader"].angle
    q[0] += math.radians(config.safety.start_pose_margin * 180 / math.pi + 5)
    engine.arms["leader"].set_angles(q)
    with pytest.raises(RefusedError, match="differ"):
        engine.handle(c.SetMode(Mode.RECORD))
    assert engine.mode == Mode.IDLE and engine.writer is None
    engine.handle(c.SetMode(Mode.HOME))
    run(engine, config.safety.release_seconds + config.safety.ease_in_seconds + 0.02)
    assert engine.mode == Mode.IDLE
    engine.handle(c.SetMode(Mode.RECORD))  # aligned now
    assert engine.mode == Mode.RECORD
    engine.handle(c.Stop())  # the take ends (and its journal's writer with it)
    assert engine.writer is None


def test_play_eases_into_the_first_pose_without_a_jump(take, config, params):
    store, name, rec, _ = take
    engine = make_engine(config, params, store, units=("follower",))
    arm = engine.arms["follower"]
    q = arm.angle
    q[0] += 0.5
    arm.set_angles(q)
    engine.handle(c.SelectRecording(name))
    engine.handle(c.SetMode(Mode.PLAY))
    steps = []
    last = arm.angle
    while engine.phase == EASE_IN:
        engine.tick()
        steps.append(np.abs(arm.angle - last).max())
        last = arm.angle
    assert engine.phase == RUN and engine.safety.reason is None
    assert max(steps) < 0.5 * 3 / config.safety.ease_in_seconds * engine.period  # < 1.5× the peak path speed
    assert np.abs(arm.angle - rec.command.angle[0]).max() < math.radians(1)


def test_commands_that_cannot_be_done_now_are_refused(take, config, params, store):
    engine = make_engine(config, params, store, units=("follower",))
    with pytest.raises(RefusedError, match="select a recording"):
        engine.handle(c.SetMode(Mode.PLAY))
    with pytest.raises(RefusedError, match="needs the leader"):
        engine.handle(c.SetMode(Mode.RECORD))
    with pytest.raises(RefusedError, match="positive"):
        engine.handle(c.SetSpeed(0.0))
    assert engine.handle(c.SetSpeed(0.5)) == "speed ×0.5"  # slower than recorded is valid
    with pytest.raises(RefusedError):
        engine.handle(c.SetMode("dance"))
    with pytest.raises(RefusedError):
        engine.handle(c.SetHandTarget("leader", (0.1, 0.0, 0.2)))


def test_play_at_speed_k_is_k_times_shorter(take, config, params):
    store, name, rec, _ = take
    engine = make_engine(config, params, store, units=("follower",))
    engine.handle(c.SelectRecording(name))
    engine.handle(c.SetSpeed(2.0))
    engine.handle(c.SetMode(Mode.PLAY))
    run(engine, config.safety.ease_in_seconds + 0.01)
    assert engine.recording_duration == pytest.approx(rec.duration / 2, abs=engine.period)


def test_min_jerk_path_starts_and_ends_at_rest():
    start, goal = np.zeros(2), np.array([1.0, -2.0])
    angle, velocity = min_jerk_path(start, goal, 2.0, 0.0)
    assert np.allclose(angle, start) and np.allclose(velocity, 0)
    angle, velocity = min_jerk_path(start, goal, 2.0, 1.0)
    assert np.allclose(angle, 0.5 * goal) and np.allclose(velocity, 1.875 * goal / 2.0)
    angle, velocity = min_jerk_path(start, goal, 2.0, 5.0)
    assert np.allclose(angle, goal) and np.allclose(velocity, 0)


def test_retouch_take_records_the_alpha_of_every_tick(take, config, params):
    store, name, _, _ = take
    engine = start_retouch(config, params, store, name)
    run(engine, 0.5)
    engine.handle(c.SetAlpha(0.9))  # live, mid-take
    run(engine, engine.recording_duration)
    rec = store.load(engine.last_saved)
    assert rec.meta.alpha == 0.5  # the value at the start
    changed = int(np.argmax(rec.alpha != 0.5))
    assert np.all(rec.alpha[:changed] == 0.5) and np.all(rec.alpha[changed:] == 0.9)
    assert abs(changed * engine.period - 0.5) <= 2 * engine.period


def test_home_opens_the_gripper_before_it_moves_the_arm(config, params, store):
    """Home releases first (an arm leaving with its fingers round a held tube would pry them open
    and snap them past the velocity limit), then eases every joint home."""
    from retouch_console.backend.runtime.engine import RELEASE
    from retouch_console.backend.runtime.rig import home_pose, release_gripper

    engine = make_engine(config, params, store, units=("follower",))
    arm, g = engine.arms["follower"], config.gripper_index
    away = home_pose(config).copy()
    away[0] += 0.4
    away[g] = 0.05  # nearly closed, as round a tube
    arm.set_angles(away)
    engine.handle(c.SetMode(Mode.HOME))
    assert engine.phase == RELEASE
    run(engine, config.safety.release_seconds * 0.9)
    q = engine.values["follower"].angle
    assert abs(q[0] - away[0]) < 0.02  # the arm waits
    assert q[g] > away[g] + 0.5 * (release_gripper(config) - away[g])  # the fingers open
    run(engine, config.safety.release_seconds * 0.2)
    assert engine.phase == EASE_IN
    run(engine, config.safety.ease_in_seconds + 0.05)
    assert engine.mode == Mode.IDLE and engine.safety.reason is None
    assert np.allclose(engine.values["follower"].angle[:g], home_pose(config)[:g], atol=0.03)


@pytest.mark.parametrize(
    ("runtime", "message"),
    [
        ({"home_deg": [0.0] * 3}, "home_deg must list 8 angles"),
        ({"release_gripper_deg": "wide"}, "release_gripper_deg must be a number"),
        ({"release_gripper_deg": 400.0}, "release_gripper_deg is outside the gripper's limits"),
    ],
)
def test_a_bad_home_or_release_gives_one_line_naming_the_file(config, runtime, message, tmp_path):
    import json
    import re

    from retouch_console.errors import ConfigError
    from retouch_console.robot import load_robot

    text = (config.directory / "robot.toml").read_text(encoding="utf-8")
    for key, value in runtime.items():  # the [runtime] keys are unique in the file
        text = re.sub(rf"^{key} = .*$", f"{key} = {json.dumps(value)}", text, count=1, flags=re.M)
    (tmp_path / "robot.toml").write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError, match=message) as error:
        load_robot(directory=tmp_path)  # the loader checks them: nothing reads robot.toml raw
    assert "robot.toml" in str(error.value) and "\n" not in str(error.value)
