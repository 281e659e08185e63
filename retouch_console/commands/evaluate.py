"""``retouch-console evaluate``: the paper's success-rate table on the simulated test-tube transfer.

Original speed (motion copying ×1), ×3 without ReTouch, ×3 with ReTouch (one session by the
scripted editor operator), ``--trials`` randomized trials each (seeds printed); a table with the
failure reasons, a figure of joint 4 (angle and reaction torque, mean of the trials), and a last
line ``table: 1x a/n, 3x b/n, 3x+retouch c/n``. ``--demos N`` repeats the whole experiment on N
independently recorded demonstrations and ends with ``demonstrations N: …`` (pooled trials).
See docs/evaluation.md.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

from retouch_console.commands.options import (
    SEED_MAX,
    add_data_dir,
    add_fanout,
    add_no_progress,
    add_seed,
    count,
    fanout_of,
)
from retouch_console.errors import ConfigError

#: Most trials per condition: each is tens of simulated seconds, so 1000 are hours of wall time
#: already; more is a typo.
MAX_TRIALS = 1000
#: Most demonstrations ``--demos`` records (each one then runs every condition's trials).
MAX_DEMOS = 100


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "evaluate", help="reproduce the paper's success-rate table on the simulated test-tube transfer"
    )
    p.add_argument(
        "--trials",
        type=count(1, MAX_TRIALS),
        default=10,
        help=f"trials per condition (default 10; 1 .. {MAX_TRIALS})",
    )
    add_seed(p, 1000, "the first trial (trial i uses seed + i)")
    p.add_argument(
        "--figure",
        type=Path,
        default=Path("evaluation_joint4.png"),
        help="where to save the joint-4 figure (PNG)",
    )
    p.add_argument(
        "--demos",
        type=count(1, MAX_DEMOS),
        default=None,
        metavar="N",
        help="instead: repeat the whole experiment on N independently recorded demonstrations "
        f"(encoder-noise seeds 1..N, scratch stores; 1 .. {MAX_DEMOS}) and pool the trials",
    )
    p.add_argument(
        "--fast",
        action="store_true",
        help="instead: the task faster than the paper by time-domain editing (re-timing + a segment "
        "edit) against the uniform speed-up of the same duration, copied and retouched in real time; "
        "ends with 'fast: task S s, copy N/n, realtime-retouch N/n, time-domain N/n'",
    )
    p.add_argument(
        "--policy",
        type=Path,
        default=None,
        metavar="POLICY",
        help="instead: the trained policy (a folder from 'train') leads the follower on --trials "
        "randomized trials; ends with 'policy: S/n (task T s)'",
    )
    p.add_argument(
        "--results",
        type=Path,
        default=None,
        metavar="PATH",
        help="also save every trial (condition, seed, verdict, figures, a hash of its traces) as JSON:"
        " the same command gives the same file, serial or on workers",
    )
    add_fanout(p, "the trials")
    add_no_progress(p)
    add_data_dir(p)
    p.set_defaults(func=run_evaluate)


def run_evaluate(args: argparse.Namespace) -> int:
    from retouch_console.backend.fanout import SerialFanout
    from retouch_console.backend.store import RecordingStore
    from retouch_console.backend.store.files import refuse_inside, replaceable_file
    from retouch_console.backend.store.paths import resolve_data_dir
    from retouch_console.backend.tasks.evaluation import (
        CONDITIONS,
        condition_records,
        evaluate,
        evaluate_demonstrations,
        figure,
        per_trial,
        pooled_line,
        summary_line,
        table,
    )
    from retouch_console.backend.tasks.task_config import load_task
    from retouch_console.backend.tasks.trial import warm_worker
    from retouch_console.robot import load_robot

    if args.seed + args.trials - 1 > SEED_MAX:
        raise ConfigError(f"--seed {args.seed}: the last trial's seed would pass {SEED_MAX}")
    data = resolve_data_dir(args.data_dir)
    if args.results is not None:
        refuse_inside(args.results, data, "--results")  # a recording's file is never an output
        replaceable_file(args.results, f"--results {args.results}")
        if not args.results.expanduser().parent.is_dir():
            raise ConfigError(f"--results {args.results}: no such folder")
    if args.policy is not None:
        if args.fast or args.demos:
            raise ConfigError("--policy runs the policy's own trials: it takes neither --fast nor --demos")
        config, task = load_robot(), load_task()
        with fanout_of(args) as fanout:
            fanout.warm_up(warm_worker)
            return _run_policy(args, config, task, fanout)
    refuse_inside(args.figure, data, "--figure")
    replaceable_file(args.figure, f"--figure {args.figure}")
    if not args.figure.expanduser().parent.is_dir():
        raise ConfigError(f"--figure {args.figure}: no such folder")
    try:
        import matplotlib  # noqa: F401  (the figure; checked before minutes of simulation)
    except ImportError:
        raise ConfigError(
            "evaluate draws its figure with matplotlib: pip install 'retouch-console[plots]'"
        ) from None
    config, task = load_robot(), load_task()
    store = RecordingStore(args.data_dir)
    start = time.perf_counter()
    from retouch_console.backend.tasks.fast import FAST_CONDITIONS

    runs = args.trials * len(FAST_CONDITIONS if args.fast else CONDITIONS) * (args.demos or 1)
    with fanout_of(args) as fanout, _progress_bar(args, runs) as bar:

        def progress(condition: str, seed: int) -> None:
            if bar is not None:
                bar.set_description(condition)
                bar.update(1)

        def log(text: str) -> None:
            (bar.write if bar is not None else print)(text)

        fanout.warm_up(warm_worker)  # the workers load while the recordings are made here
        if not isinstance(fanout, SerialFanout):
            log(f"workers: {fanout.describe()}")
        if args.fast:
            return _run_fast(args, config, task, store, start, bar, progress, log, fanout)
        if args.demos:
            study = (evaluate_demonstrations, pooled_line, demo_records)
            return _over_demonstrations(args, "", study, config, task, start, bar, progress, log, fanout)
        print(f"store: {store.root}")
        command = f"retouch-console evaluate --trials {args.trials} --seed {args.seed}"
        print(f"command: {command}")
        results = evaluate(config, task, store, args.trials, args.seed, progress, log, fanout)
    _save(args, command, condition_records(results))
    print(per_trial(results))
    print()
    print(table(results))
    path = figure(results, args.figure)
    print(f"figure: {path}")
    print(f"wall time: {time.perf_counter() - start:.0f} s")
    print(summary_line(results))
    return 0


@contextlib.contextmanager
def _progress_bar(args, total: int, desc: str | None = None):
    """The trials' progress bar on stderr (None with ``--no-progress``), closed however the
    run ends."""
    if args.no_progress:
        yield None
        return
    from tqdm import tqdm

    bar = tqdm(total=total, unit="trial", desc=desc, file=sys.stderr, leave=False)
    try:
        yield bar
    finally:
        bar.close()


def _save(args, command: str, records: list[dict]) -> None:
    """``--results PATH``: the per-trial records, written whole."""
    if args.results is not None:
        from retouch_console.backend.tasks.evaluation import save_records

        print(f"results: {save_records(args.results, command, records)}")


def demo_records(studies) -> list[dict]:
    """Every trial of ``--demos`` (conditions named ``demo K key``)."""
    from retouch_console.backend.tasks.evaluation import condition_records

    return [row for r in studies for row in condition_records(r.conditions, f"demo {r.noise_seed} ")]


def fast_demo_records(studies) -> list[dict]:
    """Every trial of ``--fast --demos``."""
    from retouch_console.backend.tasks.evaluation import condition_records

    return [row for seed, _, results in studies for row in condition_records(results, f"demo {seed} ")]


def _over_demonstrations(args, flags: str, study, config, task, start, bar, progress, log, fanout) -> int:
    """``--demos N`` (after ``flags``, e.g. "--fast "): ``study = (evaluate, pooled, records)``
    on demonstrations 1..N, each logged as it ends, then the wall time and the pooled line."""
    evaluate_on, pooled, records = study
    command = (
        f"retouch-console evaluate {flags}--demos {args.demos} --trials {args.trials} --seed {args.seed}"
    )
    print(f"command: {command}")
    seeds = list(range(1, args.demos + 1))
    studies = evaluate_on(config, task, seeds, args.trials, args.seed, progress, log, fanout)
    if bar is not None:
        bar.close()
    _save(args, command, records(studies))
    print(f"wall time: {time.perf_counter() - start:.0f} s")
    print(pooled(studies))
    return 0


def _run_fast(args, config, task, store, start, bar, progress, log, fanout) -> int:
    """``evaluate --fast`` (and ``--fast --demos N``): see docs/evaluation.md."""
    from retouch_console.backend.tasks.evaluation import per_trial, table
    from retouch_console.backend.tasks.fast import (
        evaluate_fast_demonstrations,
        fast_line,
        pooled_fast_line,
        prepare_fast,
        run_fast_conditions,
    )

    if args.demos:
        study = (evaluate_fast_demonstrations, pooled_fast_line, fast_demo_records)
        return _over_demonstrations(args, "--fast ", study, config, task, start, bar, progress, log, fanout)
    print(f"store: {store.root}")
    command = f"retouch-console evaluate --fast --trials {args.trials} --seed {args.seed}"
    print(f"command: {command}")
    prepared = prepare_fast(config, task, store, log)
    seeds = [args.seed + i for i in range(args.trials)]
    log(f"seeds: {', '.join(str(s) for s in seeds)}")
    results = run_fast_conditions(config, task, store, prepared, seeds, progress, fanout)
    if bar is not None:
        bar.close()
    from retouch_console.backend.tasks.evaluation import condition_records

    _save(args, command, condition_records(results))
    print(per_trial(results))
    print()
    print(table(results))
    from retouch_console.backend.tasks.demonstrator import DEMO_NAME
    from retouch_console.backend.tasks.fast import figure

    default = args.figure == Path("evaluation_joint4.png")
    path = figure(store, prepared, DEMO_NAME, Path("time_domain_editing.png") if default else args.figure)
    print(f"figure: {path}")
    print(f"wall time: {time.perf_counter() - start:.0f} s")
    print(fast_line(prepared, results))
    return 0


def _run_policy(args, config, task, fanout) -> int:
    """``evaluate --policy POLICY``: the policy leads ``--trials`` randomized trials."""
    from retouch_console.backend.fanout import SerialFanout
    from retouch_console.backend.learn.policy_leader import open_policy
    from retouch_console.backend.tasks.policy_eval import policy_line, run_policy_trials, trial_lines
    from retouch_console.commands.terminal import terminal_text

    start = time.perf_counter()
    policy = open_policy(args.policy, config)
    seeds = [args.seed + i for i in range(args.trials)]
    command = (
        f"retouch-console evaluate --policy {terminal_text(str(args.policy))}"
        f" --trials {args.trials} --seed {args.seed}"
    )
    print(f"command: {command}")
    if not isinstance(fanout, SerialFanout):
        print(f"workers: {fanout.describe()}")
    print(f"seeds: {', '.join(str(s) for s in seeds)}")
    with _progress_bar(args, len(seeds), "policy") as bar:
        tick = None if bar is None else (lambda seed: bar.update(1))
        trials = run_policy_trials(config, task, policy, seeds, tick, fanout)
    from retouch_console.backend.tasks.evaluation import trial_record

    _save(args, command, [trial_record("policy", p.trial) for p in trials])
    print("\n".join(terminal_text(line) for line in trial_lines(trials)))
    print(f"wall time: {time.perf_counter() - start:.0f} s")
    print(policy_line(policy, trials))
    return 0
