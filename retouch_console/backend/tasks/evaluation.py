"""The paper's Table I on the simulated test-tube transfer.

Steps (paper, "Task" and "Result"): the original demonstration (bilateral control, ≈ 24 s; made
once and kept in the store), sped up ×3, one ReTouch session on the ×3 data with the scripted
editor operator, then motion copying 10 times each of: the original at ×1, the ×3 data, the
retouched ×3 data. Each trial is randomized by its seed (encoder noise, the tube's and its rack's
start ± 1 mm, every friction ± 10 %); the seeds are printed. The trials of the three conditions
share the same seeds, so the comparison is paired.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from retouch_console.backend.fanout import Fanout, SerialFanout
from retouch_console.backend.tasks.demonstrator import DEMO_NAME, ensure_demo_recording
from retouch_console.backend.tasks.detector import OUTCOMES, SUCCESS
from retouch_console.backend.tasks.task_config import TubeTask
from retouch_console.backend.tasks.trial import (
    SessionResult,
    TrialResult,
    copy_trial,
    run_retouch_session,
)
from retouch_console.robot.config import RobotConfig

#: Table rows: (key, label); the key names the condition in the last line.
CONDITIONS = (("1x", "original speed (×1)"), ("3x", "×3 without ReTouch"), ("3x+retouch", "×3 with ReTouch"))
#: Speed-up of the paper's experiment.
SPEED = 3.0


@dataclass
class ConditionResult:
    """The trials of one condition and the recording they copied."""

    key: str
    label: str
    recording: str
    trials: list[TrialResult] = field(default_factory=list)

    @property
    def successes(self) -> int:
        return sum(t.verdict.outcome == SUCCESS for t in self.trials)

    def reasons(self) -> Counter:
        """Failure class -> count."""
        return Counter(t.verdict.outcome for t in self.trials if t.verdict.outcome != SUCCESS)


def speed_up_once(store, name: str, k: float) -> str:
    """The store's ×k version of ``name`` (made if missing): ``<name>-x<k>``."""
    fast = f"{name}-x{k:g}"
    return fast if store.exists(fast) else store.speed_up(name, k)


def prepare(
    config: RobotConfig, task: TubeTask, store, log: Callable[[str], None] = print
) -> tuple[dict[str, str], SessionResult]:
    """Make (or find) the three recordings: condition key -> recording name, and the session."""
    demo = ensure_demo_recording(store, config)
    log(f"original: '{demo}' ({store.load(demo).duration:.1f} s, outcome {store.info(demo).meta.outcome})")
    fast = speed_up_once(store, demo, SPEED)
    log(f"×{SPEED:g}: '{fast}' ({store.load(fast).duration:.1f} s)")
    session = run_retouch_session(config, task, store, store.load(fast), fast)
    if session.name is None:
        from retouch_console.errors import RecordingError

        raise RecordingError(f"the ReTouch session saved nothing ({session.note or 'no take'})")
    log(
        f"ReTouch of '{fast}' by the scripted editor operator: '{session.name}' "
        f"(tube in the session: {session.verdict.outcome}; largest push {session.max_push:.1f} N, "
        f"hand's resistance {session.max_hold:.1f} N, turn {session.max_turn:.2f} N·m)"
    )
    return {"1x": demo, "3x": fast, "3x+retouch": session.name}, session


def run_copies(
    config: RobotConfig,
    task: TubeTask,
    conditions: list[tuple[str, str, object]],
    seeds: list[int],
    progress: Callable[[str, int], None] | None = None,
    tag: str = "",
    fanout: Fanout | None = None,
) -> list[ConditionResult]:
    """Every condition's recording, ``(key, label, (name, recording))``, copied once per seed, on
    ``fanout`` (serial by default: the same trials and verdicts either way, each trial's seed
    its own). ``progress(tag + key, seed)`` as each trial ends. A condition whose recording is
    None (nothing was saved to copy) counts every trial failed, run nowhere."""
    fanout = fanout or SerialFanout()
    results, calls, slots = [], [], []
    for key, label, (name, recording) in conditions:
        result = ConditionResult(key, label, name or "-")
        results.append(result)
        if recording is None:
            result.trials.extend(nothing_to_copy(config, s) for s in seeds)
            continue
        shared = fanout.put(recording)  # once per recording, not once per trial
        calls.extend((config, task, shared, s) for s in seeds)
        slots.extend((result, s) for s in seeds)

    def done(index: int, trial: TrialResult) -> None:
        if progress is not None:
            progress(tag + slots[index][0].key, slots[index][1])

    for (result, _), trial in zip(slots, fanout.map(copy_trial, calls, done)):
        result.trials.append(trial)
    return results


def nothing_to_copy(config: RobotConfig, seed: int) -> TrialResult:
    """A failed trial of a condition that saved no recording."""
    from retouch_console.backend.tasks.detector import Verdict

    empty = np.zeros((0, config.n_joints))
    verdict = Verdict("missed", 0.0, 0.0, 0.0, None)
    return TrialResult(seed, verdict, "no recording to copy", np.zeros(0), empty, empty)


def run_conditions(
    config: RobotConfig,
    task: TubeTask,
    store,
    names: dict[str, str],
    seeds: list[int],
    progress: Callable[[str, int], None] | None = None,
    tag: str = "",
    fanout: Fanout | None = None,
) -> list[ConditionResult]:
    """Every condition's recording copied once per seed; ``progress(tag + condition, seed)``."""
    conditions = [(key, label, (names[key], store.load(names[key]))) for key, label in CONDITIONS]
    return run_copies(config, task, conditions, seeds, progress, tag, fanout)


def evaluate(
    config: RobotConfig,
    task: TubeTask,
    store,
    trials: int,
    seed: int,
    progress: Callable[[str, int], None] | None = None,
    log: Callable[[str], None] = print,
    fanout: Fanout | None = None,
) -> list[ConditionResult]:
    """Run the experiment; ``progress(condition, trial)`` after every trial. The recordings are
    made here; the trials run on ``fanout``."""
    names, _ = prepare(config, task, store, log)
    seeds = [seed + i for i in range(trials)]
    log(f"seeds: {', '.join(str(s) for s in seeds)}")
    return run_conditions(config, task, store, names, seeds, progress, fanout=fanout)


@dataclass
class DemoResult:
    """One whole experiment on a demonstration recorded with encoder-noise seed ``noise_seed``."""

    noise_seed: int
    demo_outcome: str | None
    session_outcome: str
    conditions: list[ConditionResult]


def each_demonstration(
    config: RobotConfig,
    task: TubeTask,
    noise_seeds: list[int],
    prepare_one: Callable[[object], object],
    run_one: Callable[[object, int, object], object],
    line: Callable[[object], str],
    log: Callable[[str], None] = print,
    fanout: Fanout | None = None,
    finished: Callable[[object], None] | None = None,
) -> list:
    """A study repeated on independently recorded demonstrations: for each encoder-noise seed a
    demonstration recorded in a scratch store, ``prepare_one(store)`` (a RecordingError there is
    logged and that demonstration left out), ``run_one(store, noise_seed, prepared)``. Each
    demonstration is one call of ``fanout`` (its scratch store on the worker that runs it);
    each result is logged as ``line(result)`` in seed order as soon as it and those before it
    are done, then ``finished(result)``. Returns the results in seed order."""
    fanout = fanout or SerialFanout()
    calls = [(config, task, noise_seed, prepare_one, run_one) for noise_seed in noise_seeds]
    out = []
    for _, (result, refused) in fanout.in_order(one_demonstration, calls):
        if refused is not None:
            log(refused)
            continue
        log(line(result))
        if finished is not None:
            finished(result)
        out.append(result)
    return out


def one_demonstration(config: RobotConfig, task: TubeTask, noise_seed: int, prepare_one, run_one):
    """One demonstration of :func:`each_demonstration` in a scratch store of its own:
    ``(result, None)``, or ``(None, why)`` when ``prepare_one`` refused it."""
    import tempfile

    from retouch_console.backend.store import RecordingStore
    from retouch_console.backend.tasks.demonstrator import record_demonstration
    from retouch_console.errors import RecordingError

    with tempfile.TemporaryDirectory() as scratch:
        store = RecordingStore(scratch)
        record_demonstration(config, store, task, noise_seed=noise_seed)
        try:
            prepared = prepare_one(store)
        except RecordingError as exc:
            return None, f"demonstration {noise_seed}: {exc}"
        return run_one(store, noise_seed, prepared), None


def evaluate_demonstrations(
    config: RobotConfig,
    task: TubeTask,
    noise_seeds: list[int],
    trials: int,
    seed: int,
    progress: Callable[[str, int], None] | None = None,
    log: Callable[[str], None] = print,
    fanout: Fanout | None = None,
) -> list[DemoResult]:
    """The experiment repeated on independently recorded demonstrations (each with its own
    encoder-noise seed, in a scratch store): a table that rests on one demonstration and one
    ReTouch session is one sample; this shows how much it depends on them. On a fan-out each
    demonstration is one call (its trials serial in it)."""
    seeds = list(range(seed, seed + trials))
    serial = fanout is None or isinstance(fanout, SerialFanout)
    live = progress if serial else None  # a worker cannot reach this process's bar

    def run_one(store, noise_seed: int, prepared) -> DemoResult:
        names, session = prepared
        demo_outcome = store.info(names["1x"]).meta.outcome
        conditions = run_conditions(config, task, store, names, seeds, live, f"demo {noise_seed} ")
        return DemoResult(noise_seed, demo_outcome, session.verdict.outcome, conditions)

    def prepare_one(store):
        return prepare(config, task, store, lambda text: None)

    def finished(result: DemoResult) -> None:
        if progress is not None and not serial:
            for condition in result.conditions:
                for trial in condition.trials:
                    progress(f"demo {result.noise_seed} {condition.key}", trial.seed)

    return each_demonstration(
        config, task, noise_seeds, prepare_one, run_one, demo_line, log, fanout, finished
    )


def demo_line(result: DemoResult) -> str:
    """One demonstration's results in a line."""
    rows = ", ".join(f"{r.key} {r.successes}/{len(r.trials)}" for r in result.conditions)
    return (
        f"demonstration {result.noise_seed}: {rows} (the demonstration's tube: {result.demo_outcome}; "
        f"the session's: {result.session_outcome})"
    )


def pooled_line(results: list[DemoResult]) -> str:
    """``demonstrations N: 1x a/n, 3x b/n, 3x+retouch c/n`` over every demonstration's trials."""
    rows = []
    for i, (key, _) in enumerate(CONDITIONS):
        done = sum(r.conditions[i].successes for r in results)
        total = sum(len(r.conditions[i].trials) for r in results)
        rows.append(f"{key} {done}/{total}")
    return f"demonstrations {len(results)}: " + ", ".join(rows)


def table(results: list[ConditionResult]) -> str:
    """The success-rate table with failure reasons, as text."""
    failures = [o for o in OUTCOMES if o != SUCCESS]
    head = f"{'condition':<24} {'success':>9}  " + "  ".join(f"{f:>20}" for f in failures)
    lines = [head, "-" * len(head)]
    for r in results:
        reasons = r.reasons()
        lines.append(
            f"{r.label:<24} {r.successes:>4}/{len(r.trials):<4}  "
            + "  ".join(f"{reasons.get(f, 0):>20}" for f in failures)
        )
    return "\n".join(lines)


def per_trial(results: list[ConditionResult]) -> str:
    """One line per trial: seed, outcome, tilt [°], bottom height [mm], offset [mm]."""
    lines = []
    for r in results:
        for t in r.trials:
            v = t.verdict
            lines.append(
                f"{r.key:<11} seed {t.seed:<6} {v.outcome:<21} tilt {np.degrees(v.tilt):5.2f}° "
                f"bottom {v.bottom_height * 1000:6.1f} mm  axis {v.offset * 1000:6.1f} mm from the hole"
                + (f"  ({t.note})" if t.note else "")
            )
    return "\n".join(lines)


def summary_line(results: list[ConditionResult]) -> str:
    """``table: 1x a/n, 3x b/n, 3x+retouch c/n``."""
    return "table: " + ", ".join(f"{r.key} {r.successes}/{len(r.trials)}" for r in results)


def mean_response(trials: list[TrialResult], joint: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Time [s], mean angle [rad] and mean reaction torque [N·m] of one joint over the trials
    (truncated to the shortest trial)."""
    n = min(len(t.time) for t in trials)
    time = trials[0].time[:n]
    angle = np.mean([t.angle[:n, joint] for t in trials], axis=0)
    torque = np.mean([t.reaction_torque[:n, joint] for t in trials], axis=0)
    return time, angle, torque


def figure(results: list[ConditionResult], path: Path, joint: int = 3) -> Path:
    """Joint ``joint`` (0-based; 3 = joint 4)'s angle and reaction torque, mean of the trials of
    ×3 without and with ReTouch (the paper's Fig. "Results"), saved as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_angle, ax_torque) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for r, color in zip([r for r in results if r.key != "1x"], ("tab:red", "tab:blue")):
        time, angle, torque = mean_response(r.trials, joint)
        ax_angle.plot(time, angle, color=color, label=f"{r.label} ({r.successes}/{len(r.trials)})")
        ax_torque.plot(time, torque, color=color)
    ax_angle.set_ylabel(f"joint {joint + 1} angle [rad]")
    ax_torque.set_ylabel(f"joint {joint + 1} reaction torque [N·m]")
    ax_torque.set_xlabel("time in the ×3 recording [s]")
    ax_angle.legend(loc="best")
    n = len(results[-1].trials)
    ax_angle.set_title(f"Follower's joint {joint + 1}, mean of {n} trials (simulated test-tube transfer)")
    for ax in (ax_angle, ax_torque):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def trial_record(condition: str, trial: TrialResult) -> dict:
    """One trial as saved by ``evaluate --results``: its condition, seed, verdict and figures
    (floats exact: JSON writes the shortest repr that reads back to the same bits), and a
    SHA-256 of its traces at every tick (time, angle, reaction torque), so two runs compare
    bit for bit."""
    v = trial.verdict
    return {
        "condition": condition,
        "seed": trial.seed,
        "outcome": v.outcome,
        "tilt": float(v.tilt),
        "bottom_height": float(v.bottom_height),
        "offset": float(v.offset),
        "hole": v.hole,
        "note": trial.note,
        "policy_steps": int(trial.policy_steps),
        "late": int(trial.late),
        "traces_sha256": trial.digest(),
    }


def condition_records(results: list[ConditionResult], tag: str = "") -> list[dict]:
    """Every trial of ``results`` as :func:`trial_record` rows (condition ``tag + key``)."""
    return [trial_record(tag + r.key, t) for r in results for t in r.trials]


def save_records(path: Path, command: str, records: list[dict]) -> Path:
    """The per-trial records as one JSON file, replaced whole (a reader never sees half)."""
    import json
    import os

    from retouch_console.backend.store.atomic import temporary_path

    path = Path(path).expanduser()
    text = json.dumps({"command": command, "trials": records}, indent=1, ensure_ascii=False) + "\n"
    scratch = temporary_path(path.parent, path.name)
    try:
        scratch.write_text(text, encoding="utf-8")
        os.replace(scratch, path)
    finally:
        scratch.unlink(missing_ok=True)
    return path


__all__ = ["DEMO_NAME", "evaluate", "figure", "per_trial", "summary_line", "table"]
