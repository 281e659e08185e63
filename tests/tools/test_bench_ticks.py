"""The stage timer of ``bench runtime``: each stage's own time, so that the stages add up."""

from retouch_console.tools.bench_ticks import StageTimer


def test_a_stage_called_from_another_is_not_counted_twice():
    now = [0]
    timer = StageTimer(["outer", "inner", "loop"], clock=lambda: now[0])

    def inner() -> None:
        now[0] += 30

    def outer() -> None:
        now[0] += 10
        timed_inner()
        now[0] += 5

    timed_inner, timed_outer = timer.wrap("inner", inner), timer.wrap("outer", outer)
    timer.enter(2)
    now[0] += 1
    timed_outer()
    timed_inner()
    timer.leave()
    assert timer.acc == [15, 60, 1]
    timer.reset()
    assert timer.acc == [0, 0, 0]
