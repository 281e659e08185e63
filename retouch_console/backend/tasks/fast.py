"""``evaluate --fast``: the task faster than the paper, by time-domain editing.

The paper's best is the whole task at ×3 (8 s of our 24 s demonstration) with ReTouch done in
real time at ×3. Here (numbers in ``[fast]`` of the task file):

1. **re-timing**: the demonstration re-timed by a piecewise speed profile, fast where the motion is
   free, slower through the grasp, the snatch out of rack A and the insertion;
2. **segment edit**: one segment of the re-timed recording (carry, alignment, insertion) ReTouched
   by the scripted editor operator (its 200 ms delay and force limits unchanged) at a slower edit
   speed, after a lead-in at the recording's own speed, and spliced back;
3. against the **uniform speed-up** of the same duration, copied as it is (``copy``) and ReTouched
   in real time at that speed by the same operator, the paper's way (``realtime-retouch``).

Every recording is copied ``trials`` times with the usual randomized trials and detector. The
re-timed recording alone is copied too, so the table says what each part gave.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from retouch_console.backend.tasks.demonstrator import ensure_demo_recording
from retouch_console.backend.tasks.evaluation import ConditionResult, each_demonstration
from retouch_console.backend.tasks.task_config import TASK_FILE, TubeTask
from retouch_console.backend.tasks.trial import SessionResult, run_retouch_session
from retouch_console.errors import ConfigError, RecordingError
from retouch_console.robot.config import RobotConfig, read_toml

#: Table rows: (key, label). The last line names copy, realtime-retouch and time-domain.
FAST_CONDITIONS = (
    ("copy", "uniform speed-up"),
    ("realtime-retouch", "uniform + live ReTouch"),
    ("re-timed", "re-timed only"),
    ("time-domain", "re-timed + segment edit"),
)


@dataclass(frozen=True)
class FastSchedule:
    """``[fast]`` of the task file: the profile (demonstration seconds), its border [s], the
    segment [s of the demonstration], edit speed, blend [s] and α of the segment edit."""

    profile: str
    border: float
    segment: tuple[float, float]
    edit_speed: float
    blend: float
    alpha: float

    @classmethod
    def load(cls, raw: dict | None = None) -> FastSchedule:
        table = (raw if raw is not None else read_toml(TASK_FILE)).get("fast")
        if not isinstance(table, dict):
            raise ConfigError(f"{TASK_FILE}: lacks the [fast] table")
        try:
            segment = tuple(float(v) for v in table["segment"])
            schedule = cls(
                str(table["profile"]),
                float(table["border"]),
                (segment[0], segment[1]),
                float(table["edit_speed"]),
                float(table["blend"]),
                float(table["alpha"]),
            )
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise ConfigError(
                f"{TASK_FILE}: [fast] needs profile, border, segment [t0, t1], edit_speed, blend,"
                f" alpha ({exc})"
            ) from None
        return schedule


def retimed_once(store, demo: str, schedule: FastSchedule) -> str:
    """The store's re-timing of ``demo`` by the schedule's profile (made if missing)."""
    from retouch_console.backend.edits.time_warp import SpeedProfile

    for info in store.list():
        m = info.meta
        if (
            m is not None
            and m.parent == demo
            and m.speed_profile == SpeedProfile.parse(schedule.profile).__str__()
        ):
            if m.profile_border == schedule.border and not m.incomplete:
                return info.name
    return store.retime(demo, SpeedProfile.parse(schedule.profile, schedule.border))


def segment_in(recording, demo_times: tuple[float, float]) -> tuple[float, float]:
    """Demonstration times [s] as times of a re-timed recording (by its ``source_time``)."""
    if recording.source_time is None:
        raise RecordingError("the re-timed recording has no source_time")
    own = recording.time - recording.time[0]
    t0, t1 = (float(np.interp(t, recording.source_time, own)) for t in demo_times)
    return round(t0, 3), round(t1, 3)


@dataclass
class FastPrepared:
    """The recordings of ``--fast`` (condition key -> name), their sessions and durations [s]."""

    names: dict[str, str]
    sessions: dict[str, SessionResult]
    duration: float
    uniform_factor: float


def prepare_fast(
    config: RobotConfig, task: TubeTask, store, log: Callable[[str], None] = print
) -> FastPrepared:
    """Make the re-timed recording, its segment edit, the uniform speed-up of the same duration
    and its real-time ReTouch."""
    from retouch_console.backend.runtime import commands as c
    from retouch_console.backend.tasks.evaluation import speed_up_once

    schedule = FastSchedule.load()
    demo = ensure_demo_recording(store, config)
    demo_rec = store.load(demo)
    timed = retimed_once(store, demo, schedule)
    timed_rec = store.load(timed)
    log(
        f"re-timed: '{timed}' ({timed_rec.duration:.2f} s from {demo_rec.duration:.1f} s;"
        f" profile {schedule.profile})"
    )
    t0, t1 = segment_in(timed_rec, schedule.segment)
    segment = c.SetSegment(t0, t1, schedule.edit_speed, schedule.blend, lead_in=True)
    edit = run_retouch_session(config, task, store, timed_rec, timed, segment=segment, alpha=schedule.alpha)
    if edit.name is None:
        raise RecordingError(f"the segment edit saved nothing ({edit.note or 'no take'})")
    log(
        f"segment edit {t0:g}-{t1:g} s at ×{schedule.edit_speed:g} (demonstration {schedule.segment[0]:g}-"
        f"{schedule.segment[1]:g} s) by the scripted editor operator: '{edit.name}' (tube in the session: "
        f"{edit.verdict.outcome}; largest push {edit.max_push:.1f} N, turn {edit.max_turn:.2f} N·m)"
    )
    k = round(demo_rec.duration / timed_rec.duration, 3)
    uniform = speed_up_once(store, demo, k)
    uniform_rec = store.load(uniform)
    log(f"uniform speed-up of the same duration: ×{k:g}, '{uniform}' ({uniform_rec.duration:.2f} s)")
    realtime = run_retouch_session(config, task, store, uniform_rec, uniform)
    log(
        f"ReTouch in real time of '{uniform}' (the paper's way): '{realtime.name}' "
        f"(tube in the session: {realtime.verdict.outcome}{'; ' + realtime.note if realtime.note else ''})"
    )
    names = {"copy": uniform, "realtime-retouch": realtime.name, "re-timed": timed, "time-domain": edit.name}
    return FastPrepared(names, {"time-domain": edit, "realtime-retouch": realtime}, timed_rec.duration, k)


def run_fast_conditions(
    config: RobotConfig,
    task: TubeTask,
    store,
    prepared: FastPrepared,
    seeds: list[int],
    progress: Callable[[str, int], None] | None = None,
    fanout=None,
    tag: str = "",
) -> list[ConditionResult]:
    """Every condition's recording copied once per seed, on ``fanout`` (a condition with no
    recording, e.g. a real-time session a safe stop ended before anything was saved, counts
    every trial failed)."""
    from retouch_console.backend.tasks.evaluation import run_copies

    conditions = []
    for key, label in FAST_CONDITIONS:
        name = prepared.names.get(key)
        conditions.append((key, label, (name, store.load(name) if name else None)))
    return run_copies(config, task, conditions, seeds, progress, tag, fanout)


def fast_line(prepared: FastPrepared, results: list[ConditionResult]) -> str:
    """``fast: task S s, copy N/n, realtime-retouch N/n, time-domain N/n``."""
    by_key = {r.key: r for r in results}
    rows = ", ".join(
        f"{k} {by_key[k].successes}/{len(by_key[k].trials)}"
        for k in ("copy", "realtime-retouch", "time-domain")
    )
    return f"fast: task {prepared.duration:.2f} s, {rows}"


def evaluate_fast_demonstrations(
    config: RobotConfig,
    task: TubeTask,
    noise_seeds: list[int],
    trials: int,
    seed: int,
    progress: Callable[[str, int], None] | None = None,
    log: Callable[[str], None] = print,
    fanout=None,
) -> list[tuple[int, FastPrepared, list[ConditionResult]]]:
    """``--fast`` repeated on independently recorded demonstrations (scratch stores), the same
    schedule for each: does the schedule found on one demonstration hold on others? On a
    fan-out each demonstration is one call."""
    from retouch_console.backend.fanout import SerialFanout

    seeds = list(range(seed, seed + trials))
    serial = fanout is None or isinstance(fanout, SerialFanout)
    live = progress if serial else None  # a worker cannot reach this process's bar

    def run_one(store, noise_seed: int, prepared: FastPrepared):
        return noise_seed, prepared, run_fast_conditions(config, task, store, prepared, seeds, live)

    def finished(study) -> None:
        noise_seed, _, results = study
        if progress is not None and not serial:
            for result in results:
                for trial in result.trials:
                    progress(f"demo {noise_seed} {result.key}", trial.seed)

    def line(study) -> str:
        noise_seed, prepared, results = study
        return f"demonstration {noise_seed}: " + fast_line(prepared, results).removeprefix("fast: ")

    def prepare_one(store) -> FastPrepared:
        return prepare_fast(config, task, store, lambda text: None)

    return each_demonstration(config, task, noise_seeds, prepare_one, run_one, line, log, fanout, finished)


def pooled_fast_line(studies: list[tuple[int, FastPrepared, list[ConditionResult]]]) -> str:
    """``fast demonstrations N: task S s, copy a/n, realtime-retouch b/n, time-domain c/n``
    (S: the longest fast recording)."""
    rows = []
    for key in ("copy", "realtime-retouch", "time-domain"):
        done = sum(r.successes for _, _, results in studies for r in results if r.key == key)
        total = sum(len(r.trials) for _, _, results in studies for r in results if r.key == key)
        rows.append(f"{key} {done}/{total}")
    longest = max((p.duration for _, p, _ in studies), default=0.0)
    return f"fast demonstrations {len(studies)}: task {longest:.2f} s, " + ", ".join(rows)


def figure(store, prepared: FastPrepared, demo: str, path, joint: int = 5):
    """The time-domain edit in one figure (PNG): the speed profile over the demonstration's
    time, then on the fast recording's timeline: joint ``joint`` (0-based) of the re-timed
    parent and of the edited child with the edited rows shaded, and α(t)."""
    from pathlib import Path

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    timed = store.load(prepared.names["re-timed"])
    child = store.load(prepared.names["time-domain"])
    uniform = store.load(prepared.names["copy"])
    fig, axes = plt.subplots(4, 1, figsize=(8, 9))
    k = np.gradient(timed.source_time) * timed.rate
    ax = axes[0]
    ax.plot(timed.source_time, k, color="tab:green", label=f"re-timing profile ({timed.duration:.2f} s)")
    ax.axhline(
        prepared.uniform_factor, color="tab:gray", ls="--", label=f"uniform ×{prepared.uniform_factor:g}"
    )
    ax.set_xlabel(f"time in the demonstration '{demo}' [s]")
    ax.set_ylabel("speed factor k")
    ax.legend(loc="upper right", fontsize=8)
    ax = axes[1]
    ax.plot(timed.source_time, timed.time, color="tab:green")
    ax.set_xlabel("demonstration time [s]")
    ax.set_ylabel("fast time [s]")
    ax.set_title("source_time: where each row of the fast recording came from", fontsize=9)
    ax = axes[2]
    ax.plot(uniform.time, uniform.command.angle[:, joint], color="tab:gray", lw=1, label="uniform speed-up")
    ax.plot(timed.time, timed.command.angle[:, joint], color="tab:green", label="re-timed (parent)")
    ax.plot(
        child.time, child.command.angle[:, joint], color="tab:blue", ls="--", label="segment-edited (child)"
    )
    edited = child.edited if child.edited is not None else np.zeros(child.n_samples, bool)
    ax.fill_between(
        child.time,
        0,
        1,
        where=edited,
        color="tab:orange",
        alpha=0.15,
        transform=ax.get_xaxis_transform(),
        label="edited rows",
    )
    ax.set_ylabel(f"θ_cmd joint {joint + 1} [rad]")
    ax.legend(loc="best", fontsize=8)
    ax = axes[3]
    ax.plot(
        child.time, child.alpha if child.alpha is not None else np.zeros(child.n_samples), color="tab:purple"
    )
    ax.set_ylabel("α(t)")
    ax.set_xlabel("time of the fast recording [s]")
    ax.set_ylim(-0.05, 1.05)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path
