"""A short deterministic trial (a recording that holds the home pose: the tube is never picked)."""

from dataclasses import replace

import numpy as np

from retouch_console.backend.runtime.rig import home_pose
from retouch_console.backend.tasks import detector
from retouch_console.backend.tasks.trial import run_trial, variation_for


def test_holding_still_misses_the_tube_deterministically(config, task, hold_recording):
    # A short ease-in and settle keep the trial to about a second of simulated time.
    config = replace(config, safety=replace(config.safety, ease_in_seconds=0.2))
    task = replace(task, settle_seconds=0.2)
    recording = hold_recording(config)
    first = run_trial(config, task, recording, seed=7)
    again = run_trial(config, task, recording, seed=7)
    assert first.verdict.outcome == detector.MISSED
    assert first.verdict == again.verdict
    assert first.angle.shape == (len(first.time), config.n_joints) and len(first.time) > 0
    np.testing.assert_array_equal(first.angle, again.angle)
    assert np.abs(first.angle - home_pose(config)).max() < 0.05


def test_variation_is_seeded_and_bounded(task):
    a, noise = variation_for(task, 3)
    b, _ = variation_for(task, 3)
    c, _ = variation_for(task, 4)
    assert a == b and a != c
    assert noise == task.noise_std
    for seed in range(20):
        v, _ = variation_for(task, seed)
        assert max(abs(x) for x in v.tube_offset) <= task.tube_offset
        assert abs(v.friction_scale - 1.0) <= task.friction_scale


def test_a_fanned_out_trial_sends_thinned_traces_with_the_digest_of_every_tick(config, task, hold_recording):
    from retouch_console.backend.tasks.trial import copy_trial

    config = replace(config, safety=replace(config.safety, ease_in_seconds=0.2))
    task = replace(task, settle_seconds=0.2, trace_rate=100.0)
    recording = hold_recording(config)
    full = run_trial(config, task, recording, seed=7)
    sent = copy_trial(config, task, recording, 7)
    every = int(round(1.0 / (config.control.period * task.trace_rate)))
    assert every == 5
    np.testing.assert_array_equal(sent.time, full.time[::every])
    np.testing.assert_array_equal(sent.angle, full.angle[::every])
    np.testing.assert_array_equal(sent.reaction_torque, full.reaction_torque[::every])
    assert sent.verdict == full.verdict
    # the digest is of every tick: it tells two full paths apart, not only the rows sent
    assert sent.digest() == full.digest()
    between = np.arange(len(full.time))[:, None] % every == 1  # rows that are not sent
    nudged = replace(full, angle=full.angle + np.where(between, 1e-12, 0.0))
    assert nudged.digest() != full.digest()
    assert nudged.thinned(every).digest() != sent.digest()
