"""Cameras in their own process, so rendering never takes the loop's interpreter.

Measured: a camera thread in the loop's process (rendering holds the interpreter lock) raised
the simulated follower's tick p99 from 77 µs to 5.4 ms, max 32 ms. Here the loop only
:meth:`CameraProcess.publish`-es its time and ``qpos`` into shared memory (a copy of a few
numbers, guarded by a sequence counter); the child process renders at the camera rate
(:class:`~retouch_console.backend.runtime.cameras.CameraRecorder`), compresses and writes the
frames to the take's camera file, and drops (counts) the frames it cannot take in time.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from pathlib import Path

import mujoco
import numpy as np

from retouch_console.robot.cameras import CameraSetup

#: How much lower the camera process's scheduling priority is than the loop's (``nice``).
CHILD_NICENESS = 10
# Slots of the shared snapshot: [sequence, time, qpos …]. The sequence is odd while written.
_SEQ, _TIME, _QPOS = 0, 1, 2


class CameraProcess:
    """Render ``setup``'s cameras of ``model`` (compiled with :func:`add_cameras`) into the new
    camera file ``path`` at ``setup.rate`` [Hz], in a child process.

    ``publish(time, qpos)`` from the loop (a few µs); ``stop()`` → (frames, dropped, error).
    ``frames_written`` counts the frames so far (for a console's live view or a test's wait).
    """

    def __init__(self, model: mujoco.MjModel, setup: CameraSetup, path: Path) -> None:
        context = mp.get_context("spawn")  # a fresh interpreter: no inherited OpenGL or threads
        self.setup = setup
        self.path = Path(path)
        self._shared = context.RawArray("d", _QPOS + model.nq)
        self._view = np.frombuffer(self._shared, dtype=np.float64)
        self._stop = context.Event()
        self._frames = context.RawValue("q", 0)
        self._dropped = context.RawValue("q", 0)
        self._errors = context.Queue()
        self._process = context.Process(
            target=_child,
            args=(
                model,
                setup,
                str(self.path),
                self._shared,
                self._stop,
                self._frames,
                self._dropped,
                self._errors,
            ),
            name="cameras",
            daemon=True,
        )
        self._started = False

    def start(self, time: float, qpos: np.ndarray) -> None:
        """Publish the first snapshot, then start the child."""
        self.publish(time, qpos)
        self._process.start()
        self._started = True

    def publish(self, time: float, qpos: np.ndarray) -> None:
        """The loop's part, once a tick: time [s] on the recording's clock and the scene's qpos."""
        view = self._view
        view[_SEQ] += 1.0
        view[_TIME] = time
        view[_QPOS:] = qpos
        view[_SEQ] += 1.0

    @property
    def frames_written(self) -> int:
        return int(self._frames.value)

    def stop(self, timeout: float = 30.0) -> tuple[int, int, str | None]:
        """Stop the child after its frame in progress; (frames, dropped, error or None)."""
        if not self._started:
            return 0, 0, None
        self._stop.set()
        self._process.join(timeout)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join()
            return self.frames_written, int(self._dropped.value), "cameras did not stop in time"
        error = None if self._errors.empty() else self._errors.get()
        if error is None and self._process.exitcode:
            error = f"camera process ended with status {self._process.exitcode}"
        return self.frames_written, int(self._dropped.value), error


def _read_snapshot(view: np.ndarray) -> tuple[float, np.ndarray]:
    """A consistent (time, qpos) from the shared snapshot (retried while the loop writes it)."""
    while True:
        before = view[_SEQ]
        if before % 2 == 0:
            time, qpos = float(view[_TIME]), view[_QPOS:].copy()
            if view[_SEQ] == before:
                return time, qpos
        os.sched_yield()


def _child(model, setup, path, shared, stop, frames, dropped, errors) -> None:  # pragma: no cover - a process
    from retouch_console.backend.plants.sim_camera import CameraRenderer
    from retouch_console.backend.runtime.cameras import CameraRecorder
    from retouch_console.backend.store.camera_file import CameraFileWriter

    # The loop comes first: the renderer runs at a lower priority and, when it is Mesa's
    # software rasterizer, on one thread (else it takes every core the loop needs).
    os.environ.setdefault("LP_NUM_THREADS", "1")
    try:
        os.nice(CHILD_NICENESS)
    except OSError:
        pass
    view = np.frombuffer(shared, dtype=np.float64)
    try:
        writer = CameraFileWriter(Path(path), setup.names, (setup.height, setup.width, 3), setup.rate)
    except Exception as exc:
        errors.put(f"cameras off: {exc}")
        return

    def sink(time: float, images: dict[str, np.ndarray]) -> None:
        writer.append(time, images)
        frames.value = writer.count
        dropped.value = recorder.dropped

    recorder = CameraRecorder(
        lambda: CameraRenderer(model, setup), lambda: _read_snapshot(view), sink, setup.rate, stop_event=stop
    )
    recorder.run()
    dropped.value = recorder.dropped
    writer.close(recorder.dropped)
    if recorder.error is not None:
        errors.put(recorder.error)
