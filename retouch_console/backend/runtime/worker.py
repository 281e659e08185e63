"""The loop's process: build the engine, then tick, drain commands and publish, paced or not.

Started by :class:`~retouch_console.backend.runtime.door.Runtime` with the ``spawn`` method, so
nothing of the console's process (threads, the web server) comes along. Between two ticks, in
the slack the last tick left (:class:`BetweenTicks`), the loop drains the command queue without
blocking and looks at the recorder's replies; after each tick it publishes the state to the
shared board (a few µs). Cyclic garbage collection is frozen and run only in a tick's slack, so
it never lands inside a tick.

Stopping: the console stops the loop with the queue's sentinel. Signals sent to the whole
process group (Ctrl-C in a terminal, ``timeout``, a service manager's stop) must not kill the
loop's processes halfway: SIGINT is ignored (the console handles it and sends the sentinel) and
SIGTERM ends the loop as the sentinel does. The recorder process inherits both as ignored (a
spawned child keeps ignored dispositions), so a take running at that moment is still saved;
it ends when the loop asks it to. What the loop's process creates and shares (the recorder's
ring and queues) is named in :class:`LoopResources` and sent to the console's process first,
which releases whatever a crashed loop left behind.
"""

from __future__ import annotations

import gc
import os
import queue
import signal
import sys
import time
import traceback
from dataclasses import dataclass

import numpy as np

from retouch_console.backend.runtime.after_tick import AfterTickThread, after_tick_thread
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.estop import EmergencyLine
from retouch_console.backend.runtime.events import LoopEvent
from retouch_console.backend.runtime.recorder import Recorder, may_hold_items
from retouch_console.backend.runtime.state import HAND_UNITS, MAX_OBJECTS, SCALARS, STATS, UNITS, StateBoard
from retouch_console.backend.runtime.timing import LoopClock, try_realtime_priority
from retouch_console.errors import RetouchError

REPLIES_KEPT = 16
POLL_EVERY = 10  # ticks between looks at the recorder's replies
SWITCH_INTERVAL = 1e-4  # s: the journal thread gets the lock briefly, the loop gets it back soon
STATS_EVERY = 50  # ticks between window-percentile updates
TOTALS_EVERY = 500  # ticks between whole-run percentile updates
# Percentiles are computed in a tick's slack (tens to hundreds of µs: they never land inside a
# tick); a loop that has no slack for this many ticks computes them in the tick instead.
FIGURES_OVERDUE = 4 * TOTALS_EVERY
# The scene (link poses and hand of each unit, then the hand targets and the scene's objects) is
# written one part per tick, each part every SCENE_EVERY ticks (125 Hz at 500 Hz: the console draws
# at 30 Hz): a quarter of it in every tick, not all of it in every fourth.
SCENE_EVERY = len(UNITS) + 1


@dataclass(frozen=True)
class LoopResources:
    """What the loop's process creates that outlives it if it dies hard (kill -9, a segfault).

    pids: helper processes it started (the recorder); blocks: shared-memory names; semaphores:
    the named semaphores of its queues. All are released by the process itself on every exit
    it lives through; the console's process releases what is left after a hard death.
    """

    pids: tuple[int, ...] = ()
    blocks: tuple[str, ...] = ()
    semaphores: tuple[str, ...] = ()


def queue_semaphores(q) -> tuple[str, ...]:
    """The names of a ``multiprocessing`` queue's semaphores (its read/write locks and counter)."""
    names = []
    for attribute in ("_rlock", "_wlock", "_sem"):
        name = getattr(getattr(getattr(q, attribute, None), "_semlock", None), "name", None)
        if name:
            names.append(name)
    return tuple(names)


def recorder_resources(recorder: Recorder) -> LoopResources:
    """The recorder's process, ring and queue semaphores (created in the loop's process)."""
    return LoopResources(
        pids=(recorder.process.pid,),
        blocks=(recorder.ring.name,),
        semaphores=queue_semaphores(recorder.requests) + queue_semaphores(recorder.replies),
    )


class StopRequest:
    """Set by SIGTERM: the loop finishes as if the console had sent the sentinel."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum, frame) -> None:
        self.requested = True


class Publisher:
    """Writes an engine's state and a clock's figures to a :class:`StateBoard`."""

    def __init__(self, board: StateBoard, engine, clock: LoopClock, fifo: bool) -> None:
        self.board, self.engine, self.clock, self.fifo = board, engine, clock, fifo
        self.replies: list[tuple[int, bool, str, list]] = []  # (id, ok, message, event rows)
        self._text_version = -1
        self._window = (0.0, 0.0, 0.0)
        self._totals = (0.0, 0.0, 0.0)
        self._compute = (0.0, 0.0)
        self._cpu = (0.0, 0.0, 0.0)
        self._after_tick_cpu = (0.0, 0.0)
        #: the after-tick thread (set by the loop; None: the tick does it all)
        self.after_tick: AfterTickThread | None = None
        self._wake = (0.0, 0.0)
        self._rate = 0.0
        self._rate_mark = (0, time.perf_counter())
        self._window_tick = self._totals_tick = 0
        rig = engine.rig
        self.object_names = list(rig.objects)[:MAX_OBJECTS]
        self.link_names = list(next(iter(rig.arms.values())).link_names)
        v = board.views
        # Each unit's views, looked up once (not a formatted key per field and tick).
        self._unit_views = [(unit, v[f"{unit}/present"], v[f"{unit}/values"]) for unit in UNITS]
        self._target_views = [(unit, v[f"{unit}/target"]) for unit in HAND_UNITS]
        self._present = [None] * len(UNITS)  # the flags last written per unit
        self._scalars, self._stats = v["scalars"][: len(SCALARS)], v["stats"][: len(STATS)]
        self._command = v["command"]
        self._scene = [self._links_writer(unit) for unit in UNITS] + [self._write_targets_and_objects]
        self._scene_pending = True  # the first publish writes the whole scene

    def _links_writer(self, unit: str):
        """What writes ``unit``'s link poses and hand site to the board (a no-op without the unit).

        A simulated arm's MjData lives as long as the arm: its rows are copied from views made
        here. A real arm poses its kinematic model when its ``data`` is read, so it is read then.
        """
        v = self.board.views
        links_pos, links_quat, hand = v[f"{unit}/links_pos"], v[f"{unit}/links_quat"], v[f"{unit}/hand"]
        arm = self.engine.rig.arms.get(unit)
        if arm is None:
            return lambda: None
        bodies = np.asarray(arm.link_bodies)
        if arm.simulated and len(bodies) and np.all(np.diff(bodies) == 1):
            data, first, last = arm.data, int(bodies[0]), int(bodies[-1]) + 1
            sources = (data.xpos[first:last], data.xquat[first:last], data.site_xpos[arm.hand_site])

            def write_views() -> None:
                links_pos[:], links_quat[:], hand[:] = sources

            return write_views

        def write_posed() -> None:
            data, bodies = arm.data, arm.link_bodies
            links_pos[:] = data.xpos[bodies]
            links_quat[:] = data.xquat[bodies]
            hand[:] = data.site_xpos[arm.hand_site]

        return write_posed

    def _write_targets_and_objects(self) -> None:
        e, v = self.engine, self.board.views
        for unit, row in self._target_views:
            hand = e.rig.hands.get(unit)
            target = None if hand is None else hand.target
            if target is None:
                row[0] = 0.0
            else:
                row[0] = 1.0
                row[1:4] = target.position
                row[4:8] = np.nan if target.rotation is None else target.rotation
                row[8] = np.nan if target.gripper is None else target.gripper
        if self.object_names:
            positions, quats = e.rig.object_poses()
            k = len(self.object_names)
            v["objects_pos"][:k] = positions[:k]
            v["objects_quat"][:k] = quats[:k]

    def reply(self, ident: int, ok: bool, message: str, events: tuple[LoopEvent, ...] = ()) -> None:
        """Answer command ``ident``; ``events``: what it made happen."""
        row = (ident, ok, message, [e.row() for e in events])
        self.replies = [*self.replies[-(REPLIES_KEPT - 1) :], row]
        self._text_version = -1

    def text(self) -> dict:
        e = self.engine
        return {
            "backend": self.engine.rig.describe(),
            "mode": e.mode,
            "phase": e.phase,
            "recording": e.recording_name,
            "safety": e.safety.state,
            "reason": e.safety.reason,
            "message": e.message,
            "events": e.log.rows(),
            "last_saved": e.last_saved,
            "policy_counts": e.policy_counts,
            "replies": self.replies,
            "objects": self.object_names,
            "link_names": self.link_names,
        }

    def refresh_figures(self) -> None:
        """Update the published percentiles that are due: the window's every STATS_EVERY ticks,
        the whole run's every TOTALS_EVERY. Called in a tick's slack (see :meth:`publish`)."""
        clock = self.clock
        if clock.ticks - self._window_tick >= STATS_EVERY:
            self._window_tick = clock.ticks
            self._window = clock.window_percentiles()
            ticks, mark = self._rate_mark
            now = time.perf_counter()
            if clock.ticks > ticks and now > mark:
                self._rate = (clock.ticks - ticks) / (now - mark)
            self._rate_mark = (clock.ticks, now)
        elif clock.ticks - self._totals_tick >= TOTALS_EVERY:
            self._totals_tick = clock.ticks
            self._totals = clock.total_percentiles()
            self._compute = clock.compute_percentiles()
            self._cpu = clock.cpu_percentiles()
            if self.after_tick is not None:
                self._after_tick_cpu = self.after_tick.cpu_percentiles()[:2]
            self._wake = clock.wake_percentiles()

    def publish(self) -> None:
        e, clock = self.engine, self.clock
        # Unpaced there is no slack; paced, only a loop that never has any computes them here.
        if not clock.paced or clock.ticks - self._window_tick >= FIGURES_OVERDUE:
            self.refresh_figures()
        self.board.begin()
        self._scalars[:] = (
            e.time,
            e.time - e.mode_start,
            e.recording_time,
            e.recording_duration,
            e.alpha,
            e.speed,
            e.ticks,
            time.time(),  # the wall clock, for readers' latency (about 50 ns)
        )
        p50, p99, pmax = self._window
        t50, t99, tmax = self._totals
        (c50, c99), (u50, u99, umax), (w50, w99) = self._compute, self._cpu, self._wake
        self._stats[:] = (
            self._rate,
            p50 * 1e3,
            p99 * 1e3,
            pmax * 1e3,
            t50 * 1e3,
            t99 * 1e3,
            max(tmax, clock.max_error) * 1e3,
            clock.misses,
            clock.compute_mean * 1e3,
            clock.max_compute * 1e3,
            clock.ticks,
            clock.paced,
            self.fifo,
            c50 * 1e3,
            c99 * 1e3,
            u50 * 1e3,
            u99 * 1e3,
            umax * 1e3,
            w50 * 1e3,
            w99 * 1e3,
            self._after_tick_cpu[0] * 1e3,
            self._after_tick_cpu[1] * 1e3,
        )
        unit_values, arms, written = e.values, e.rig.arms, self._present
        for i, (unit, present, rows) in enumerate(self._unit_views):
            values = unit_values.get(unit)
            flags = (values is not None, unit in arms)
            if flags != written[i]:
                present[0], present[1] = written[i] = flags
            if values is not None:
                rows[0], rows[1], rows[2], rows[3] = (
                    values.angle,
                    values.velocity,
                    values.reaction_torque,
                    values.torque_ref,
                )
        if self._scene_pending:
            for part in self._scene:
                part()
            self._scene_pending = False
        else:
            self._scene[clock.ticks % SCENE_EVERY]()
        result = e.last_result if e.controller is not None else None
        if result is not None:
            command = self._command
            command[0], command[1], command[2] = (
                result.command.angle,
                result.command.velocity,
                result.command.torque,
            )
        if e.text_version != self._text_version:
            self.board.write_text(self.text())
            self._text_version = e.text_version
        self.board.end()


def watchdog_active(options) -> bool:
    """Whether the overrun watchdog trips a safe stop in a run with these options."""
    if options.overrun_watchdog is not None:
        return options.overrun_watchdog
    return any(options.ports.values())


def build_engine(options, takes=None, camera_board: str | None = None):
    """The engine the options describe; ``takes`` starts takes (the recorder's in the loop).

    With ``options.cameras`` the camera process starts too (``engine.camera_process``; stop it
    with ``headless.close_cameras``), keeping the latest frames on the board ``camera_board``.
    """
    from retouch_console.backend.plants.hardware_arm import open_hardware_units
    from retouch_console.backend.runtime.cameras import resolve_choice
    from retouch_console.backend.runtime.controllers import load_params
    from retouch_console.backend.runtime.engine import assemble_engine
    from retouch_console.backend.store import RecordingStore
    from retouch_console.robot import load_robot

    config = load_robot(options.robot)
    period = None if options.rate is None else 1.0 / options.rate
    params, note = load_params(config, options.profile, period)
    if options.cameras is not None:  # checked before any arm is opened
        resolve_choice(config.cameras, options.cameras, not (options.ports or {}).get("follower"))
    hardware = open_hardware_units(config, options.ports or {}, latency_timer_ms=options.latency_ms)
    try:
        # The loop's own process never opens recording files: takes go to the recorder process,
        # recordings to replay come from the console's process through shared memory.
        store = None if takes is not None else RecordingStore(options.data_root)
        folder = None
        if options.cameras is not None:  # the camera files go beside the takes' journals
            from retouch_console.backend.store.paths import resolve_data_dir
            from retouch_console.backend.store.store import JOURNAL_DIR

            folder = resolve_data_dir(options.data_root) / JOURNAL_DIR
        engine = assemble_engine(
            config,
            params,
            store=store,
            takes=takes,
            scene=options.scene,
            seed=options.seed,
            noise_std=options.noise_std,
            hardware=hardware,
            cameras=options.cameras,
            camera_folder=folder,
            camera_paced=options.paced,
            camera_board=camera_board,
        )
        engine.policy_waits = not options.paced  # real time: a late prediction is held, never waited for
    except BaseException:
        for unit in hardware.values():
            unit.close()
        raise
    if note:
        engine.message = note
    return engine


def _housekeeping(state: dict, publisher: Publisher) -> None:
    """A tick's slack: the young generation's garbage once a second, the due percentiles."""
    now = time.perf_counter()
    if now - state["gc"] > 1.0:
        gc.collect(0)
        state["gc"] = now
    else:
        publisher.refresh_figures()


class BetweenTicks:
    """What the loop does before every tick, outside the tick (the clock's ``before``: paced, in
    the slack after the last tick): the queued commands, and every POLL_EVERY ticks the
    recorder's replies and a look whether the console's process is still there. ``running``
    turns False at the stop sentinel or when the console's process is gone. An emergency
    stop's press (``estop``, its own line: no queue) is taken first, and again between two
    queued commands (:func:`drain_commands`), so it starts the safe stop in the very next tick."""

    def __init__(
        self,
        commands,
        engine,
        publisher: Publisher,
        recorder: Recorder,
        clock: LoopClock,
        after_tick: AfterTickThread | None = None,
        estop: EmergencyLine | None = None,
    ) -> None:
        self.commands, self.engine, self.publisher = commands, engine, publisher
        self.recorder, self.clock, self.after_tick = recorder, clock, after_tick
        self.estop = estop
        self.parent = os.getppid()
        self.running = True

    def __call__(self) -> None:
        if self.after_tick is not None:
            self.after_tick.settle()  # the world has moved on: commands see it as the next tick will
        if not drain_commands(self.commands, self.engine, self.publisher, self.estop):
            self.running = False
        if self.clock.ticks % POLL_EVERY == 0:
            _collect(self.engine, self.recorder.poll())
            if os.getppid() != self.parent:  # the console's process is gone: stop safely
                self.running = False


def hand_over_after_tick(engine, publisher: Publisher) -> AfterTickThread | None:
    """The loop's after-tick thread (``runtime/after_tick.py``): from now on each tick's results
    wait for it (``engine.defer_results``), and after every tick it makes them (the units'
    values, the take's row), publishes and steps the simulated arms. Made by the thread that
    runs the loop (it inherits its priority)."""
    engine.defer_results = True
    after = after_tick_thread(engine.rig, jobs=(engine.finish_tick, publisher.publish))
    publisher.after_tick = after
    return after


def take_emergency_stop(estop: EmergencyLine | None, engine) -> None:
    """Start the safe stop of a press on the e-stop's line (if any came since the last look)."""
    if estop is None:
        return
    reason = estop.taken()
    if reason is not None:
        engine.trip(reason)


def drain_commands(commands, engine, publisher: Publisher, estop: EmergencyLine | None = None) -> bool:
    """Apply every queued command to ``engine`` (between two ticks), answering those that want a
    reply through ``publisher``; False once the stop sentinel (None) was taken. A press on the
    e-stop's line is looked at first and after each command: it goes before what was queued."""
    take_emergency_stop(estop, engine)
    while may_hold_items(commands):
        try:
            envelope = commands.get_nowait()
        except queue.Empty:
            break
        if envelope is None:
            return False
        before = engine.log.number
        try:
            text, ok = engine.handle(envelope.command), True
        except RetouchError as exc:
            text, ok = str(exc), False
        except Exception as exc:  # a bad command never ends the loop
            text, ok = f"{type(exc).__name__}: {exc}", False
        if envelope.reply:
            publisher.reply(envelope.id, ok, text, engine.log.since(before))
        elif not ok:  # no reply tells it: the state's event does
            engine.refused(type(envelope.command).__name__, text)
        take_emergency_stop(estop, engine)
    return True


def run_worker(
    options,
    board_name: str,
    commands,
    ready,
    camera_board: str | None = None,
    estop: EmergencyLine | None = None,
) -> None:
    """The process's main: set up, report "ok" (or the error) through ``ready``, loop until told.

    ``ready`` first carries a :class:`LoopResources` (once the recorder runs; another once the
    camera process runs), then "ok" or the error message. camera_board: the shared block for
    the cameras' latest frames (made by the console's process). estop: the emergency stop's
    line (:mod:`.estop`, made by the console's process).
    """
    # Ignored before the recorder starts, so that it inherits both as ignored.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    stop = StopRequest()
    recorder = engine = board = None
    try:
        sys.setswitchinterval(SWITCH_INTERVAL)
        recorder = Recorder(options.data_root)
        ready.send(recorder_resources(recorder))
        signal.signal(signal.SIGTERM, stop)
        engine = build_engine(options, takes=recorder.begin_take, camera_board=camera_board)
        if engine.camera_process is not None:
            cameras = engine.camera_process
            ready.send(LoopResources(pids=(cameras.pid,), semaphores=cameras.semaphores))
        # The parent owns the block and unlinks it (spawned children share its resource tracker).
        board = StateBoard(engine.n, len(engine.config.links), name=board_name)
        # Only a paced loop: an unpaced one has no deadline to keep, and at FIFO priority it
        # would take a whole CPU from everything else (other loops' ticks included) while it runs.
        fifo = try_realtime_priority() if options.realtime_priority and options.paced else False
        clock = LoopClock(engine.period, options.paced)
        publisher = Publisher(board, engine, clock, fifo)
        publisher.publish()
    except Exception as exc:  # the console shows this line; a traceback goes to stderr
        if not isinstance(exc, RetouchError):
            traceback.print_exc()
        try:
            if engine is not None:
                engine.rig.close()  # real arms: torque off
        finally:
            if engine is not None:
                _close_cameras(engine)
            if board is not None:
                board.close()
            if recorder is not None:
                _close_recorder(recorder, timeout=2.0)
        message = (
            str(exc)
            if isinstance(exc, RetouchError)
            else f"runtime failed to start: {type(exc).__name__}: {exc}"
        )
        ready.send(message)
        return
    ready.send("ok")
    ready.close()
    gc.collect()
    gc.freeze()
    gc.disable()
    house = {"gc": time.perf_counter()}
    watchdog = watchdog_active(options)
    # Made after the priority was granted, so the after-tick thread inherits it.
    after = hand_over_after_tick(engine, publisher) if options.after_tick_thread else None
    between = BetweenTicks(commands, engine, publisher, recorder, clock, after, estop)
    # Unpaced, a loop with no motion to run as fast as it can still ticks the world: it rests
    # one period per tick then (about real time), instead of spinning a whole core for nothing.
    rest = 0.0 if options.paced else engine.period
    try:
        while between.running and not stop.requested:
            clock.wait(idle=lambda: _housekeeping(house, publisher), before=between)
            engine.tick(clock.consecutive_misses if watchdog else 0)
            if after is not None:
                after.start()  # the results, the publish and the world's step, while the loop sleeps
            else:
                publisher.publish()
            clock.done()
            if rest and engine.mode == Mode.IDLE:
                time.sleep(rest)
    finally:
        # Every step runs whatever the one before raised: torque off, the take, the recorder.
        try:
            try:
                try:
                    if after is not None:
                        after.close()  # the step under way ends; the arms step in apply again
                finally:
                    engine.stop()
            except RetouchError as exc:
                engine.message = str(exc)
            finally:
                try:
                    for arm in engine.rig.arms.values():
                        arm.torque_off()
                finally:
                    engine.rig.close()
        finally:
            try:
                _close_cameras(engine)  # after the take's last frame: its file is finished
                _collect(engine, _close_recorder(recorder))
                publisher.publish()
            finally:
                board.close()


def _close_recorder(recorder: Recorder, timeout: float = 30.0) -> list[tuple]:
    """Stop the recorder (pending saves finish) and release its ring; its last replies.

    It ignores SIGTERM (see the module's note), so one that does not end when asked is killed.
    """
    try:
        return recorder.close(timeout=timeout)
    finally:
        if recorder.process.is_alive():
            recorder.process.kill()
            recorder.process.join(2.0)


def _close_cameras(engine) -> None:
    from retouch_console.backend.runtime.headless import close_cameras

    problem = close_cameras(engine)
    if problem is not None:
        engine.say(problem)


def _collect(engine, replies: list[tuple]) -> None:
    """Hand the recorder's answers to the engine (saved names, failures)."""
    for kind, _ident, value in replies:
        if kind == "saved":
            engine.saved(value)
        elif kind == "note":
            engine.say(f"{engine.message}; {value}" if engine.message else value)
        elif kind == "error":
            engine.not_saved(value)
