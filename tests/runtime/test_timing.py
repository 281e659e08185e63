"""The loop clock's bookkeeping: period errors, misses, percentiles (no timing assertions)."""

import time

import numpy as np

from retouch_console.backend.runtime.timing import LoopClock, percentile_from_histogram


def test_histogram_percentiles():
    histogram = np.zeros(100, dtype=np.int64)
    histogram[10] = 98
    histogram[50] = 2
    assert percentile_from_histogram(histogram, 50) == 10.5e-6
    assert percentile_from_histogram(histogram, 99) == 50.5e-6
    assert percentile_from_histogram(np.zeros(5, dtype=np.int64), 99) == 0.0


def test_unpaced_clock_counts_ticks_and_never_misses():
    clock = LoopClock(0.002, paced=False)
    for _ in range(20):
        clock.wait()
        clock.done()
    assert clock.ticks == 20 and clock.misses == 0 and clock.measured == 19
    assert int(clock.histogram.sum()) == 19
    p50, p99, largest = clock.window_percentiles()
    assert 0 <= p50 <= p99 <= largest


class StepClock:
    """Stands in for the clock module's ``time``: time passes only by ``sleep``, ``work`` and a
    microsecond per reading (so a spin-wait ends), whatever else the machine is doing."""

    def __init__(self) -> None:
        self.now, self.cpu_ns = 100.0, 0

    def perf_counter(self) -> float:
        self.now += 1e-6
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += max(seconds, 0.0)

    def thread_time_ns(self) -> int:
        return self.cpu_ns

    def work(self, seconds: float) -> None:
        self.now += seconds
        self.cpu_ns += int(seconds * 1e9)


def test_paced_clock_counts_a_tick_that_overruns_as_a_miss_and_drops_the_backlog(monkeypatch):
    from retouch_console.backend.runtime import timing

    steps = StepClock()  # a real clock would count a preempted first tick as a miss too
    monkeypatch.setattr(timing, "time", steps)
    clock = LoopClock(0.001, paced=True)
    clock.wait()
    assert not clock.done()
    clock.wait()
    steps.work(0.0035)  # work for 3.5 periods
    assert clock.done()
    end = steps.now
    assert clock.misses == 1 and clock.consecutive_misses == 1
    # Resynchronised: the next deadline is at most one period behind, not three.
    assert clock._deadline > end - clock.period


def test_the_clock_counts_each_ticks_thread_cpu_apart_from_its_wall_time():
    clock = LoopClock(0.002, paced=False)
    for _ in range(3):
        clock.wait()
        time.sleep(0.02)  # wall time passes, the thread's CPU time hardly does
        clock.done()
    assert int(clock.cpu_histogram.sum()) == 3 == int(clock.compute_histogram.sum())
    wall_p50, wall_p99 = clock.compute_percentiles()
    cpu_p50, cpu_p99, cpu_max = clock.cpu_percentiles()
    assert 0.02 <= wall_p50 <= wall_p99
    assert 0 < cpu_p50 <= cpu_p99 and cpu_max < 0.02


def test_a_paced_clock_notes_how_late_each_sleep_woke():
    clock = LoopClock(0.05, paced=True)
    for _ in range(3):  # empty ticks: every wait after the first sleeps most of a period
        clock.wait()
        clock.done()
    assert int(clock.wake_histogram.sum()) >= 1
    p50, p99 = clock.wake_percentiles()
    assert 0 < p50 <= p99


def test_before_runs_once_per_tick_outside_the_ticks_measurement(monkeypatch):
    from retouch_console.backend.runtime import timing

    steps = StepClock()
    monkeypatch.setattr(timing, "time", steps)
    calls = []

    def before() -> None:  # the loop's commands: 0.3 ms of work between two ticks
        calls.append(steps.now)
        steps.work(0.0003)

    for paced in (True, False):
        calls.clear()
        clock = LoopClock(0.002, paced=paced)
        for _ in range(3):
            clock.wait(before=before)
            steps.work(0.0001)  # the tick's own work
            clock.done()
            assert clock.last_cpu_ns == 100_000  # the tick's, not the work before it
        assert len(calls) == 3 and clock.misses == 0
