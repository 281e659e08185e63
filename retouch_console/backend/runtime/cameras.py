"""Recording cameras beside the control loop: a thread that renders at the camera rate.

The loop's only part is to make a snapshot possible (the time [s] and the scene's ``qpos``); the
thread renders each camera from it (:class:`~retouch_console.backend.plants.sim_camera.
CameraRenderer`, its own MjData) and hands the images to a sink (the take's
:class:`~retouch_console.backend.store.camera_file.CameraFileWriter`). Rendering and
compression run here, never in the loop. A frame whose instant has passed while the previous
one was still being rendered is dropped and counted: a slow camera loses frames, never ticks.
While the loop stands still (its time does not advance) no frame is taken.
"""

from __future__ import annotations

import math
import threading
import time as _time
from collections.abc import Callable
from typing import Protocol

import numpy as np


class Renderer(Protocol):
    def render(self, qpos: np.ndarray) -> dict[str, np.ndarray]: ...

    def close(self) -> None: ...


def next_frame(now: float, due: float, period: float) -> tuple[bool, int, float]:
    """The camera schedule at wall time ``now`` [s] with the next frame due at ``due`` [s]:
    (take a frame now?, frames dropped since, when the next one is due). Frames are due every
    ``period`` [s]; those whose instant passed while the camera was busy are dropped, not
    taken late in a burst."""
    if now < due:
        return False, 0, due
    missed = int(math.floor((now - due) / period))
    return True, missed, due + (missed + 1) * period


class CameraRecorder:
    """Takes a frame of every camera each 1/``rate`` s of wall time, in its own thread.

    make_renderer: builds the renderer in the thread (an OpenGL context belongs to one thread);
    snapshot: () -> (time [s] on the recording's clock, qpos), what the loop last published;
    sink: (time, {camera: image}) -> None. ``frames`` and ``dropped`` count what was taken and
    what was not; ``error`` holds the one-line reason if the thread stopped by itself.
    clock and wait are the wall clock [s] and a wait of so many seconds that returns True when
    told to stop (tests pass a simulated clock); stop_event: what ends the loop (another
    process's event, when the recorder runs in a child).
    """

    def __init__(
        self,
        make_renderer: Callable[[], Renderer],
        snapshot: Callable[[], tuple[float, np.ndarray]],
        sink: Callable[[float, dict[str, np.ndarray]], None],
        rate: float,
        *,
        clock: Callable[[], float] = _time.monotonic,
        wait: Callable[[float], bool] | None = None,
        stop_event: threading.Event | None = None,
    ) -> None:
        if not rate > 0:
            raise ValueError(f"camera rate must be positive, not {rate}")
        self.make_renderer, self.snapshot, self.sink = make_renderer, snapshot, sink
        self.period = 1.0 / rate
        self.clock = clock
        self._stop = stop_event if stop_event is not None else threading.Event()
        self.wait = wait if wait is not None else self._stop.wait
        self.frames = 0
        self.dropped = 0
        self.error: str | None = None
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        self._thread = threading.Thread(target=self.run, name="cameras", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop after the frame in progress and wait for the thread."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def run(self) -> None:
        """The thread's body (also callable directly, with a simulated clock, in tests)."""
        try:
            renderer = self.make_renderer()
        except Exception as exc:
            self.error = f"cameras off: {exc}"
            return
        try:
            due = self.clock()
            last: float | None = None  # time of the last frame taken [s]
            while not self._stop.is_set():
                take, missed, due_next = next_frame(self.clock(), due, self.period)
                if not take:
                    if self.wait(due - self.clock()):
                        break
                    continue
                self.dropped += missed
                due = due_next
                t, qpos = self.snapshot()
                if last is not None and t <= last:
                    continue  # the loop has not moved on (paused): nothing new to see
                self.sink(t, renderer.render(qpos))
                self.frames += 1
                last = t
        except Exception as exc:  # a camera failing must not end the take
            self.error = f"cameras stopped: {type(exc).__name__}: {exc}"
        finally:
            renderer.close()
