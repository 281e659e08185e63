"""Recordings as a bilateral policy's training pairs: the pairs line up, every phase is used,
the normalisers round-trip, and what cannot train is refused with one line."""

from dataclasses import replace

import numpy as np
import pytest

from retouch_console.backend.learn import Normalizer, training_set
from retouch_console.backend.learn.dataset import absolute, bilateral_rows
from retouch_console.errors import RefusedError
from retouch_console.robot import load_robot
from retouch_console.tools.synthetic import synthetic_recording


@pytest.fixture(scope="module")
def config():
    return load_robot()


def take(n=1003, seed=0, name="take"):
    recording = synthetic_recording(n, seed=seed)
    return recording.with_meta(name=name)


def test_each_target_is_the_command_one_policy_step_after_its_input(config):
    recording = take()
    data = training_set([recording], config)
    d = data.decimation
    assert d == 10 and data.rate == 50.0  # [policy] of robot.toml: 500 Hz / 50 Hz
    inputs, commands = bilateral_rows(recording)
    n = config.n_joints
    assert inputs.shape[1] == commands.shape[1] == 3 * n
    assert np.array_equal(inputs[:, n : 2 * n], recording.follower.velocity)  # θ, θ̇, τ_res order
    assert np.array_equal(commands[:, 2 * n :], recording.command.torque)
    for sequence in data.sequences:
        rows = np.arange(sequence.phase, recording.n_samples, d)[:-1]  # the input rows of this phase
        assert np.array_equal(sequence.inputs, inputs[rows])
        assert np.array_equal(sequence.targets[:, n:], commands[rows + d, n:])  # t + 1 step, same recording
        # the angle: the command's at t + 1 less the follower's at t; absolute() gives it back
        assert np.allclose(sequence.targets[:, :n], commands[rows + d, :n] - inputs[rows, :n])
        assert np.allclose(absolute(sequence.targets, sequence.inputs), commands[rows + d])


def test_every_phase_of_the_decimation_is_a_sequence(config):
    data = training_set([take(1003), take(500, seed=1, name="other")], config)
    assert sorted({(s.recording, s.phase) for s in data.sequences}) == sorted(
        [("take", p) for p in range(10)] + [("other", p) for p in range(10)]
    )
    # every row but the last step of each phase is an input: no row thrown away
    assert data.n_pairs == (1003 - 10) + (500 - 10)


def test_the_normalisers_round_trip_and_a_still_channel_stays_finite(config):
    recording = take()
    frozen = replace(recording.follower, angle=np.zeros_like(recording.follower.angle))  # a joint at rest
    recording = replace(recording, units={**recording.units, "follower": frozen})
    data = training_set([recording], config)
    x = data.sequences[0].inputs
    normalised = data.inputs.apply(x)
    assert np.all(np.isfinite(normalised)) and np.allclose(data.inputs.invert(normalised), x)
    rows = np.concatenate([s.inputs for s in data.sequences])
    moving = data.inputs.scale > 1e-3
    assert np.allclose(data.inputs.apply(rows)[:, moving].mean(axis=0), 0.0, atol=1e-9)
    again = Normalizer.from_dict(data.targets.to_dict())
    assert np.array_equal(again.mean, data.targets.mean) and np.array_equal(again.scale, data.targets.scale)
    with pytest.raises(ValueError):
        Normalizer.from_dict({"mean": [0.0], "scale": [0.0]})


def test_the_lineage_of_every_recording_is_kept(config):
    edited = take(seed=2, name="edit").with_meta(operation="retouched")
    edited = replace(edited, edited=np.arange(edited.n_samples) < edited.n_samples // 4)
    data = training_set([take(), edited], config)
    assert [(s.name, s.operation) for s in data.sources] == [("take", "recorded"), ("edit", "retouched")]
    assert data.sources[0].edited_share == 0.0 and data.sources[1].edited_share == pytest.approx(
        0.25, abs=0.01
    )


@pytest.mark.parametrize(
    ("change", "words"),
    [
        (lambda r: r.with_meta(robot="another_arm"), "robot 'another_arm'"),
        (lambda r: replace(r, rate=250.0), "250 Hz"),
        (lambda r: replace(r, units={"leader": r.units["leader"]}), "no follower"),
    ],
)
def test_what_cannot_train_a_policy_of_this_robot_is_refused(config, change, words):
    with pytest.raises(RefusedError, match=words):
        training_set([take(), change(take(name="bad"))], config)


def test_a_recording_with_a_non_finite_row_is_refused_naming_it(config):
    recording = take(name="holed")
    recording.command.torque[700, 3] = np.nan
    with pytest.raises(RefusedError, match=r"'holed' has 1 rows with non-finite values \(first at row 700\)"):
        training_set([recording], config)
    with pytest.raises(RefusedError, match="no recordings"):
        training_set([], config)
