"""The policy in the commands: copy and retouch led by a policy (its run saved with its name),
and ``evaluate --policy`` (no torch: a ``synthetic_policy`` leads)."""

import re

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
    assert capsys.readouterr().out.strip() == "demonstrated: saved 'tube-demo-3' (24.00 s, success)"
    assert RecordingStore(tmp_path).names() == ["tube-demo-3"]  # nothing else lands in the folder
    assert main(["demonstrate", "--seed", "3", *data]) == 2  # refused before any work
    assert "exists already" in capsys.readouterr().err
