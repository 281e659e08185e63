"""One way in for a recording: a track checked where it is made, and a loop's leader that reads
the shared rows where they are (no copy, no scan when Play starts)."""

from dataclasses import replace

import numpy as np
import pytest
from runtime_helpers import make_engine

from retouch_console.backend.plants.recorded import RecordedLeader, Track, track_of
from retouch_console.backend.runtime import Runtime, RuntimeOptions
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.tracks import open_track, share_track
from retouch_console.errors import RecordingError
from retouch_console.tools.synthetic import synthetic_recording


def shared(recording, name):
    """A recording shared as the door shares it: (block, spec); the caller unlinks the block."""
    return share_track(track_of(recording, name), name)


def test_the_loop_s_leader_reads_the_shared_rows_where_they_are(config, params):
    recording = synthetic_recording(400, seed=3)
    engine = make_engine(config, params, None, units=("follower",))
    block, spec = shared(recording, "wander")
    other_block = None
    try:
        engine.handle(c.UseTrack(spec))
        track = engine.recording
        assert isinstance(track, Track) and track.follower is None  # a shared track: the command only
        engine.handle(c.SetMode(Mode.PLAY))
        leader = engine.leader
        pairs = [(leader.angle, track.angle), (leader.velocity, track.velocity)]
        pairs.append((leader.reaction_torque, track.torque))
        for mine, theirs in pairs:
            assert np.shares_memory(mine, theirs) and not mine.flags.writeable
        assert np.array_equal(leader.angle, recording.command.angle)
        # the block itself (the console's own mapping of it): what is written there, the leader reads
        rows = np.ndarray((3, spec.rows, spec.joints), np.float64, block.buf)
        rows[2, 5, 1] = 42.0
        assert leader.reaction_torque[5, 1] == 42.0
        rows[2, 5, 1] = recording.command.torque[5, 1]
        del rows  # no view of the console's mapping may outlive its close
        assert np.array_equal(leader.angle, recording.command.angle)
        assert np.array_equal(leader.reaction_torque, recording.command.torque)
        for _ in range(50):
            engine.tick()
        engine.handle(c.Stop())
        # Another selection replaces the track; rows of the first still handed out stay readable.
        shown = engine.values["follower"].angle.copy()
        other_block, other = shared(synthetic_recording(200, seed=4), "other")
        engine.handle(c.UseTrack(other))
        assert engine.recording_name == "other" and engine.recording.n_samples == 200
        assert np.array_equal(engine.values["follower"].angle, shown)
    finally:
        for b in (block, other_block):
            if b is not None:
                b.close()
                b.unlink()


def test_an_in_memory_recording_is_read_where_it_is_too(config, params):
    """Headless runs (tasks, trials, tests) select a store ``Recording``: the same track, over
    its own arrays."""
    recording = synthetic_recording(300, seed=5)
    engine = make_engine(config, params, None, units=("follower",))
    engine.use_recording(recording, "wander")
    assert np.shares_memory(engine.recording.follower, recording.follower.angle)
    engine.handle(c.SetMode(Mode.PLAY))
    assert np.shares_memory(engine.leader.angle, recording.command.angle)
    assert recording.command.angle.flags.writeable  # the caller's arrays are left as they were
    engine.handle(c.Stop())
    # a speed other than ×1 replays new rows, made of the checked ones
    faster = RecordedLeader.from_track(engine.recording, 2.0)
    assert not np.shares_memory(faster.angle, recording.command.angle)
    assert faster.n_samples == 150 and np.array_equal(faster.angle[1], recording.command.angle[2])


def test_a_mapped_track_is_the_shared_one(config):
    recording = synthetic_recording(64, seed=6)
    block, spec = shared(recording, "wander")
    try:
        track = open_track(spec)
        assert (spec.rows, spec.joints, spec.rate) == (64, config.n_joints, 500.0)
        assert np.array_equal(track.velocity, recording.command.velocity)
        assert track.duration == pytest.approx(recording.duration)
        with pytest.raises(ValueError):
            track.angle[0, 0] = 1.0  # read-only
    finally:
        block.close()
        block.unlink()


def bad(recording, what: str):
    command = recording.command
    if what == "nan":
        torque = command.torque.copy()
        torque[7, 2] = np.nan
        return replace(recording, command=replace(command, torque=torque))
    if what == "shape":
        return replace(recording, command=replace(command, velocity=command.velocity[:, :3]))
    if what == "empty":
        return replace(recording, command=replace(command, angle=command.angle[:0]))
    return replace(recording, joint_names=tuple(f"j{i}" for i in range(len(recording.joint_names))))


@pytest.mark.parametrize(
    ("what", "says"),
    [
        ("nan", "command torque is not finite at row 7, joint 2"),
        ("shape", "one shape"),
        ("empty", "one shape"),
        ("joints", "recorded for joints"),
    ],
)
def test_a_bad_track_is_refused_where_it_is_made(what, says, monkeypatch):
    """Refused in the console's process with one line, before anything is shared or sent."""
    recording = bad(synthetic_recording(20, seed=7), what)
    runtime = Runtime(RuntimeOptions())
    sent = []
    monkeypatch.setattr(runtime, "send", lambda command, **kw: sent.append(command))
    with pytest.raises(RecordingError, match=says) as refused:
        runtime.use_recording(recording, "bad")
    message = str(refused.value)
    assert "\n" not in message and "'bad'" in message
    assert sent == []
    if what != "joints":
        with pytest.raises(RecordingError, match=says):
            track_of(recording, "bad")
