"""``retouch-console bench cluster``: Table I's trials serially and on Ray workers, same verdicts?

The paper's three conditions (×1, ×3, ×3 retouched) are made once in a scratch store, then
``--trials`` randomized trials of each are copied twice: serially in this process, then as Ray
tasks (a local Ray of ``--workers`` CPUs, or the cluster at ``--ray-address``). The Ray time
counts everything a user waits for: starting Ray, the workers' imports and first kernels, the
recordings sent once. The verdicts and a hash of every trial's traces are compared bit for bit.
Last line: ``cluster: trials T, serial S s, workers N W s (speed-up X), same verdicts yes|no``.

Wall time is what a cluster buys, so the figures are wall seconds; beside them the serial
run's CPU seconds (a ratio under 1 means this machine stalled the run), the load average
before the run, and the machine's own bound: the same few trials in one plain process, then
in two at once (no Ray), whose ratio is the most any scheduler could get from two of this
machine's cores for this work (memory and caches are shared).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

#: Trials each plain process runs for the machine's own bound (the ×3 recording's: ≈ 1 s each).
BOUND_TRIALS = 4


def _bound_process(config, task, recording, seeds, start, conn) -> None:
    """One plain process of the bound: load, wait for the start, time ``seeds``' trials."""
    from retouch_console.backend.tasks.trial import copy_trial, warm_worker

    warm_worker()
    conn.send("ready")
    start.wait()
    began = time.perf_counter()
    for seed in seeds:
        copy_trial(config, task, recording, seed)
    conn.send(time.perf_counter() - began)


def machine_bound(config, task, recording, seeds: list[int]) -> float:
    """2 × (one process's time) / (the slower of two at once): this machine's parallel bound."""
    import multiprocessing

    context = multiprocessing.get_context("spawn")

    def at_once(k: int) -> float:
        start = context.Event()
        pipes = [context.Pipe() for _ in range(k)]
        procs = [
            context.Process(target=_bound_process, args=(config, task, recording, seeds, start, child))
            for _, child in pipes
        ]
        for proc in procs:
            proc.start()
        try:
            for parent, _ in pipes:
                parent.recv()  # every process loaded: the clock starts for all at once
            start.set()
            return max(parent.recv() for parent, _ in pipes)
        finally:
            for proc in procs:
                proc.join()

    alone = at_once(1)
    return 2.0 * alone / at_once(2)


def run(argv: list[str]) -> int:
    from retouch_console.backend.fanout import SerialFanout, add_fanout_arguments, fanout_of_flags
    from retouch_console.backend.store import RecordingStore
    from retouch_console.backend.tasks.evaluation import condition_records, prepare, run_conditions
    from retouch_console.backend.tasks.task_config import load_task
    from retouch_console.backend.tasks.trial import warm_worker
    from retouch_console.robot import load_robot

    p = argparse.ArgumentParser(prog="retouch-console bench cluster", description=__doc__)
    p.add_argument(
        "--trials", type=int, default=8, metavar="T", help="trials per condition (1 .. 200, default 8)"
    )
    p.add_argument("--seed", type=int, default=1000, help="the first trial's seed (default 1000)")
    add_fanout_arguments(p, "the second pass")
    args = p.parse_args(argv)
    if not 1 <= args.trials <= 200:
        p.error(f"--trials {args.trials} is not within 1 .. 200")
    if args.workers is None and not args.ray_address:
        args.workers = 2
    config, task = load_robot(), load_task()
    seeds = [args.seed + i for i in range(args.trials)]
    flags = f"--ray-address {args.ray_address}" if args.ray_address else f"--workers {args.workers}"
    print(f"command: retouch-console bench cluster --trials {args.trials} --seed {args.seed} {flags}")
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} before the run")
    with tempfile.TemporaryDirectory() as scratch:
        store = RecordingStore(scratch)
        names, _ = prepare(config, task, store, lambda text: None)
        total = args.trials * len(names)

        start, cpu = time.perf_counter(), time.process_time()
        serial = run_conditions(config, task, store, names, seeds, fanout=SerialFanout())
        serial_s, serial_cpu = time.perf_counter() - start, time.process_time() - cpu

        start = time.perf_counter()
        with fanout_of_flags(args.workers, args.ray_address) as fanout:
            started = time.perf_counter() - start
            fanout.warm_up(warm_worker)
            spread = run_conditions(config, task, store, names, seeds, fanout=fanout)
            where, workers = fanout.describe(), fanout.workers
        spread_s = time.perf_counter() - start
        bound = machine_bound(config, task, store.load(names["3x"]), seeds[:BOUND_TRIALS])
    same = condition_records(serial) == condition_records(spread)
    print(f"serial: {serial_s:.1f} s wall, {serial_cpu:.1f} s CPU ({total} trials, one core)")
    print(f"ray: {spread_s:.1f} s wall on {where}, of which {started:.1f} s starting Ray")
    per_core = total / serial_s * 60.0
    print(f"throughput: {per_core:.1f} trials/min on one core, {total / spread_s * 60.0:.1f} with {workers}")
    print(
        f"machine's bound: {BOUND_TRIALS} trials in one plain process, then in two at once (no Ray):"
        f" speed-up at most {bound:.2f} from two cores; Ray reached {serial_s / spread_s / bound:.0%} of it"
    )
    for s, r in zip(serial, spread):
        print(f"  {r.key:<11} serial {s.successes}/{len(s.trials)}  workers {r.successes}/{len(r.trials)}")
    print(
        f"cluster: trials {total}, serial {serial_s:.1f} s, workers {workers} {spread_s:.1f} s "
        f"(speed-up {serial_s / spread_s:.2f}), same verdicts {'yes' if same else 'no'}"
    )
    return 0 if same else 1
