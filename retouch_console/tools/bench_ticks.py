"""Where a paced tick's time goes: stage by stage, paced and free-running, beside the machine's own
after-sleep cost of a fixed workload (``bench runtime`` prints both).

Staged runs: the loop's own body (:func:`~retouch_console.backend.runtime.worker.drain_commands`,
``Engine.tick``, the recorder's poll every ``POLL_EVERY`` ticks, ``Publisher.publish``) in a
process of its own, record mode with three simulated arms, the leader's hand target arriving
through the command queue from this process every 1/30 s of loop time (as the console's drag
handle does), paced at the loop's priority or as fast as possible. Wrappers time every stage
exclusively (a stage's own time, not its callees': the stages add up to the tick) with the
monotonic clock, which at FIFO priority is the thread's CPU time; ticks in which the loop lost
the CPU (wall time more than ``PREEMPTED_NS`` over the thread's CPU time) are left out of the
stages' figures, so a busy machine's other work does not count as a stage's.

The staged runs do a period's whole work inside the tick, so that one clock times every stage;
the loop itself hands the tick's results (the controllers' whole results, the units' values),
the take's row, the publish and the simulated arms' steps (the stages "results", "take row",
"publish", "hand hook" and "mujoco": the table's "of which the after-tick thread's" line) to
a thread of its own (``runtime/after_tick.py``), and its tick is the rest.

Fixed workload: the rig's three arms (their own models, no engine) stepped from one saved state
and a fixed run of small numpy calls, measured like a tick (the loop clock's thread CPU time),
back to back and once per period after the paced loop's sleep. The ratio is what this machine
charges for running a tick once per period instead of back to back: caches, TLB and branch
predictors refilled after whatever ran during the sleep.
"""

from __future__ import annotations

import gc
import math
import multiprocessing as mp
import queue
import time
from dataclasses import dataclass

import numpy as np

UI_RATE = 30.0  # Hz, the console's update rate (the drag handle's targets)
PREEMPTED_NS = 20_000  # a tick whose wall time exceeds its CPU time by more lost the CPU
WARM_TICKS = 500  # ticks before the measured ones (the take's start, caches, first pages)
AFTER_TICK = ("results", "take row", "publish")  # the stages (besides the world's) the after-tick thread runs


def handle_offset(t: float) -> np.ndarray:
    """The drag handle's scripted move at time t [s]: a 3 cm circle in 8 s, from where it starts [m]."""
    phase = 2 * math.pi * t / 8.0
    return 0.03 * np.array([math.cos(phase) - 1.0, math.sin(phase), 0.0])


class StageTimer:
    """Exclusive wall time [ns] per stage: entering a stage pauses the one it was entered from,
    so the stages of a tick add up to the tick (``acc`` holds this tick's, ``reset`` clears it)."""

    def __init__(self, names: list[str], clock=time.perf_counter_ns) -> None:
        self.clock = clock  # [ns]
        self.names = list(names)
        self.index = {name: i for i, name in enumerate(self.names)}
        self.acc = [0] * len(self.names)
        self._stack: list[int] = []
        self._mark = 0

    def enter(self, i: int) -> None:
        now = self.clock()
        if self._stack:
            self.acc[self._stack[-1]] += now - self._mark
        self._stack.append(i)
        self._mark = now

    def leave(self) -> None:
        now = self.clock()
        self.acc[self._stack.pop()] += now - self._mark
        self._mark = now

    def reset(self) -> None:
        self.acc = [0] * len(self.names)

    def wrap(self, name: str, function):
        """``function`` timed as stage ``name``."""
        i, enter, leave = self.index[name], self.enter, self.leave

        def timed(*args, **kwargs):
            enter(i)
            try:
                return function(*args, **kwargs)
            finally:
                leave()

        return timed


#: Stages outside the tick: the loop's work before it (the clock's ``before``).
BETWEEN = "between ticks"


def stage_names(units) -> list[str]:
    """The staged run's stages, in the order of a tick, for the rig's ``units``; the last,
    BETWEEN, is the loop's work before the tick (commands, the recorder's replies)."""
    return [
        "read",
        "controller",
        "trackers",
        "safety",
        *(f"hand hook {u}" for u in units),
        *(f"mujoco {u}" for u in units),
        "apply rest",
        "results",
        "take row",
        "engine rest",
        "publish",
        "loop rest",
        BETWEEN,
    ]


def instrument(timer: StageTimer, engine, publisher) -> None:
    """Wrap the engine's parts (instances, or classes in this process of its own) in ``timer``.

    mj_step and mj_kinematics are wrapped in this process's ``mujoco`` module and told apart by
    model, so that "mujoco <unit>" is the physics alone and "apply rest" the Python around it.
    """
    import mujoco

    from retouch_console.backend.control import tick as kernels
    from retouch_console.backend.control.controller import Controller
    from retouch_console.backend.runtime.controllers import Tracker
    from retouch_console.backend.runtime.recorder import RemoteTake

    by_model = {id(arm.model): f"mujoco {unit}" for unit, arm in engine.arms.items()}
    for name in ("mj_step", "mj_kinematics"):
        original = getattr(mujoco, name)
        wrapped = {key: timer.wrap(stage, original) for key, stage in by_model.items()}

        def dispatch(model, data, *rest, _wrapped=wrapped, _original=original):
            return _wrapped.get(id(model), _original)(model, data, *rest)

        setattr(mujoco, name, dispatch)
    for unit, arm in engine.arms.items():
        arm.read = timer.wrap("read", arm.read)
        arm.apply = timer.wrap("apply rest", arm.apply)
        arm._hooks[:] = [timer.wrap(f"hand hook {unit}", hook) for hook in arm._hooks]
    control = Controller.control
    controller_step, tracker_step = timer.wrap("controller", control), timer.wrap("trackers", control)

    def any_control(self, readings):
        return (tracker_step if self.kind == kernels.UNILATERAL else controller_step)(self, readings)

    Controller.control = any_control
    Tracker.control = timer.wrap("trackers", Tracker.control)
    engine.finish_tick = timer.wrap("results", engine.finish_tick)
    RemoteTake.append_tick = timer.wrap("take row", RemoteTake.append_tick)
    engine.safety.check_tick = timer.wrap("safety", engine.safety.check_tick)
    engine.tick = timer.wrap("engine rest", engine.tick)
    publisher.publish = timer.wrap("publish", publisher.publish)


@dataclass(frozen=True)
class StagedRun:
    """A staged run's per-tick figures [µs]: stages (ticks, stages) for the kept ticks, and every
    tick's thread CPU and wall time."""

    names: tuple[str, ...]
    stages: np.ndarray
    cpu: np.ndarray
    wall: np.ndarray
    paced: bool
    fifo: bool

    @property
    def kept(self) -> int:
        return int(self.stages.shape[0])


def _staged_loop(options, paced: bool, ticks: int, commands, counter, out) -> None:
    """The loop's body with every stage timed (see the module docstring); puts a StagedRun."""
    from retouch_console.backend.runtime import SetMode
    from retouch_console.backend.runtime.recorder import Recorder
    from retouch_console.backend.runtime.state import StateBoard
    from retouch_console.backend.runtime.timing import LoopClock, try_realtime_priority
    from retouch_console.backend.runtime.worker import BetweenTicks, Publisher, _housekeeping, build_engine

    recorder = Recorder(options.data_root)
    engine = build_engine(options, takes=recorder.begin_take)
    board = StateBoard(engine.n, len(engine.config.links), create=True)
    try:
        fifo = try_realtime_priority() if paced else False
        clock = LoopClock(engine.period, paced)
        publisher = Publisher(board, engine, clock, fifo)
        timer = StageTimer(stage_names(engine.arms))
        instrument(timer, engine, publisher)
        between = timer.wrap(BETWEEN, BetweenTicks(commands, engine, publisher, recorder, clock))
        loop = timer.index["loop rest"]
        engine.handle(SetMode("record"))
        out.put(("ready", engine.rig.arms["leader"].hand_pose()[0]))
        rows = np.zeros((ticks, len(timer.names)), dtype=np.int64)
        cpu, wall = np.zeros(ticks, dtype=np.int64), np.zeros(ticks, dtype=np.int64)
        gc.collect()
        gc.freeze()
        gc.disable()
        house = {"gc": time.perf_counter()}
        for k in range(WARM_TICKS + ticks):
            clock.wait(idle=lambda: _housekeeping(house, publisher), before=between)
            timer.enter(loop)
            engine.tick(0)
            publisher.publish()
            timer.leave()
            clock.done()
            counter.value = clock.ticks
            if k >= WARM_TICKS:
                rows[k - WARM_TICKS] = timer.acc
                cpu[k - WARM_TICKS], wall[k - WARM_TICKS] = clock.last_cpu_ns, clock.last_compute_ns
            timer.reset()
        gc.enable()
        kept = (wall - cpu) <= PREEMPTED_NS
        out.put(
            (
                "done",
                StagedRun(tuple(timer.names), rows[kept] / 1e3, cpu / 1e3, wall / 1e3, paced, fifo),
            )
        )
    finally:
        engine.stop()
        recorder.close(timeout=10.0)
        board.close()
        board.unlink()


def staged_run(options, paced: bool, ticks: int, timeout: float = 180.0) -> StagedRun:
    """A staged run (see the module docstring) in its own process, fed the drag handle's targets
    from this one at 30 Hz of the loop's time."""
    from retouch_console.backend.runtime import SetHandTarget
    from retouch_console.backend.runtime.commands import Envelope

    context = mp.get_context("spawn")
    commands, out = context.Queue(), context.Queue()
    counter = context.Value("q", 0, lock=False)
    process = context.Process(
        target=_staged_loop, args=(options, paced, ticks, commands, counter, out), daemon=False
    )
    process.start()
    try:
        deadline = time.monotonic() + timeout
        start = None
        while start is None:
            if not process.is_alive() or time.monotonic() > deadline:
                raise RuntimeError("the staged run's process ended before it was ready (see above)")
            try:
                _, start = out.get(timeout=0.5)
            except queue.Empty:
                pass
        period = 1.0 / options.rate
        every = max(1, round(1.0 / (UI_RATE * period)))
        sent, due = 0, 0
        while time.monotonic() < deadline:
            try:
                _, result = out.get_nowait()
                return result
            except queue.Empty:
                if not process.is_alive():  # its last words may still be on their way
                    try:
                        return out.get(timeout=2.0)[1]
                    except queue.Empty:
                        raise RuntimeError("the staged run ended without its figures (see above)") from None
            tick = counter.value
            if tick >= due:
                sent += 1
                target = SetHandTarget("leader", start + handle_offset(tick * period))
                commands.put(Envelope(sent, target, reply=False))
                due = tick + every
            time.sleep(0.0003)
        raise TimeoutError(f"the staged run did not finish within {timeout:g} s")
    finally:
        process.join(15.0)
        if process.is_alive():
            process.kill()
            process.join(2.0)


def _fixed_workload(paced: bool, periods: int, rate: float, out) -> None:
    """The fixed workload (see the module docstring), ``periods`` times; puts CPU p50/p99 [µs]."""
    import mujoco

    from retouch_console.backend.runtime.rig import build_sim_rig
    from retouch_console.backend.runtime.timing import LoopClock, try_realtime_priority
    from retouch_console.robot import load_robot

    config = load_robot()
    rig = build_sim_rig(config, period=1.0 / rate)
    saved = [
        (arm.model, arm.data, arm.substeps, arm.data.qpos.copy(), arm.data.qvel.copy())
        for arm in rig.arms.values()
    ]
    warm = [arm.data.qacc_warmstart.copy() for arm in rig.arms.values()]
    values = np.linspace(-1.0, 1.0, config.n_joints)
    lower, upper = -0.5 * np.ones(config.n_joints), 0.5 * np.ones(config.n_joints)

    def work() -> None:
        for (model, data, substeps, qpos, qvel), start in zip(saved, warm):
            data.qpos[:], data.qvel[:], data.qacc_warmstart[:] = qpos, qvel, start
            mujoco.mj_step(model, data, substeps)
            mujoco.mj_kinematics(model, data)
        y = values
        for _ in range(40):
            y = np.minimum(np.maximum(y, lower), upper)

    fifo = try_realtime_priority() if paced else False
    clock = LoopClock(1.0 / rate, paced)
    cpu = np.zeros(periods, dtype=np.int64)
    gc.disable()
    for k in range(WARM_TICKS // 5 + periods):
        clock.wait()
        work()
        clock.done()
        if k >= WARM_TICKS // 5:
            cpu[k - WARM_TICKS // 5] = clock.last_cpu_ns
    gc.enable()
    out.put((float(np.percentile(cpu, 50)) / 1e3, float(np.percentile(cpu, 99)) / 1e3, fifo))


def fixed_workload(paced: bool, periods: int, rate: float) -> tuple[float, float, bool]:
    """CPU p50, p99 [µs] of the fixed workload, paced (after a sleep) or back to back, in a
    process of its own; and whether it ran at FIFO priority."""
    context = mp.get_context("spawn")
    out = context.Queue()
    process = context.Process(target=_fixed_workload, args=(paced, periods, rate, out), daemon=False)
    process.start()
    try:
        return out.get(timeout=120.0 + periods / rate)
    finally:
        process.join(15.0)
        if process.is_alive():
            process.kill()
            process.join(2.0)


def stage_table(paced: StagedRun, free: StagedRun) -> list[str]:
    """The breakdown as lines: per stage p50 / p99 [µs] paced and free-running, and the ratio;
    then the tick (the stages' sum, without BETWEEN) and the physics alone in it."""

    def line(label: str, paced_values: np.ndarray, free_values: np.ndarray) -> str:
        p50, p99 = np.percentile(paced_values, [50, 99])
        f50, f99 = np.percentile(free_values, [50, 99])
        ratio = f"{p50 / f50:.2f}" if f50 > 0.05 else "-"
        return f"{label:<36} {p50:>9.1f} {p99:>7.1f}   {f50:>8.1f} {f99:>7.1f}   {ratio}"

    head = f"{'stage [µs per tick]':<36} {'paced p50':>9} {'p99':>7}   {'free p50':>8} {'p99':>7}"
    lines = [head + "   paced/free p50"]
    names = paced.names
    inside = [i for i, name in enumerate(names) if name != BETWEEN]
    lines += [line(names[i], paced.stages[:, i], free.stages[:, i]) for i in inside]
    mujoco = [i for i, name in enumerate(names) if name.startswith("mujoco ")]
    # what the loop's process does in its after-tick thread (runtime/after_tick.py), not the tick
    after = mujoco + [
        i for i, name in enumerate(names) if name.startswith("hand hook ") or name in AFTER_TICK
    ]
    loop = [i for i in inside if i not in after]
    for label, columns in (
        ("the tick (sum)", inside),
        ("  of which mujoco", mujoco),
        ("  of which the after-tick thread's", after),
        ("  the rest: the loop's", loop),
    ):
        lines.append(line(label, paced.stages[:, columns].sum(axis=1), free.stages[:, columns].sum(axis=1)))
    between = names.index(BETWEEN)
    lines.append(line(BETWEEN + " (not in it)", paced.stages[:, between], free.stages[:, between]))
    return lines
