"""The runtime's door: start the control loop, send it commands, read its latest state, stop it.

This is the only thing the console imports from the backend besides the store::

    from retouch_console.backend.runtime import Runtime, RuntimeOptions, Mode, SetMode, SetHandTarget

    with Runtime(RuntimeOptions()) as runtime:     # spawns the loop process (simulation)
        runtime.send(SetMode(Mode.RECORD))         # raises RefusedError if it cannot be done now
        runtime.use_recording(recording, "take-1")  # a Recording loaded here: Play replays it
        runtime.send(SetHandTarget("leader", (0.25, 0.0, 0.35)), wait=False)
        state = runtime.state()                    # StateSnapshot, never blocks the loop
        runtime.send(Stop())                       # saves the take; state.last_saved names it
        runtime.state().events                     # LoopEvents: TAKE_SAVED, REFUSED, SAFE_STOP, …
        runtime.emergency_stop("by the console")   # a safe stop at the next tick; never waits
        runtime.camera_names()                     # the cameras drawn (RuntimeOptions.cameras)
        runtime.latest_camera_frame("wrist")       # (time [s], (H, W, 3) uint8) or None

The loop runs in its own process (``spawn``), so the console's Python work never shares an
interpreter lock with it. State comes through a seqlocked shared-memory board
(:mod:`.state`); commands go through a queue the loop drains between ticks (:mod:`.commands`).

Lifetimes: this process creates, and unlinks on every exit path, the state board, the command
queue, the emergency stop's line (:mod:`.estop`) and the blocks of shared recordings. The loop's
process creates the recorder's ring and queues and releases them itself whenever it ends
normally or by a signal it handles; when it
dies hard (kill -9, a crash of the interpreter) this process releases what it named
(:class:`~.worker.LoopResources`), so the interpreter's resource tracker has nothing to report.
"""

from __future__ import annotations

import itertools
import multiprocessing as mp
import os
import signal
import threading
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from retouch_console.backend.runtime.cameras import CameraChoice, FrameBoard, resolve_choice
from retouch_console.backend.runtime.state import Reply, StateBoard, StateSnapshot, snapshot
from retouch_console.errors import RecordingError, RefusedError, RetouchError
from retouch_console.robot import load_robot

if TYPE_CHECKING:  # the description imports MuJoCo, which this side of the door does not need
    from retouch_console.backend.runtime.commands import Command
    from retouch_console.backend.store import Recording
    from retouch_console.robot.description import SceneBuilder


@dataclass(frozen=True)
class RuntimeOptions:
    """How to run the loop (all picklable: they cross into the loop's process).

    robot: robot name (robots/<name>/robot.toml). data_root: the recording store's folder (None
    = the store's default). rate: loop rate [Hz] (None = 1 / [control].period). paced: hold real
    time (else as fast as possible). scene: the builder of the follower's scene, a module-level
    function ``builder(config) -> mujoco.MjSpec`` (by name: ``tasks.scenes.scene_named``; None =
    the arm on a plain desk). profile: nominal-model profile (None = [control].profile).
    seed, noise_std: the simulated encoders' noise (None = [simulation].noise_std).
    realtime_priority: ask the OS for a real-time (FIFO) priority for a paced loop, if allowed
    (never for an unpaced one: it has no deadlines, and would take a whole CPU from the rest).
    overrun_watchdog: trip a safe stop after [safety].missed_deadlines_trip consecutive misses.
    None (the default) = on when a unit is a real arm: a late tick of a simulated rig only
    delays the simulated world (misses are still counted and shown), while a real arm left
    without fresh torque for several periods is a hazard.
    ports: unit -> serial port of a real arm ({"follower": "/dev/ttyUSB1"}, as
    ``commands.hw.unit_ports`` gives); units without one are simulated. The loop's process
    opens them and switches their torque off when it ends, however it ends. latency_ms: the
    serial driver's reply allowance [ms] on those ports (None = as ``hw check`` finds it).
    cameras: the cameras every take records (``CameraChoice``: simulated ones by name, USB ones
    by device), drawn in a process of their own; None (the default): no cameras.
    after_tick_thread: what a period owes after its apply (the tick's results and the take's
    row, the state's publish, the simulated arms' physics) runs in a thread of its own while the
    loop sleeps
    (``runtime/after_tick.py``; the same results to the bit); False: inside the loop's tick, as
    headless runs do.
    """

    robot: str = "crane_x7"
    data_root: str | None = None
    rate: float | None = None
    paced: bool = True
    scene: SceneBuilder | None = None
    profile: str | None = None
    seed: int | None = None
    noise_std: float | None = None
    realtime_priority: bool = True
    overrun_watchdog: bool | None = None
    ports: dict[str, str | None] = field(default_factory=dict)
    latency_ms: float | None = None
    cameras: CameraChoice | None = None
    after_tick_thread: bool = True


@contextmanager
def _children_ignore_stop_signals():
    """Start children with SIGINT and SIGTERM ignored (they inherit it; the loop handles its own).

    Ctrl-C and a group-wide SIGTERM then reach the console, which stops the loop in order,
    instead of killing the loop's processes halfway. Only the main thread may set handlers.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def release_leftovers(resources) -> None:
    """Release what a loop process named and did not release (it died hard): idempotent.

    A name already gone was released by its owner and is left alone (unregistering it again
    would make the resource tracker raise KeyError).
    """
    from retouch_console.backend.runtime.leftovers import release

    release(resources.pids, resources.blocks, resources.semaphores, tracked=True)


def _merged(one, other):
    """Two ``LoopResources`` as one (the recorder's, then the camera process's)."""
    return type(one)(one.pids + other.pids, one.blocks + other.blocks, one.semaphores + other.semaphores)


class Runtime:
    """Handle on the control loop's process. Not thread-safe for ``send``; ``state`` is."""

    def __init__(self, options: RuntimeOptions | None = None) -> None:
        self.options = options or RuntimeOptions()
        config = load_robot(self.options.robot)
        self._n_joints, self._n_links = config.n_joints, len(config.links)
        self._joint_names = tuple(config.joint_names)
        self._camera_names: tuple[str, ...] = ()
        self._camera_shape = (config.cameras.height, config.cameras.width, 3)
        if self.options.cameras is not None:  # an unknown name is refused here, before any start
            sim, devices = resolve_choice(
                config.cameras, self.options.cameras, not self.options.ports.get("follower")
            )
            self._camera_names = sim.names + tuple(n for n, _ in devices)
        self._frames: FrameBoard | None = None
        self._board: StateBoard | None = None
        self._process: mp.process.BaseProcess | None = None
        self._commands: mp.Queue | None = None
        self._ids = itertools.count(1)
        self._resources = None  # worker.LoopResources, once the loop's process named them
        self._ledger = None  # the file naming what this runtime owns, while it runs
        self._estop = None  # the emergency stop's line into the loop (estop.EmergencyLine)

    def start(self, timeout: float = 60.0) -> None:
        """Spawn the loop process; return once it publishes its first state.

        Raises :class:`RetouchError` with the loop's own message if it fails to start.
        """
        if self.running:
            raise RefusedError("the runtime is already running")
        from retouch_console.backend.runtime.estop import EmergencyLine
        from retouch_console.backend.runtime.leftovers import release_dead
        from retouch_console.backend.runtime.worker import run_worker

        release_dead()  # what a console killed with its whole process group left behind
        ctx = mp.get_context("spawn")
        self._board = StateBoard(self._n_joints, self._n_links, create=True)
        if self._camera_names:
            self._frames = FrameBoard(self._camera_names, self._camera_shape, create=True)
        self._commands = ctx.Queue()
        self._estop = EmergencyLine(ctx)
        parent_end, child_end = ctx.Pipe(duplex=False)
        self._process = ctx.Process(
            target=run_worker,
            args=(
                self.options,
                self._board.name,
                self._commands,
                child_end,
                None if self._frames is None else self._frames.name,
                self._estop,
            ),
            name="retouch-runtime",
            # Not a daemon: it starts the recorder process. It exits by itself if we vanish.
            daemon=False,
        )
        try:
            with _children_ignore_stop_signals():
                self._process.start()
            child_end.close()
            message = self._await_ready(parent_end, timeout)
            self._write_ledger()
        except BaseException:  # Ctrl-C while starting: stop what runs, release what was made
            self.stop(timeout=5.0)
            raise
        finally:
            parent_end.close()
        if message != "ok":
            self._shutdown(timeout=2.0)
            raise RetouchError(str(message))

    @property
    def ledger_path(self):
        """The file naming the processes and shared blocks this runtime owns (None unless running)."""
        return self._ledger

    def _write_ledger(self) -> None:
        """Name what this runtime owns, for the next start's clean-up should we be killed."""
        from retouch_console.backend.runtime.leftovers import Ledger, start_time, write_ledger

        # The queue's semaphores: multiprocessing names them, only its private locks know how.
        locks = (getattr(self._commands, attr, None) for attr in ("_rlock", "_wlock", "_sem"))
        semaphores = [lock._semlock.name for lock in locks if lock is not None]
        blocks, pids = [self._board.name], [self._process.pid]
        if self._frames is not None:
            blocks.append(self._frames.name)
        if self._resources is not None:
            blocks += list(self._resources.blocks)
            semaphores += list(self._resources.semaphores)
            pids += list(self._resources.pids)
        ledger = Ledger(
            os.getpid(), start_time(os.getpid()) or "", tuple(blocks), tuple(semaphores), tuple(pids)
        )
        self._ledger = write_ledger(ledger)

    def _await_ready(self, connection, timeout: float) -> str:
        """The loop's first words: its resources, then "ok" or why it could not start."""
        deadline = time.monotonic() + timeout
        while connection.poll(max(0.0, deadline - time.monotonic())):
            try:
                message = connection.recv()
            except EOFError:
                return "the runtime's process ended while starting (see its output above)"
            if isinstance(message, str):
                return message
            self._resources = message if self._resources is None else _merged(self._resources, message)
        return f"runtime did not start within {timeout:g} s"

    @property
    def running(self) -> bool:
        """True while the loop's process is alive."""
        return self._process is not None and self._process.is_alive()

    @property
    def pid(self) -> int | None:
        """The loop process's id while it runs (to measure its CPU time), else None."""
        return self._process.pid if self.running else None

    def send(self, command: Command, *, wait: bool = True, timeout: float = 2.0) -> Reply | None:
        """Queue a command for the loop (applied between two ticks).

        wait: block until the loop answers (at most ``timeout`` s) and raise
        :class:`RefusedError` with its reason if it refused; else return None at once (for
        frequent commands such as hand targets; a refusal is then the state's ``REFUSED``
        event). The reply's ``events`` are what the command made happen.
        """
        if self._commands is None or not self.running:
            raise RefusedError("the runtime is not running")
        from retouch_console.backend.runtime.commands import Envelope, SelectPolicy, SelectRecording

        if isinstance(command, SelectRecording):
            return self._select(command.name, timeout)
        if isinstance(command, SelectPolicy):
            return self._select_policy(command.name, timeout)
        ident = next(self._ids)
        self._commands.put(Envelope(ident, command, reply=wait))
        if not wait:
            return None
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for reply in self.state().replies:
                if reply.id == ident:
                    if not reply.ok:
                        raise RefusedError(reply.message)
                    return reply
            if not self.running:
                break
            time.sleep(0.001)
        raise RefusedError(f"the runtime did not answer {type(command).__name__} within {timeout:g} s")

    def emergency_stop(self, reason: str = "emergency stop") -> bool:
        """Safe stop at the loop's next tick, from any thread, whatever else is under way.

        The e-stop's own line (:mod:`.estop`): no queue, no lock, no reply to wait for; the
        state shows the safe stop once the loop took it. False when no loop runs to take it.
        """
        line = self._estop
        if line is None:
            return False
        line.press(reason)
        return self.running

    def _select_policy(self, name: str, timeout: float) -> Reply:
        """Read a policy folder here (the loop opens no files) and hand its parts over."""
        from retouch_console.backend.learn.policy_folder import read_parts
        from retouch_console.backend.runtime.commands import UsePolicy
        from retouch_console.backend.store import RecordingStore
        from retouch_console.backend.store.paths import check_name

        check_name(name)
        folder = RecordingStore(self.options.data_root, recover=False).root / "policies" / name
        spec, weights = read_parts(folder, load_robot(self.options.robot))
        return self.send(UsePolicy(name, spec, weights), timeout=max(timeout, 5.0))

    def _select(self, name: str, timeout: float) -> Reply:
        """Load a recording here (the loop opens no files) and hand it over (:meth:`use_recording`)."""
        from retouch_console.backend.store import RecordingStore

        store = RecordingStore(self.options.data_root, recover=False)
        return self.use_recording(store.load(name, self._joint_names), name, timeout=timeout)

    def use_recording(self, recording: Recording, name: str, *, timeout: float = 2.0) -> Reply:
        """Hand a recording loaded in this process (the console's, which shows it) to the loop
        as recording ``name``: Play and ReTouch replay it. Its track is made and checked here
        (``plants.recorded.track_of``: one shape, finite rows), so a bad one is refused with its
        one line before the loop sees anything; the loop maps the rows from shared memory and
        replays them where they are. Raises :class:`RetouchError` when it is refused.
        """
        from retouch_console.backend.plants.recorded import track_of
        from retouch_console.backend.runtime.commands import UseTrack
        from retouch_console.backend.runtime.tracks import share_track

        joints = tuple(getattr(recording, "joint_names", self._joint_names))
        if joints != self._joint_names:
            raise RecordingError(
                f"recording '{name}' was recorded for joints {list(joints)}, not {list(self._joint_names)}"
            )
        track = track_of(recording, name)
        if not self.running:  # the track is checked first: a bad one is told as what it is
            raise RefusedError("the runtime is not running")
        block, spec = share_track(track, name)
        try:
            return self.send(UseTrack(spec), timeout=max(timeout, 5.0))
        finally:
            # The loop has mapped the block (or refused it); the name can go now.
            block.close()
            block.unlink()

    def camera_names(self) -> tuple[str, ...]:
        """The cameras this runtime draws, in order (empty when it runs none, or they failed)."""
        if self._frames is None or not self.running or self._frames.failed:
            return ()
        return self._camera_names

    def latest_camera_frame(self, name: str) -> tuple[float, np.ndarray] | None:
        """Camera ``name``'s latest frame: (time [s] on the loop's clock, as ``state().time``,
        (H, W, 3) uint8 RGB, a copy); None before its first frame, or for a camera not running.
        Never makes the loop or the cameras wait."""
        if name not in self.camera_names():
            return None
        return self._frames.read(name)

    def state(self) -> StateSnapshot:
        """The latest published state (a consistent copy; never makes the loop wait)."""
        if self._board is None:
            raise RefusedError("the runtime was not started")
        arrays, text = self._board.read_raw()
        return snapshot(arrays, text, self.running)

    def stop(self, timeout: float = 10.0) -> None:
        """End the loop: the running mode ends as with ``Stop`` (a take is saved), torque off, exit."""
        if self.running and self._commands is not None:
            self._commands.put(None)  # the loop's sentinel: finish and exit
        self._shutdown(timeout)

    def _shutdown(self, timeout: float) -> None:
        try:
            if self._process is not None and self._process.pid is not None:  # it was started
                self._process.join(timeout)
                if self._process.is_alive():
                    self._process.terminate()
                    self._process.join(2.0)
                if self._process.is_alive():
                    self._process.kill()
                    self._process.join(2.0)
            self._process = None
        finally:
            if self._resources is not None:
                release_leftovers(self._resources)
                self._resources = None
            if self._commands is not None:
                self._commands.close()
                self._commands.join_thread()
                self._commands = None
            if self._board is not None:
                self._board.close()
                self._board.unlink()
                self._board = None
            if self._frames is not None:
                self._frames.close()
                self._frames.unlink()
                self._frames = None
            from retouch_console.backend.runtime.leftovers import forget

            forget(self._ledger)
            self._ledger = None

    def __enter__(self) -> Runtime:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()
