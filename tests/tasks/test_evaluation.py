"""The table, the summary line and the figure from constructed trial results."""

import numpy as np

from retouch_console.backend.tasks import detector
from retouch_console.backend.tasks.detector import Verdict
from retouch_console.backend.tasks.evaluation import CONDITIONS, ConditionResult, figure, summary_line, table
from retouch_console.backend.tasks.trial import TrialResult


def result(key, label, outcomes):
    trials = []
    for seed, outcome in enumerate(outcomes):
        t = np.linspace(0.0, 1.0, 50)
        angle = np.tile(t[:, None], (1, 8)) * (seed + 1)
        trials.append(TrialResult(seed, Verdict(outcome, 0.0, 0.0, 0.0, None), None, t, angle, -angle))
    return ConditionResult(key, label, f"rec-{key}", trials)


def constructed():
    outcomes = {
        "1x": [detector.SUCCESS] * 3,
        "3x": [detector.WRONG_POSITION, detector.WRONG_POSITION, detector.NOT_INSERTED],
        "3x+retouch": [detector.SUCCESS, detector.SUCCESS, detector.AT_AN_ANGLE],
    }
    return [result(key, label, outcomes[key]) for key, label in CONDITIONS]


def test_summary_line_has_the_contracts_form():
    assert summary_line(constructed()) == "table: 1x 3/3, 3x 0/3, 3x+retouch 2/3"


def test_table_counts_failure_reasons():
    text = table(constructed())
    row = next(line for line in text.splitlines() if line.startswith("×3 without ReTouch"))
    counts = [int(v) for v in row.split()[-5:]]
    # missed, dropped, wrong position, not inserted, inserted at an angle
    assert counts == [0, 0, 2, 1, 0]


def test_figure_is_a_png_of_the_mean(tmp_path):
    path = figure(constructed(), tmp_path / "joint4.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_existing_demonstration_is_reused(tmp_path, config, hold_recording):
    from retouch_console.backend.store import RecordingStore
    from retouch_console.backend.tasks.demonstrator import DEMO_NAME, ensure_demo_recording

    store = RecordingStore(tmp_path)
    store.save(hold_recording(config, 0.05), DEMO_NAME)
    before = store.names()
    assert ensure_demo_recording(store, config) == DEMO_NAME
    assert store.names() == before


def test_pooled_line_adds_every_demonstrations_trials():
    from retouch_console.backend.tasks.evaluation import DemoResult, demo_line, pooled_line

    first = DemoResult(1, detector.SUCCESS, detector.SUCCESS, constructed())
    second_conditions = constructed()
    second_conditions[2].trials[2] = second_conditions[0].trials[0]  # a third ReTouch success
    second = DemoResult(2, detector.SUCCESS, detector.NOT_INSERTED, second_conditions)
    assert pooled_line([first, second]) == "demonstrations 2: 1x 6/6, 3x 0/6, 3x+retouch 5/6"
    assert demo_line(second).startswith("demonstration 2: 1x 3/3, 3x 0/3, 3x+retouch 3/3")
    assert "the session's: not inserted" in demo_line(second)


def test_a_noise_seed_gives_another_take_of_the_demonstration(config, monkeypatch):
    """record_demonstration(noise_seed=k) runs the arms with the task's encoder noise, seeded k."""
    from retouch_console.backend.tasks import demonstrator
    from retouch_console.backend.tasks.task_config import load_task

    task = load_task()
    engines = []
    real = demonstrator.make_engine

    def spy(*args, **kwargs):
        engines.append(real(*args, **kwargs))
        return engines[-1]

    def stop(*args, **kwargs):
        raise RuntimeError("stop after building the engine")

    monkeypatch.setattr(demonstrator, "make_engine", spy)
    monkeypatch.setattr(demonstrator, "TubeWatch", stop)
    import pytest

    with pytest.raises(RuntimeError, match="stop after"):
        demonstrator.record_demonstration(config, None, task, noise_seed=7)
    with pytest.raises(RuntimeError, match="stop after"):
        demonstrator.record_demonstration(config, None, task)
    seeded, original = engines
    assert all(arm.noise_std == task.noise_std > 0 for arm in seeded.arms.values())
    assert all(arm.noise_std == 0.0 for arm in original.arms.values())
