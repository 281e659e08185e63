"""The loop's clock: real-time pacing (or none), and the measurement of every tick.

Pacing: tick k is due at t0 + k·T. The loop sleeps until a little before the deadline, then
spins on the monotonic clock to the deadline itself (sleep alone wakes up tens of µs late). A
tick that ends after the next deadline is a miss; the next tick then starts at once, and a
loop more than one period behind drops the deadlines it cannot meet instead of bunching ticks.

Measured per tick: the period error |start_k − start_(k−1) − T| [s], the compute time
(start to end of the tick's work, wall clock) [s], the loop thread's own CPU time over the
same span [s] (``time.thread_time_ns``: what the tick costs, apart from the time other
processes took the CPU meanwhile) and misses. A window of recent ticks gives live
percentiles; histograms with 1 µs bins give the whole run's percentiles without storing it.
"""

from __future__ import annotations

import os
import time

import numpy as np

HISTOGRAM_BINS = 50_000  # 1 µs bins up to 50 ms; longer errors land in the last bin
WINDOW = 1000
# s spun before each deadline: the sleep wakes 15-40 µs late (p50-p99, FIFO, a loaded 2-vCPU VM;
# docs/runtime.md), so 150 µs keeps the period error at a few µs for half the CPU of 300 µs. A
# longer spin does not make the tick cheaper (measured: the same tick CPU after 50-300 µs).
SPIN = 0.00015


def try_realtime_priority(priority: int = 80) -> bool:
    """Ask for SCHED_FIFO (Linux); True if granted. Harmless to call when not allowed."""
    if not hasattr(os, "sched_setscheduler"):
        return False
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        return True
    except (PermissionError, OSError):
        return False


def percentile_from_histogram(histogram: np.ndarray, q: float) -> float:
    """The q-th percentile (0..100) [s] of values counted in 1 µs bins (bin centre)."""
    total = int(histogram.sum())
    if total == 0:
        return 0.0
    rank = int(np.ceil(q / 100.0 * total))
    index = int(np.searchsorted(np.cumsum(histogram), max(rank, 1)))
    return (index + 0.5) * 1e-6


class LoopClock:
    """Paces and measures a loop of period T [s]. paced=False runs as fast as possible.

    Use::

        clock.wait()        # returns at the tick's start (paced: at its deadline)
        ...work...
        clock.done()        # marks the end of the tick's work
    """

    def __init__(self, period: float, paced: bool, spin: float = SPIN) -> None:
        self.period = float(period)
        self.paced = paced
        self.spin = spin
        self.ticks = 0
        self.misses = 0
        self.consecutive_misses = 0
        self.max_error = 0.0
        self.max_compute = 0.0
        self._compute_sum = 0.0
        self.histogram = np.zeros(HISTOGRAM_BINS, dtype=np.int64)
        self.compute_histogram = np.zeros(HISTOGRAM_BINS, dtype=np.int64)
        self.cpu_histogram = np.zeros(HISTOGRAM_BINS, dtype=np.int64)
        self.max_cpu = 0.0
        # How late the sleep before each paced tick woke up, past the moment asked for [s].
        self.wake_histogram = np.zeros(HISTOGRAM_BINS, dtype=np.int64)
        self._cpu_start = 0
        #: the last tick's thread CPU time and wall time [ns] (what a caller may keep per tick)
        self.last_cpu_ns = 0
        self.last_compute_ns = 0
        self.window_error = np.zeros(WINDOW)
        self.window_compute = np.zeros(WINDOW)
        self._deadline = 0.0
        self._start = 0.0
        self._last_start: float | None = None

    def wait(self, idle=None, before=None) -> float:
        """Wait for the next tick (paced) and return its start time [s, monotonic].

        before: an optional callable run once before every tick, outside its measurement (the
        loop's commands): paced, first, in the slack the last tick left; unpaced, right before
        the tick. idle: an optional callable run once in the slack before sleeping
        (housekeeping) when more than 1 ms remains.
        """
        if before is not None:
            before()
        now = time.perf_counter()
        if self.ticks == 0 and self._last_start is None:
            self._deadline = now
        if self.paced:
            remaining = self._deadline - now
            if idle is not None and remaining > 0.001:
                idle()
                remaining = self._deadline - time.perf_counter()
            if remaining > self.spin:
                time.sleep(remaining - self.spin)
                late = time.perf_counter() - (self._deadline - self.spin)
                self.wake_histogram[min(max(int(late * 1e6), 0), HISTOGRAM_BINS - 1)] += 1
            while time.perf_counter() < self._deadline:
                pass
        start = time.perf_counter()
        if self._last_start is not None:
            error = abs(start - self._last_start - self.period)
            self.max_error = max(self.max_error, error)
            self.histogram[min(int(error * 1e6), HISTOGRAM_BINS - 1)] += 1
            self.window_error[self.ticks % WINDOW] = error
        self._last_start = self._start = start
        self._cpu_start = time.thread_time_ns()
        return start

    def done(self) -> bool:
        """End of the tick's work; returns True if it missed its deadline."""
        cpu_ns = time.thread_time_ns() - self._cpu_start
        end = time.perf_counter()
        compute = end - self._start
        self.last_cpu_ns, self.last_compute_ns = cpu_ns, int(compute * 1e9)
        self.window_compute[self.ticks % WINDOW] = compute
        self._compute_sum += compute
        if compute > self.max_compute:
            self.max_compute = compute
        self.compute_histogram[min(int(compute * 1e6), HISTOGRAM_BINS - 1)] += 1
        self.cpu_histogram[min(cpu_ns // 1000, HISTOGRAM_BINS - 1)] += 1
        if cpu_ns > self.max_cpu * 1e9:
            self.max_cpu = cpu_ns * 1e-9
        self.ticks += 1
        self._deadline += self.period
        missed = self.paced and end > self._deadline
        if missed:
            self.misses += 1
            self.consecutive_misses += 1
            if end > self._deadline + self.period:
                # Too far behind: drop the deadlines that cannot be met.
                skipped = int((end - self._deadline) / self.period)
                self._deadline += skipped * self.period
        else:
            self.consecutive_misses = 0
        return missed

    # ------------------------------------------------------------------ figures

    @property
    def measured(self) -> int:
        """Ticks with a period error (all but the first)."""
        return max(self.ticks - 1, 0)

    def window_percentiles(self) -> tuple[float, float, float]:
        """(p50, p99, max) period error [s] over the last ticks."""
        n = min(self.measured, WINDOW)
        if n == 0:
            return 0.0, 0.0, 0.0
        values = self.window_error[:n] if self.ticks <= WINDOW else self.window_error
        p50, p99 = np.percentile(values, [50, 99])
        return float(p50), float(p99), float(values.max())

    def total_percentiles(self) -> tuple[float, float, float]:
        """(p50, p99, max) period error [s] over the whole run."""
        return (
            percentile_from_histogram(self.histogram, 50),
            percentile_from_histogram(self.histogram, 99),
            self.max_error,
        )

    def compute_percentiles(self) -> tuple[float, float]:
        """(p50, p99) wall-clock time inside a tick [s] over the whole run."""
        return (
            percentile_from_histogram(self.compute_histogram, 50),
            percentile_from_histogram(self.compute_histogram, 99),
        )

    def wake_percentiles(self) -> tuple[float, float]:
        """(p50, p99) of how late the sleeps woke up [s] (a paced loop spins the rest: up to
        ``spin`` late costs nothing)."""
        return (
            percentile_from_histogram(self.wake_histogram, 50),
            percentile_from_histogram(self.wake_histogram, 99),
        )

    def cpu_percentiles(self) -> tuple[float, float, float]:
        """(p50, p99, max) of the loop thread's CPU time inside a tick [s] over the whole run."""
        return (
            percentile_from_histogram(self.cpu_histogram, 50),
            percentile_from_histogram(self.cpu_histogram, 99),
            self.max_cpu,
        )

    @property
    def compute_mean(self) -> float:
        """Mean compute time per tick [s]."""
        return self._compute_sum / self.ticks if self.ticks else 0.0
