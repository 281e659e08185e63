"""Benchmarks of the runtime: ``bench runtime`` (real-time pacing beside a UI) and ``bench headless``.

``runtime``: the loop's process paced at --rate for --seconds in record mode (leader, follower
and a held editor: three simulated arms) while this process plays the console: it pulls the
state at 30 Hz, serializes it and does Python work like a viser update thread (--ui-load), and
sends a drag-handle target to the leader at 30 Hz. Figures are the loop's own measurement of
every tick (period error = |interval between tick starts − T|; the tick's wall time and the loop
thread's CPU time over it, p50/p99), beside two references: an empty paced loop in its own
process (what the machine itself allows) and the same tick's work run unpaced in its own
process at the same priority (what the tick costs when nothing runs between two ticks).

``headless``: a bilateral take recorded with a scripted hand, then motion copying of it (one arm)
and ReTouch of it (follower and editor), as fast as possible; speed = simulated / wall time.
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import queue
import shlex
import tempfile
import threading
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.timing import SPIN
from retouch_console.tools.bench_ticks import (
    UI_RATE,
    fixed_workload,
    handle_offset,
    stage_table,
    staged_run,
)


def _ui_work(snapshot, budget: float) -> int:
    """Python work like a viser update: walk the snapshot, build messages, for ``budget`` [s]."""
    end = time.perf_counter() + budget
    messages = 0
    while time.perf_counter() < end:
        payload = {
            unit: {"angle": s.angle.tolist(), "torque": s.reaction_torque.tolist()}
            for unit, s in snapshot.units.items()
        }
        for unit, (positions, quats) in snapshot.link_poses.items():
            payload[unit + "/links"] = [[*p, *q] for p, q in zip(positions.tolist(), quats.tolist())]
        json.dumps(payload)
        messages += 1
    return messages


class UiLoad:
    """A 30 Hz thread that pulls the runtime's state and does ``work`` [s] of Python per frame."""

    def __init__(self, runtime, work: float) -> None:
        self.runtime, self.work = runtime, work
        self.pulls = 0
        self.pull_time = 0.0
        self.messages = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="ui-load", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        period = 1.0 / UI_RATE
        next_frame = time.perf_counter()
        while not self._stop.is_set():
            start = time.perf_counter()
            snapshot = self.runtime.state()
            self.pull_time += time.perf_counter() - start
            self.pulls += 1
            if self.work > 0:
                self.messages += _ui_work(snapshot, self.work)
            next_frame += period
            self._stop.wait(max(0.0, next_frame - time.perf_counter()))


class InThreadRuntime:
    """The same loop as a thread of this process (``--in-thread``): the design the runtime avoids.

    Same engine, clock, board and publisher as the loop's process; only the boundary differs,
    so the figures show what sharing the interpreter lock with the console costs.
    """

    def __init__(self, options) -> None:
        self.options = options
        self._commands: queue.SimpleQueue = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._run, name="loop-in-thread", daemon=True)
        self._ready = threading.Event()
        self._running = True

    def start(self) -> None:
        from retouch_console.backend.runtime.state import StateBoard
        from retouch_console.backend.runtime.timing import LoopClock
        from retouch_console.backend.runtime.worker import Publisher, build_engine

        self.engine = build_engine(self.options)
        self.board = StateBoard(self.engine.n, len(self.engine.config.links), create=True)
        self.clock = LoopClock(self.engine.period, paced=True)
        self.publisher = Publisher(self.board, self.engine, self.clock, fifo=False)
        self.publisher.publish()
        self._thread.start()

    def send(self, command, *, wait: bool = True, timeout: float = 2.0):
        self._commands.put(command)

    def state(self):
        from retouch_console.backend.runtime.state import snapshot

        arrays, text = self.board.read_raw()
        return snapshot(arrays, text, self._thread.is_alive())

    def _run(self) -> None:
        engine, clock = self.engine, self.clock
        while self._running:
            clock.wait(idle=self.publisher.refresh_figures)
            while True:
                try:
                    command = self._commands.get_nowait()
                except queue.Empty:
                    break
                try:
                    engine.handle(command)
                except Exception as exc:  # a benchmark keeps going
                    engine.message = str(exc)
            engine.tick(clock.consecutive_misses)
            self.publisher.publish()
            clock.done()

    def stop(self) -> None:
        self._running = False
        self._thread.join(5.0)
        try:
            self.engine.stop()
        except Exception:
            pass
        self.board.close()
        self.board.unlink()


@dataclass(frozen=True)
class LoopFigures:
    """A loop run's own measurement [s]: period error, wall time and thread CPU time per tick."""

    error_p50: float
    error_p99: float
    error_max: float
    misses: int
    ticks: int
    compute_p50: float
    compute_p99: float
    cpu_p50: float
    cpu_p99: float
    cpu_max: float

    @classmethod
    def of(cls, clock) -> LoopFigures:
        return cls(
            *clock.total_percentiles(),
            clock.misses,
            clock.ticks,
            *clock.compute_percentiles(),
            *clock.cpu_percentiles(),
        )


def _empty_loop(rate: float, seconds: float, out) -> None:
    """The loop's clock and priority with no work in the tick: what the machine itself allows."""
    from retouch_console.backend.runtime.timing import LoopClock, try_realtime_priority

    try_realtime_priority()
    clock = LoopClock(1.0 / rate, paced=True)
    for _ in range(int(rate * seconds)):
        clock.wait()
        clock.done()
    out.put(LoopFigures.of(clock))


def machine_baseline(rate: float, seconds: float) -> LoopFigures:
    """An empty paced loop in its own process: the machine's own period error and misses (its
    CPU per tick is what the measurement itself costs)."""
    return _in_own_process(_empty_loop, (rate, seconds), seconds + 60.0)


def _free_running(options, ticks: int, out) -> None:
    """The paced loop's units and work per tick (record mode: leader, follower, held editor;
    the drag handle's circle, the take's ring, the state's publish), run as fast as possible.
    At normal priority (a FIFO loop that never sleeps would take a CPU from everything else):
    its CPU time per tick is the figure to compare, its wall time grows with the machine's load."""
    from retouch_console.backend.runtime import SetHandTarget, SetMode
    from retouch_console.backend.runtime.recorder import Recorder
    from retouch_console.backend.runtime.state import StateBoard
    from retouch_console.backend.runtime.timing import LoopClock
    from retouch_console.backend.runtime.worker import Publisher, build_engine, hand_over_after_tick

    recorder = Recorder(options.data_root)
    engine = build_engine(options, takes=recorder.begin_take)
    board = StateBoard(engine.n, len(engine.config.links), create=True)
    after = None
    try:
        clock = LoopClock(engine.period, paced=False)
        publisher = Publisher(board, engine, clock, fifo=False)
        engine.handle(SetMode("record"))
        for _ in range(500):  # past the start of the take, as the paced run's first ticks are
            engine.tick()
        start_hand = engine.rig.arms["leader"].hand_pose()[0]
        every = max(1, round(1.0 / (UI_RATE * engine.period)))
        if options.after_tick_thread:  # as the loop does (runtime/worker.py)
            after = hand_over_after_tick(engine, publisher)
        gc.collect()
        gc.freeze()
        gc.disable()

        def hand_target() -> None:  # the drag handle, taken between ticks as the loop takes commands
            if after is not None:
                after.settle()
            if clock.ticks % every == 0:
                engine.handle(
                    SetHandTarget("leader", start_hand + handle_offset(clock.ticks * engine.period))
                )

        for _ in range(ticks):
            clock.wait(before=hand_target)
            engine.tick()
            if after is not None:
                after.start()
            else:
                publisher.publish()
            clock.done()
        out.put(LoopFigures.of(clock))
    finally:
        if after is not None:
            after.close()
        engine.stop()
        recorder.close(timeout=10.0)
        board.close()
        board.unlink()


def free_running_tick(options, ticks: int) -> LoopFigures:
    """The same tick unpaced in its own process (see :func:`_free_running`)."""
    return _in_own_process(_free_running, (options, ticks), 120.0 + ticks * 0.01)


def _in_own_process(target, args: tuple, timeout: float):
    import multiprocessing as mp

    context = mp.get_context("spawn")
    out = context.Queue()
    process = context.Process(target=target, args=(*args, out), daemon=False)
    process.start()
    try:
        return out.get(timeout=timeout)
    finally:
        process.join(15.0)
        if process.is_alive():
            process.kill()


def _us(seconds: float) -> str:
    return f"{seconds * 1e6:.0f}"


def runtime(argv: list[str]) -> int:
    """``bench runtime [--rate HZ] [--seconds S] [--ui-load]``."""
    from retouch_console.backend.runtime import Runtime, RuntimeOptions, SetHandTarget, SetMode, Stop
    from retouch_console.backend.tasks.scenes import scene_named

    p = argparse.ArgumentParser(prog="retouch-console bench runtime")
    p.add_argument("--rate", type=float, default=500.0, help="loop rate [Hz]")
    p.add_argument("--seconds", type=float, default=60.0, help="length of the run [s]")
    p.add_argument("--ui-load", action="store_true", help="run the synthetic console load beside the loop")
    p.add_argument(
        "--ui-work-ms", type=float, default=8.0, help="Python work per UI frame [ms] (with --ui-load)"
    )
    p.add_argument("--scene", default="desk", help="follower scene by name: desk (default) or tube")
    p.add_argument(
        "--in-thread", action="store_true", help="for comparison: run the loop as a thread of this process"
    )
    p.add_argument(
        "--baseline-seconds",
        type=float,
        default=10.0,
        help="length of the empty-loop run that measures the machine itself [s] (0: skip)",
    )
    p.add_argument(
        "--free-ticks",
        type=int,
        default=5000,
        help="ticks of the same work run unpaced, for comparison with the paced tick (0: skip)",
    )
    p.add_argument(
        "--stage-ticks",
        type=int,
        default=2500,
        help="ticks of each staged run (paced, free-running) that break the tick down by stage, and "
        "periods of the fixed workload that measures the machine's own after-sleep cost (0: skip)",
    )
    p.add_argument(
        "--all-in-tick",
        action="store_true",
        help="for comparison: make the tick's results and the take's row, publish and step the simulated "
        "arms inside the loop's tick (not in the after-tick thread)",
    )
    p.add_argument(
        "--cameras",
        action="store_true",
        help="then the same run with every simulated camera recording (the console's default)",
    )
    p.add_argument(
        "--policy",
        type=Path,
        default=None,
        metavar="POLICY",
        help="then the tick with this trained policy leading against motion copying of its own run "
        "(fresh loop processes, the same motion)",
    )
    args = p.parse_args(argv)
    if args.policy is not None and args.in_thread:
        p.error("--policy runs the loop in its own process: leave out --in-thread")
    if args.cameras and args.in_thread:
        p.error("--cameras runs the loop in its own process: leave out --in-thread")
    command = "retouch-console bench runtime " + shlex.join(argv)
    baseline = machine_baseline(args.rate, args.baseline_seconds) if args.baseline_seconds > 0 else None

    def paced_run(options):
        """One paced take of ``args.seconds``: (stats, safety, ticks in the run, UI load, the take's
        last message)."""
        rt = InThreadRuntime(options) if args.in_thread else Runtime(options)
        rt.start(**({} if args.in_thread else {"timeout": 180.0}))
        load = UiLoad(rt, args.ui_work_ms / 1000.0 if args.ui_load else 0.0)
        said = ""
        try:
            rt.send(SetMode(Mode.RECORD))
            start_hand = rt.state().hands["leader"].copy()
            if args.ui_load:
                load.start()
            begin = time.perf_counter()
            first = rt.state().stats.ticks
            while (elapsed := time.perf_counter() - begin) < args.seconds:
                # The drag handle: a slow circle at the leader's hand, 30 Hz like the console.
                rt.send(SetHandTarget("leader", start_hand + handle_offset(elapsed)), wait=False)
                time.sleep(1.0 / UI_RATE)
            ran = rt.state().stats.ticks - first
            # The whole-run percentiles are refreshed about once a second: wait for a fresh set.
            time.sleep(1.5)
            stats = rt.state().stats
            safety = rt.state().safety
            if args.ui_load:
                load.stop()
            try:
                rt.send(Stop(), timeout=10.0)
                if options.cameras is not None:  # the take's note says what the cameras took
                    deadline = time.monotonic() + 120.0
                    while "camera" not in said and time.monotonic() < deadline:
                        said = rt.state().message or ""
                        time.sleep(0.1)
            except Exception:  # the take's save is not what is measured here
                pass
        finally:
            if load._thread.is_alive():
                load.stop()
            rt.stop()
        return stats, safety, ran, load, said

    with tempfile.TemporaryDirectory() as folder:
        options = RuntimeOptions(
            data_root=folder,
            rate=args.rate,
            paced=True,
            scene=scene_named(args.scene),
            after_tick_thread=not args.all_in_tick,
        )
        free = None
        if args.free_ticks > 0:
            free = free_running_tick(replace(options, paced=False), args.free_ticks)
        staged = workload = None
        if args.stage_ticks > 0:
            staged = (
                staged_run(options, True, args.stage_ticks),
                staged_run(replace(options, paced=False), False, args.stage_ticks),
            )
            workload = (
                fixed_workload(True, args.stage_ticks, args.rate),
                fixed_workload(False, args.stage_ticks, args.rate),
            )
        stats, safety, ran, load, _ = paced_run(options)
        with_cameras = None
        if args.cameras:
            from retouch_console.backend.runtime.cameras import CameraChoice

            with_cameras = paced_run(replace(options, cameras=CameraChoice()))
        policy_figures = None
        if args.policy is not None:
            from retouch_console.tools.bench_policy import compare

            policy_figures = compare(args.policy, options)

    ticks = ran
    rows = [
        ("loop", "thread of the console's process" if args.in_thread else "own process"),
        ("rate [Hz]", f"{args.rate:g} (measured {ticks / args.seconds:.1f} over the run)"),
        ("seconds", f"{args.seconds:g}"),
        ("ticks", f"{stats.ticks} ({ticks} during the run)"),
        ("period error p50 [ms]", f"{stats.total_p50_ms:.3f}"),
        ("period error p99 [ms]", f"{stats.total_p99_ms:.3f}"),
        ("period error max [ms]", f"{stats.total_max_ms:.3f}"),
        ("missed deadlines", f"{stats.misses}"),
        ("compute per tick mean / max [ms]", f"{stats.compute_mean_ms:.3f} / {stats.compute_max_ms:.3f}"),
        (
            "tick wall p50 / p99 [µs]",
            f"{1e3 * stats.compute_p50_ms:.0f} / {1e3 * stats.compute_p99_ms:.0f}",
        ),
        (
            "tick thread CPU p50 / p99 / max [µs]",
            f"{1e3 * stats.tick_cpu_p50_ms:.0f} / {1e3 * stats.tick_cpu_p99_ms:.0f}"
            f" / {1e3 * stats.tick_cpu_max_ms:.0f}",
        ),
        (
            "after-tick thread CPU per period p50 / p99 [µs]",
            f"{1e3 * stats.after_tick_cpu_p50_ms:.0f} / {1e3 * stats.after_tick_cpu_p99_ms:.0f}"
            + (
                " (all of it inside the tick: --all-in-tick)"
                if args.all_in_tick
                else " (the tick's results and the take's row, the publish, the simulated arms' hooks,"
                " physics, kinematics and encoders, while the loop sleeps)"
            ),
        ),
        (
            "sleep woke late p50 / p99 [µs]",
            f"{1e3 * stats.wake_late_p50_ms:.0f} / {1e3 * stats.wake_late_p99_ms:.0f}"
            f" (the last {SPIN * 1e6:.0f} µs are spun: less costs nothing)",
        ),
    ]
    if free is not None:
        rows += [
            (
                "free-running tick wall p50 / p99 [µs]",
                f"{_us(free.compute_p50)} / {_us(free.compute_p99)} "
                f"({free.ticks} ticks unpaced, same work, normal priority)",
            ),
            (
                "free-running tick CPU p50 / p99 [µs]",
                f"{_us(free.cpu_p50)} / {_us(free.cpu_p99)}",
            ),
        ]
        if free.cpu_p50 > 0:
            # Both by CPU time (at normal priority the free-running tick's wall time also counts
            # other processes); the machine's own ratio for a fixed workload is printed below.
            ratio = stats.tick_cpu_p50_ms * 1e-3 / free.cpu_p50
            rows.append(("paced / free-running tick CPU p50", f"{ratio:.2f}"))
    if workload is not None:
        (paced50, paced99, fifo), (tight50, tight99, _) = workload
        rows.append(
            (
                "machine: fixed workload CPU p50 / p99 [µs]",
                f"after the paced sleep {paced50:.0f} / {paced99:.0f}, back to back {tight50:.0f} / "
                f"{tight99:.0f}: after-sleep ratio {paced50 / tight50:.2f} (p50), {paced99 / tight99:.2f} "
                f"(p99){'' if fifo else ' (no FIFO priority)'}",
            )
        )
    rows += [
        ("loop scheduler", stats.scheduler),
        ("safety", safety.state + (f" ({safety.reason})" if safety.reason else "")),
        (
            "UI load",
            "off"
            if not args.ui_load
            else f"{load.pulls} pulls at {UI_RATE:g} Hz, "
            f"{1e3 * load.pull_time / max(load.pulls, 1):.3f} ms per pull, "
            f"{args.ui_work_ms:g} ms work per frame",
        ),
    ]
    if with_cameras is not None:
        cam, cam_safety, _, _, said = with_cameras
        rows += [
            (
                "with cameras: tick thread CPU p50 / p99 / max [µs]",
                f"{1e3 * cam.tick_cpu_p50_ms:.0f} / {1e3 * cam.tick_cpu_p99_ms:.0f}"
                f" / {1e3 * cam.tick_cpu_max_ms:.0f} (without: {1e3 * stats.tick_cpu_p50_ms:.0f}"
                f" / {1e3 * stats.tick_cpu_p99_ms:.0f} / {1e3 * stats.tick_cpu_max_ms:.0f})",
            ),
            (
                "with cameras: period error p99 / max [ms], misses",
                f"{cam.total_p99_ms:.3f} / {cam.total_max_ms:.3f}, {cam.misses}"
                f" (without: {stats.total_p99_ms:.3f} / {stats.total_max_ms:.3f}, {stats.misses})",
            ),
            ("with cameras: the take", said.split("; ", 1)[-1] if said else "(no word on its cameras)"),
            (
                "with cameras: safety",
                cam_safety.state + (f" ({cam_safety.reason})" if cam_safety.reason else ""),
            ),
        ]
    if policy_figures is not None:
        rows += policy_figures[0]
    if baseline is not None:
        rows.append(
            (
                "machine baseline (empty tick)",
                f"p50 {1e3 * baseline.error_p50:.3f} ms, p99 {1e3 * baseline.error_p99:.3f} ms, "
                f"max {1e3 * baseline.error_max:.3f} ms, misses {baseline.misses} in "
                f"{args.baseline_seconds:g} s; CPU per empty tick p50 {_us(baseline.cpu_p50)} µs",
            )
        )
        if baseline.error_p99 > 0:
            ratio = stats.total_p99_ms / (1e3 * baseline.error_p99)
            rows.append(("p99 ratio, loop / baseline", f"{ratio:.2f}"))
    rows.append(("machine load average (1 min), cores", f"{os.getloadavg()[0]:.2f}, {os.cpu_count()}"))
    width = max(len(k) for k, _ in rows)
    print(f"{'figure':<{width}}  value")
    for key, value in rows:
        print(f"{key:<{width}}  {value}")
    if staged is not None:
        staged_paced, staged_free = staged
        print(
            f"tick by stage (own time of each, timed inside the loop's body in processes of their own, "
            f"{staged_paced.kept} paced and {staged_free.kept} free-running ticks of {args.stage_ticks} "
            "that kept the CPU; the wrappers add ≈ 0.6 µs per timed call, ≈ 20 µs per tick):"
        )
        for line in stage_table(staged_paced, staged_free):
            print("  " + line)
        print(
            "  staged tick CPU p50 / p99 [µs]: paced "
            + " / ".join(f"{v:.0f}" for v in np.percentile(staged_paced.cpu, [50, 99]))
            + ", free-running "
            + " / ".join(f"{v:.0f}" for v in np.percentile(staged_free.cpu, [50, 99]))
        )
    print(f"reproduce: {command}")
    print(
        f"{args.rate:g} Hz: p99 period error {stats.total_p99_ms:.2f} ms, max {stats.total_max_ms:.2f} ms, "
        f"misses {stats.misses}; tick CPU p50 {1e3 * stats.tick_cpu_p50_ms:.0f} µs, "
        f"p99 {1e3 * stats.tick_cpu_p99_ms:.0f} µs"
    )
    if with_cameras is not None:
        cam = with_cameras[0]
        print(
            f"{args.rate:g} Hz with cameras: tick CPU p50 {1e3 * cam.tick_cpu_p50_ms:.0f} µs, "
            f"p99 {1e3 * cam.tick_cpu_p99_ms:.0f} µs (off: {1e3 * stats.tick_cpu_p50_ms:.0f} / "
            f"{1e3 * stats.tick_cpu_p99_ms:.0f} µs); p99 period error {cam.total_p99_ms:.2f} ms, "
            f"misses {cam.misses}"
        )
    if policy_figures is not None:
        print(policy_figures[1])
    return 0


def _timed(spent: dict[str, float], key: str, function):
    """``function`` wrapped to add its wall time [s] to ``spent[key]``."""
    clock = time.perf_counter

    def wrapper(*args):
        start = clock()
        out = function(*args)
        spent[key] += clock() - start
        return out

    return wrapper


def tick_breakdown(engine, ticks: int = 1000, repeats: int = 4) -> dict[str, float]:
    """Mean cost [µs] of one tick's parts in a running engine (its mode already in "run").

    Measured inside real ticks: every arm's ``apply`` (physics, with the virtual hand's and the
    pushes' hooks), the controller's ``control`` and ``result`` and the take's ``append_tick``
    are timed by wrappers while the engine runs; "runtime" is the rest (reads, safety,
    bookkeeping). The
    block of ``ticks`` ticks is run ``repeats`` times and the fastest kept (a shared machine's
    other work only ever adds time). Blocks that reach the recording's end are not counted.
    """
    spent = dict.fromkeys(["physics", "controller", "recording"], 0.0)
    for arm in engine.arms.values():
        arm.apply = _timed(spent, "physics", arm.apply)
    controller = engine.controller
    controller.control = _timed(spent, "controller", controller.control)
    controller.result = _timed(spent, "controller", controller.result)
    if engine.writer is not None:
        engine.writer.append_tick = _timed(spent, "recording", engine.writer.append_tick)
    best: dict[str, float] | None = None
    for _ in range(repeats):
        for key in spent:
            spent[key] = 0.0
        start = time.perf_counter()
        for _ in range(ticks):
            engine.tick()
        total = time.perf_counter() - start
        if engine.controller is None:
            break
        parts = {key: value / ticks * 1e6 for key, value in spent.items()}
        parts["runtime"] = max(total / ticks * 1e6 - sum(parts.values()), 0.0)
        parts["total"] = total / ticks * 1e6
        if best is None or parts["total"] < best["total"]:
            best = parts
    for arm in engine.arms.values():
        del arm.apply  # back to the class's method
    del controller.control, controller.result
    if best is None:
        raise RuntimeError("the recording ended before one block of ticks was measured")
    return best


def steady_engine(config, store, recording, name, mode: Mode, scene=None):
    """An engine running ``mode`` (play or retouch) of ``recording``, past its ease-in."""
    from retouch_console.backend.runtime import commands as c
    from retouch_console.backend.runtime.headless import make_engine

    units = ("follower",) if mode == Mode.PLAY else ("follower", "editor")
    engine = make_engine(config, store, units, scene=scene, save_play=True)
    engine.use_recording(recording, name)
    engine.handle(c.SetMode(mode))
    while engine.phase != "run":
        engine.tick()
    return engine


def headless(argv: list[str]) -> int:
    """``bench headless [--seconds S] [--speed K]``: copy and ReTouch speed as × real time."""
    from retouch_console.backend.runtime.headless import make_engine, record_take, replay, script_for
    from retouch_console.backend.store import RecordingStore
    from retouch_console.backend.tasks.scenes import scene_named
    from retouch_console.robot import load_robot

    p = argparse.ArgumentParser(prog="retouch-console bench headless")
    p.add_argument("--seconds", type=float, default=12.0, help="length of the recorded take [s]")
    p.add_argument("--speed", type=float, default=1.0, help="speed-up of the replays")
    p.add_argument("--scene", default="desk", help="follower scene by name: desk (default) or tube")
    args = p.parse_args(argv)
    command = "retouch-console bench headless " + shlex.join(argv)
    config = load_robot()
    with tempfile.TemporaryDirectory() as folder:
        store = RecordingStore(folder)
        scene = scene_named(args.scene)
        engine = make_engine(config, store, ("leader", "follower"), scene=scene)
        script = script_for("press", engine.arms["leader"].hand_pose()[0], args.seconds)
        take = record_take(engine, script, args.seconds)
        recording = store.load(take.name)
        copy = replay(
            make_engine(config, store, ("follower",), scene=scene, save_play=True),
            Mode.PLAY,
            recording,
            take.name,
            speed=args.speed,
        )
        edit = replay(
            make_engine(config, store, ("follower", "editor"), scene=scene),
            Mode.RETOUCH,
            recording,
            take.name,
            speed=args.speed,
            push=(np.array([0.0, 3.0, 0.0]), 0.3 * recording.duration, 0.5 * recording.duration),
        )
    with tempfile.TemporaryDirectory() as folder:
        store = RecordingStore(folder)
        name = store.save(recording)
        parts = {}
        for mode in (Mode.PLAY, Mode.RETOUCH):
            running = steady_engine(config, store, recording, name, mode, scene)
            parts[mode] = tick_breakdown(running)
            running.stop()
    rows = [
        ("record (leader + follower)", take),
        ("motion copying (follower)", copy),
        ("ReTouch (follower + editor)", edit),
    ]
    print(
        f"{'run':<28} {'simulated [s]':>13} {'wall [s]':>9} {'x real time':>12}"
        f" {'cpu [s]':>8} {'x cpu':>6}  safety"
    )
    for label, s in rows:
        print(
            f"{label:<28} {s.simulated:>13.2f} {s.wall:>9.2f} {s.realtime_factor:>12.1f} {s.cpu:>8.2f}"
            f" {s.cpu_factor:>6.1f}  {s.safety or 'ok'}"
        )
    period_us = 1e6 * config.control.period
    for mode, label in ((Mode.PLAY, "copy tick"), (Mode.RETOUCH, "retouch tick")):
        figures = parts[mode]
        print(
            f"{label} [µs]: "
            + ", ".join(f"{k} {v:.1f}" for k, v in figures.items())
            + f" (steady state, fastest of 4 blocks: ceiling {period_us / figures['total']:.0f}x)"
        )
    print(f"reproduce: {command}")
    print(
        f"machine load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores (wall figures grow with it; "
        f"cpu: copy {copy.cpu_factor:.0f}x, retouch {edit.cpu_factor:.0f}x of this process's CPU time)"
    )
    print(
        f"headless: copy {copy.realtime_factor:.0f}x real time, retouch {edit.realtime_factor:.0f}x real time"
    )
    return 0


def free_arm_deviation(
    config, substeps: int, seconds: float = 4.0, reference: int = 4
) -> tuple[float, float]:
    """How far a free arm stepped with ``substeps`` physics steps per tick strays from one with
    ``reference`` substeps [rad]: (largest one-tick deviation, largest closed-loop deviation).

    The arm (bare, as the leader and editor are) is held by its unilateral tracker along a
    minimum-jerk move of every joint while a 4 N push on its hand comes and goes. One-tick: from
    the reference run's state at every tick, one tick with the same torque and push. Closed
    loop: the whole run with ``substeps`` (its own controller's reaction included).
    """
    import mujoco

    from retouch_console.backend.plants.sim_arm import SimArm
    from retouch_console.backend.runtime.controllers import Tracker, load_params
    from retouch_console.backend.runtime.engine import min_jerk_path
    from retouch_console.backend.runtime.rig import home_pose

    params, _ = load_params(config)
    home = home_pose(config)
    span = 0.2 * (config.upper - config.lower)
    goal = np.clip(
        home + span * np.where(np.arange(config.n_joints) % 2, -1.0, 1.0), config.lower, config.upper
    )
    push = np.array([0.0, 4.0, -3.0])

    def run(steps: int, states=None):
        arm = SimArm(config, timestep=params.period / steps, period=params.period)
        arm.set_angles(home)
        force = np.zeros(3)
        arm.add_hook(lambda a: a.add_hand_wrench(force, np.zeros(3)))
        tracker = Tracker(params, "unit")
        tracker.reset(arm.read())
        angles, kept = [], []
        for k in range(int(round(seconds / params.period))):
            t = k * params.period
            force[:] = push if 1.0 < t < 3.0 else 0.0
            result = tracker.step(arm.read(), *min_jerk_path(home, goal, 2.0, t))
            torque = result.torque_ref["unit"]
            if states is not None:  # restart this tick from the reference state
                arm.data.qpos[:], arm.data.qvel[:], torque = states[k]
                mujoco.mj_forward(arm.model, arm.data)
            else:
                kept.append((arm.data.qpos.copy(), arm.data.qvel.copy(), torque.copy()))
            arm.apply(torque)
            angles.append(arm.angle)
        return np.array(angles), kept

    base, states = run(reference)
    one_tick = float(np.abs(run(substeps, states)[0] - base).max())
    closed = float(np.abs(run(substeps)[0] - base).max())
    return one_tick, closed


def free_arm(argv: list[str]) -> int:
    """``bench free-arm``: a free arm's response with fewer physics substeps, in encoder ticks."""
    from retouch_console.backend.plants.sim_arm import free_arm_timestep
    from retouch_console.robot import load_robot

    p = argparse.ArgumentParser(prog="retouch-console bench free-arm")
    p.add_argument("--seconds", type=float, default=4.0, help="length of the move [s]")
    args = p.parse_args(argv)
    config = load_robot()
    tick = 2 * math.pi / config.simulation.encoder_ticks
    period = config.control.period
    reference = int(round(period / config.simulation.timestep))
    chosen = int(round(period / free_arm_timestep(config)))
    print(
        f"free arm against {reference} substeps of {1e3 * period / reference:g} ms "
        f"(encoder tick {tick * 1e3:.3f} mrad)"
    )
    print(f"{'substeps':>8} {'one tick [ticks]':>17} {'closed loop [ticks]':>20}")
    worst = {}
    for steps in sorted({1, 2, 2 * reference, chosen}):
        one, closed = free_arm_deviation(config, steps, args.seconds, reference)
        worst[steps] = one
        print(f"{steps:>8} {one / tick:>17.4f} {closed / tick:>20.3f}")
    print(f"reproduce: retouch-console bench free-arm {shlex.join(argv)}".rstrip())
    print(
        f"free arm: {chosen} substep(s) per tick ([simulation].free_arm_timestep), one-tick deviation "
        f"{worst[chosen] / tick:.3f} encoder ticks"
    )
    return 0
