"""What a period owes after its apply, done in a thread of its own while the loop sleeps.

The loop's tick is the control path: read every unit, run the law, check, apply. What follows
the apply in the same period does not change what is applied: the tick's results (the
controllers' whole results, made from the rows the control path left: ``Engine.finish_tick``),
the units' values and the take's row (a copy into the recorder's ring), the state's publish (a
copy onto the console's board) and, for simulated arms, the world's own step and the encoders'
sample at its end. A real arm moves between two bus transactions while the controller
waits for the next period; a simulated one moved inside the loop's tick, so the loop paid for
the physics of every unit (three MuJoCo arms: about 150 µs of a 2 ms period, more than all of
the control law). With an :class:`AfterTickThread` the tick ends at the apply and hands the
rest over; the thread runs the loop's ``jobs`` (the results and the row, the publish: they see
the tick's state, before the world moves), then for every simulated arm the clamp of its
command, the hooks (the virtual hands), the physics substeps, the kinematics and the next
reading's sample. The loop waits for it before the next thing that reads
an arm or the engine (its commands, then the next tick). Every operation runs in the order of
a tick that did it all itself: the results are the same to the bit
(``tests/runtime/test_after_tick.py``); only the loop's own thread is free sooner.

The thread is made by the loop after it asked for its real-time priority, so it inherits that
priority: the physics is never starved by what the loop itself outranks. MuJoCo releases
Python's interpreter lock while it steps, and the loop sleeps while the jobs hold it.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable

import numpy as np

from retouch_console.backend.plants.sim_arm import SimArm
from retouch_console.backend.runtime.timing import HISTOGRAM_BINS, percentile_from_histogram


class AfterTickThread:
    """Runs ``jobs`` then steps ``arms``' applied periods in a daemon thread: :meth:`start` after
    the tick, :meth:`settle` before anything reads them (the arms' own readers call it too)."""

    def __init__(self, arms: Iterable[SimArm], jobs: Iterable[Callable[[], None]] = ()) -> None:
        self.arms = tuple(arms)
        self.jobs = tuple(jobs)
        self.busy = False
        self.steps = 0
        #: the thread's CPU time per period (jobs and steps), 1 µs bins (as the loop's tick CPU)
        self.cpu_histogram = np.zeros(HISTOGRAM_BINS, dtype=np.int64)
        self.max_cpu = 0.0
        self._go = threading.Lock()
        self._go.acquire()
        self._done = threading.Lock()
        self._closing = False
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="after-tick", daemon=True)
        self._thread.start()
        self._ident = self._thread.ident
        for arm in self.arms:
            arm.step_with(self)

    def in_own_thread(self) -> bool:
        return threading.get_ident() == self._ident

    def start(self) -> None:
        """Hand the period's jobs and applied steps to the thread (without jobs, nothing to do
        if no arm has a step)."""
        if self.busy or self._closing or not (self.jobs or any(arm.pending for arm in self.arms)):
            return
        self._done.acquire()  # held by the step until it ends
        self.busy = True
        self._go.release()

    def settle(self) -> None:
        """Wait for the step handed over (if any); re-raise what it raised."""
        if not self.busy:
            return
        self._done.acquire()
        self._done.release()
        self.busy = False
        error, self._error = self._error, None
        if error is not None:
            raise error

    def cpu_percentiles(self) -> tuple[float, float, float]:
        """(p50, p99, max) of the thread's CPU time per period (jobs and steps) [s] since it started."""
        return (
            percentile_from_histogram(self.cpu_histogram, 50),
            percentile_from_histogram(self.cpu_histogram, 99),
            self.max_cpu,
        )

    def close(self) -> None:
        """Finish the step under way, end the thread; the arms step inside ``apply`` again."""
        try:
            self.settle()
        finally:
            self._closing = True
            self._go.release()
            self._thread.join(timeout=5.0)
            for arm in self.arms:
                arm.step_with(None)

    def _run(self) -> None:
        while True:
            self._go.acquire()
            if self._closing:
                return
            start = time.thread_time_ns()
            try:
                for job in self.jobs:
                    job()
            except BaseException as exc:  # handed to the loop at its settle; the world still steps
                self._error = exc
            try:
                for arm in self.arms:
                    if arm.pending:
                        arm.step_pending()
            except BaseException as exc:
                self._error = self._error or exc
            cpu_ns = time.thread_time_ns() - start
            self.cpu_histogram[min(cpu_ns // 1000, HISTOGRAM_BINS - 1)] += 1
            self.max_cpu = max(self.max_cpu, cpu_ns * 1e-9)
            self.steps += 1
            self._done.release()


def after_tick_thread(rig, jobs: Iterable[Callable[[], None]] = ()) -> AfterTickThread | None:
    """An :class:`AfterTickThread` for ``jobs`` and the rig's simulated arms (None when there is
    neither: every arm is real and nothing else is handed over)."""
    arms = [arm for arm in rig.arms.values() if isinstance(arm, SimArm)]
    jobs = tuple(jobs)
    return AfterTickThread(arms, jobs) if arms or jobs else None
