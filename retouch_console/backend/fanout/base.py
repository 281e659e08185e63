"""A fan-out: independent calls run here or on workers, their results handed back by index.

Every trial of an evaluation is a simulation of its own, seeded by the trial, so where it runs
cannot change what it gives. A backend implements one method, :meth:`Fanout.completed`; the
rest (ordered results, streaming in order) is built on it here.
"""

from __future__ import annotations

import abc
from collections.abc import Callable, Iterator, Sequence
from typing import Any


class Fanout(abc.ABC):
    """Runs ``fn(*call)`` for every call of a list; ``workers`` is how many run at once."""

    workers: int = 1

    def put(self, value: Any) -> Any:
        """``value`` as an argument many calls share (a recording, a policy): sent to the workers
        once, not once per call. Here: ``value`` itself."""
        return value

    def warm_up(self, fn: Callable[[], Any]) -> None:  # noqa: B027  (nothing to warm here)
        """Run ``fn()`` once on every worker now, without waiting (imports, compiled kernels),
        so the first real call does not pay for them. Here: nothing (this process is warm)."""

    @abc.abstractmethod
    def completed(
        self, fn: Callable[..., Any], calls: Sequence[tuple], retry: bool = True
    ) -> Iterator[tuple[int, Any]]:
        """``(index, fn(*calls[index]))`` for every call, in the order they finish. An exception
        a call raised is raised here, with its own type. ``retry``: a call whose worker died may
        run again (a trial: it writes nothing); False for a call that writes (an edit saved
        before its worker died would be saved twice)."""

    def map(
        self,
        fn: Callable[..., Any],
        calls: Sequence[tuple],
        done: Callable[[int, Any], None] | None = None,
        retry: bool = True,
    ) -> list[Any]:
        """Every call's result, in the calls' order; ``done(index, result)`` as each finishes."""
        results: list[Any] = [None] * len(calls)
        for index, result in self.completed(fn, calls, retry):
            results[index] = result
            if done is not None:
                done(index, result)
        return results

    def in_order(
        self, fn: Callable[..., Any], calls: Sequence[tuple], retry: bool = True
    ) -> Iterator[tuple[int, Any]]:
        """``(index, result)`` in the calls' order, each as soon as it and every call before it
        have finished: what is printed as it comes reads the same however the work was spread."""
        waiting: dict[int, Any] = {}
        following = 0
        for index, result in self.completed(fn, calls, retry):
            waiting[index] = result
            while following in waiting:
                yield following, waiting.pop(following)
                following += 1

    def describe(self) -> str:
        """Where the calls run, in a few words (printed with a command's figures)."""
        return "serial (this process)"

    def close(self) -> None:  # noqa: B027  (most fan-outs start nothing to stop)
        """Stop what this fan-out started (nothing, here)."""

    def __enter__(self) -> Fanout:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
