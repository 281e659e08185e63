"""Cameras in their own process, so drawing never takes the loop's interpreter.

Measured: a camera thread in the loop's process (rendering holds the interpreter lock) raised
the simulated follower's tick p99 from 77 µs to 5.4 ms, max 32 ms. Here the loop only asks
for frames through :class:`~retouch_console.backend.runtime.cameras.CameraFeed` (a copy of a
few numbers into shared memory at each camera instant); the child process draws them
(:class:`~retouch_console.backend.runtime.cameras.FrameConsumer`), compresses and writes each
take's frames to its camera file, and keeps the latest frame of every camera on a
:class:`~retouch_console.backend.runtime.cameras.FrameBoard` for the console.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import threading
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from retouch_console.backend.runtime.cameras import CameraFeed, FrameRing, camera_file_prefix
from retouch_console.backend.store.paths import CAMERA_SUFFIX
from retouch_console.robot.cameras import CameraSetup

#: How much lower the camera process's scheduling priority is than the loop's (``nice``).
CHILD_NICENESS = 10
#: [s] between the camera process's looks whether the process that started it is still there
PARENT_CHECK_INTERVAL = 0.5


@dataclass(frozen=True)
class CameraPlan:
    """What the camera process draws: ``sim``, the simulated cameras (drawn from ``model``, the
    follower's scene compiled with them; None without), and ``devices``, USB cameras as
    (name, device) pairs; every image ``height`` × ``width`` px at ``rate`` [Hz]."""

    sim: CameraSetup
    devices: tuple[tuple[str, str], ...]
    model: object | None
    rate: float
    width: int
    height: int

    @property
    def names(self) -> tuple[str, ...]:
        return self.sim.names + tuple(n for n, _ in self.devices)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self.height, self.width, 3)

    @property
    def nq(self) -> int:
        return int(self.model.nq) if self.model is not None and self.sim.cameras else 0


@contextmanager
def egl_without_display():
    """MuJoCo picks its OpenGL when it is imported; without a display (and no MUJOCO_GL said)
    the child gets EGL, which renders offscreen on a GPU or Mesa's software rasterizer."""
    if os.environ.get("MUJOCO_GL") or os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"):
        yield
        return
    os.environ["MUJOCO_GL"] = "egl"
    try:
        yield
    finally:
        os.environ.pop("MUJOCO_GL", None)


class CameraProcess:
    """Draw ``plan``'s cameras in a child process; take files go into ``directory``.

    paced: the loop keeps real time (late frames drop) or not (it waits for the cameras).
    board_name: a :class:`FrameBoard` to keep the latest frames on (made by the console's
    process; None: none). :attr:`feed` is the loop's side; ``stop()`` ends the child.
    """

    def __init__(
        self, plan: CameraPlan, directory: Path, *, paced: bool, board_name: str | None = None
    ) -> None:
        context = mp.get_context("spawn")  # a fresh interpreter: no inherited OpenGL or threads
        self.plan = plan
        self.directory = Path(directory)
        self.prefix = camera_file_prefix()
        self._shared = context.RawArray("d", FrameRing.size(plan.nq))
        self.ring = FrameRing(self._shared, plan.nq)
        self._stop = context.Event()
        self._errors = context.Queue()
        self._process = context.Process(
            target=_child,
            args=(plan, str(self.directory), self.prefix, self._shared, board_name, self._stop, self._errors),
            name="retouch-cameras",
            daemon=True,
        )
        self.feed = CameraFeed(self.ring, plan.rate, paced, self.path_of, self.alive, self._errors)
        self._started = False

    def path_of(self, take: int) -> Path:
        """The camera file of take number ``take`` of this process."""
        return self.directory / f"{self.prefix}-{take}{CAMERA_SUFFIX}"

    def start(self) -> None:
        """Start the child with SIGINT and SIGTERM ignored: it ends when its owner stops it, after
        the take in progress has its frames (a signal to the whole group must not cut them)."""
        import signal
        import threading

        main = threading.current_thread() is threading.main_thread()
        previous = (
            {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)} if main else {}
        )
        try:
            with egl_without_display():
                self._process.start()
        finally:
            for signum, handler in previous.items():
                signal.signal(signum, handler)
        self._started = True

    @property
    def pid(self) -> int | None:
        return self._process.pid

    def alive(self) -> bool:
        return self._process.is_alive()

    @property
    def semaphores(self) -> tuple[str, ...]:
        """The named semaphores of its stop event and error queue (released after a hard death)."""
        return _semaphore_names(self._stop) + _semaphore_names(self._errors)

    def stop(self, timeout: float = 60.0) -> str | None:
        """Stop the child once it has drawn what was asked (take files finished); a one-line
        problem or None."""
        if not self._started:
            return None
        self._stop.set()
        self._process.join(timeout)
        problem = None
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(5.0)
            problem = "cameras did not stop in time"
        elif self._process.exitcode:
            problem = f"camera process ended with status {self._process.exitcode}"
        self._errors.close()
        self._errors.join_thread()
        return problem


def start_cameras(config, rig, sim: CameraSetup, devices, directory: Path, *, paced: bool, board_name=None):
    """Start the camera process for a rig built with ``sim``'s cameras in its follower's scene
    (``build_sim_rig(cameras=sim)``) and the USB ``devices``; its :class:`CameraProcess`."""
    setup = config.cameras
    model = rig.follower.model if sim.cameras else None
    plan = CameraPlan(sim, tuple(devices), model, setup.rate, setup.width, setup.height)
    process = CameraProcess(plan, directory, paced=paced, board_name=board_name)
    process.start()
    return process


def _semaphore_names(thing) -> tuple[str, ...]:
    """The names of the ``multiprocessing`` semaphores inside an Event or a Queue (their locks,
    conditions and counters, one level deep)."""
    names = []
    for part in [thing, *vars(thing).values()]:
        for sem in [part, *getattr(part, "__dict__", {}).values()]:
            name = getattr(getattr(sem, "_semlock", None), "name", None)
            if name and name not in names:
                names.append(name)
    return tuple(names)


def open_source(plan: CameraPlan):
    """The plan's :class:`~retouch_console.backend.runtime.cameras.Source` (in the drawing thread)."""
    from retouch_console.backend.runtime.cameras import Sources

    sources = []
    try:
        if plan.sim.cameras:
            from retouch_console.backend.plants.sim_camera import CameraRenderer

            sources.append(CameraRenderer(plan.model, plan.sim))
        if plan.devices:
            from retouch_console.backend.plants.usb_camera import CaptureSource

            sources.append(CaptureSource(plan.devices, plan.height, plan.width))
    except BaseException:
        for source in sources:
            source.close()
        raise
    return Sources(sources)


def _child(plan, directory, prefix, shared, board_name, stop, errors) -> None:  # pragma: no cover - a process
    from retouch_console.backend.runtime.cameras import FrameBoard, FrameConsumer
    from retouch_console.backend.store.camera_file import CameraFileWriter

    # The loop comes first: the renderer runs at a lower priority and, when it is Mesa's
    # software rasterizer, on one thread (else it takes every core the loop needs).
    os.environ.setdefault("LP_NUM_THREADS", "1")
    try:
        os.nice(CHILD_NICENESS)
    except OSError:
        pass
    ring = FrameRing(shared, plan.nq)
    board = None if board_name is None else FrameBoard(plan.names, plan.shape, name=board_name)
    folder = Path(directory)

    def path_of(take: int) -> Path:
        return folder / f"{prefix}-{take}{CAMERA_SUFFIX}"

    def open_file(path: Path, names: tuple[str, ...]):
        path.parent.mkdir(parents=True, exist_ok=True)
        return CameraFileWriter(path, names, plan.shape, plan.rate)

    consumer = FrameConsumer(
        ring, lambda: open_source(plan), open_file, path_of, plan.names, board, errors, stop
    )
    threading.Thread(target=_stop_when_orphaned, args=(os.getppid(), stop), daemon=True).start()
    try:
        consumer.run()
    finally:
        if board is not None:
            board.close()


def _stop_when_orphaned(parent: int, stop) -> None:  # pragma: no cover - in the camera process
    """Stop the camera process once the process that started it is gone (killed: it can no
    longer stop it). The take's file is finished with what was drawn and its lock let go, so
    the next store opening recovers the killed take with its frames instead of waiting."""
    while not stop.wait(PARENT_CHECK_INTERVAL):
        if os.getppid() != parent:
            stop.set()
            return


def empty_qpos() -> np.ndarray:
    """The scene's state when nothing is simulated (USB cameras only): none."""
    return np.zeros(0)
