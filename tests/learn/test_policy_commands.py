"""The policy in the commands: copy and retouch led by a policy (its run saved with its name),
and ``evaluate --policy`` (no torch: a ``synthetic_policy`` leads)."""

import re

import numpy as np
import pytest

from retouch_console.backend.store import RecordingStore
from retouch_console.cli import main
from retouch_console.tools.synthetic import synthetic_policy, synthetic_recording


@pytest.fixture()
def world(tmp_path):
    store = RecordingStore(tmp_path / "data")
    store.save(synthetic_recording(500, seed=1), "take")
    policy = synthetic_policy(tmp_path / "data" / "policies" / "wander", duration=0.6)
    return store, policy


def test_a_policy_led_retouch_is_saved_as_an_edit_of_what_the_policy_did(world, capsys):
    store, policy = world
    args = ["retouch", "--policy", str(policy), "--push", "0,2,0@0.1-0.4", "--alpha", "0.5"]
    assert main([*args, "--data-dir", str(store.root), "--no-progress"]) == 0
    out = capsys.readouterr().out
    name = re.search(r"retouched: saved '([^']+)'", out).group(1)
    meta = store.load(name).meta
    assert (meta.operation, meta.policy, meta.parent, meta.alpha) == ("retouched", "wander", None, 0.5)
    assert store.load(name).duration == pytest.approx(0.6, abs=0.01)
    assert main(["inspect", name, "--data-dir", str(store.root)]) == 0
    assert "led by      policy 'wander'" in capsys.readouterr().out


def test_a_policy_led_copy_is_saved_as_the_policy_s_run(world, capsys):
    store, policy = world
    assert main(["copy", "--policy", str(policy), "--data-dir", str(store.root), "--no-progress"]) == 0
    name = re.search(r"copy: saved '([^']+)'", capsys.readouterr().out).group(1)
    meta = store.load(name).meta
    assert (meta.operation, meta.policy, meta.controller) == ("policy-run", "wander", "motion-copying")


@pytest.mark.parametrize(
    ("extra", "said"),
    [
        (["take"], "give the recording NAME or --policy POLICY"),
        (["--speed", "2"], "leave out --speed, --segment"),
        (["--segment", "0.1-0.3"], "leave out --speed, --segment"),
    ],
)
def test_a_policy_with_what_only_a_recording_takes_is_refused_in_one_line(world, capsys, extra, said):
    store, policy = world
    code = main(["retouch", "--policy", str(policy), *extra, "--data-dir", str(store.root), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and said in err and len(err.strip().splitlines()) == 1
    assert store.names() == ["take"]  # nothing written


def test_a_folder_that_is_not_a_policy_is_refused_in_one_line(world, tmp_path, capsys):
    store, _ = world
    code = main(["copy", "--policy", str(tmp_path), "--data-dir", str(store.root), "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and "not a policy folder (no config.json)" in err


def test_evaluate_policy_prints_each_trial_and_the_policy_line(world, capsys):
    _, policy = world
    assert main(["evaluate", "--policy", str(policy), "--trials", "2", "--seed", "5", "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert "seeds: 5, 6" in out
    assert len(re.findall(r"^policy seed [56] ", out, re.M)) == 2
    assert re.search(r"late 0/\d+", out)  # headless: every prediction in time
    assert re.search(r"^policy: [0-2]/2 \(task 0\.60 s\)$", out, re.M)


def test_demonstrate_records_the_tube_transfer_under_its_seed(tmp_path, capsys):
    data = ["--data-dir", str(tmp_path)]
    assert main(["demonstrate", "--seed", "3", *data]) == 0
    said, saved = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(
        r"seed 3: tube \([+-]\d\.\d\d, [+-]\d\.\d\d\) mm, friction ×\d\.\d{3}, segment times"
        r" ×\d\.\d{3}\.\.×\d\.\d{3}, encoder noise 0\.5 mrad",
        said,
    )
    assert saved == "demonstrated: saved 'tube-demo-3' (24.00 s, success)"
    assert RecordingStore(tmp_path).names() == ["tube-demo-3"]  # nothing else lands in the folder
    assert main(["demonstrate", "--seed", "3", *data]) == 2  # refused before any work
    assert "exists already" in capsys.readouterr().err


def test_a_demonstration_seed_varies_the_scene_and_the_timing_within_the_trials_bounds():
    from retouch_console.backend.tasks.demonstrator import (
        demo_variation,
        demonstration_waypoints,
        varied_waypoints,
    )
    from retouch_console.backend.tasks.task_config import load_task
    from retouch_console.robot import load_robot

    task = load_task()
    nominal = demonstration_waypoints(load_robot(), task)
    segments = len(nominal.times) - 1
    draws = [demo_variation(task, k, segments) for k in range(1, 21)]
    for v in draws:
        assert max(abs(c) for c in v.tube_offset) <= task.tube_offset
        assert abs(v.friction_scale - 1.0) <= task.friction_scale
        assert v.segment_factors.shape == (segments,) and abs(v.segment_factors - 1.0).max() <= 0.03
        assert v.noise_std == task.noise_std
    assert len({v.tube_offset for v in draws}) == len(draws)  # every seed another scene
    again = demo_variation(task, 7, segments)
    assert again.tube_offset == draws[6].tube_offset
    assert (again.segment_factors == draws[6].segment_factors).all()
    varied = varied_waypoints(nominal, draws[0])
    assert varied.duration == nominal.duration and (np.diff(varied.times) > 0).all()
    assert not np.allclose(varied.times, nominal.times)
    moved = varied.positions - nominal.positions
    assert np.allclose(moved[1:5, :2], draws[0].tube_offset)  # the hand reaches for the tube where it is
    assert np.allclose(moved[5:], 0.0) and np.allclose(moved[:, 2], 0.0)
    assert varied_waypoints(nominal, None) is nominal


def test_the_same_demonstration_seed_gives_the_same_recording_bit_for_bit(tmp_path, capsys):
    for folder in ("a", "b"):
        assert main(["demonstrate", "--seed", "4", "--data-dir", str(tmp_path / folder)]) == 0
    capsys.readouterr()
    a, b = (RecordingStore(tmp_path / f).load("tube-demo-4") for f in ("a", "b"))
    assert np.array_equal(a.units["follower"].angle, b.units["follower"].angle)
    assert np.array_equal(a.command.torque, b.command.torque)
