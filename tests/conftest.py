"""Checks every test and test module gets: nothing it started is left running afterwards.

A loop process, an emulator or a browser left behind by one test takes CPU from every later one,
and a later test then fails on a busy machine where it passes alone. After each test, the child
processes it started must have ended; after each module (its fixtures torn down), the processes
and Python threads started in it must have ended. Ending takes a moment (a loop process saves
its take first), so each check polls for a while before it fails.

What a fixture keeps running on purpose for later modules (one Chromium for the browser modules)
is registered in :data:`KEPT` while it runs, and the checks leave it out.
"""

from __future__ import annotations

import os
import signal
import threading

import pytest
from waiting import wait_until

#: How long [s] leftovers get to end before the check fails (a loaded machine is slow to reap).
GRACE_S = 20.0
#: Helpers the interpreter starts once and keeps for its life (not leftovers of a test).
LIFELONG = ("multiprocessing.resource_tracker", "multiprocessing.forkserver")


class Kept:
    """Process trees and threads kept running past the module that started them, for later
    ones. ``trees``: a kept process's id -> the command-line marks of the processes below it
    that are still checked (a browser's pages' renderers: a page left open is a leftover; its
    own helpers, started when it needs them, are not). ``threads``: thread idents. Whoever
    keeps them removes them when it ends them."""

    def __init__(self) -> None:
        self.trees: dict[int, tuple[str, ...]] = {}
        self.threads: set[int] = set()


KEPT = Kept()


@pytest.fixture(scope="session")
def kept() -> Kept:
    """The registry of what is kept running on purpose (see :class:`Kept`)."""
    return KEPT


def _children(pid: int) -> dict[int, str]:
    """Live descendants of ``pid``: pid -> command line (zombies, already dead, are left out)."""
    found: dict[int, str] = {}
    parents: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if fields[0] != "Z":
            parents.setdefault(int(fields[1]), []).append(int(entry))
    todo: list[tuple[int, tuple[str, ...] | None]] = [(pid, None)]  # (pid, its kept tree's marks)
    while todo:
        parent, inherited = todo.pop()
        for child in parents.get(parent, []):
            try:
                with open(f"/proc/{child}/cmdline", "rb") as f:
                    command = f.read().replace(b"\0", b" ").decode(errors="replace").strip()
            except OSError:
                continue
            marks = KEPT.trees.get(child, inherited)
            kept = child in KEPT.trees or (marks is not None and not any(m in command for m in marks))
            if not kept and not any(name in command for name in LIFELONG):
                found[child] = command
            todo.append((child, marks))
    return found


def _threads() -> dict[int, str]:
    return {
        t.ident: t.name
        for t in threading.enumerate()
        if t.is_alive() and t.ident is not None and t.ident not in KEPT.threads
    }


def _left(before: dict, now) -> dict:
    return {key: value for key, value in now().items() if key not in before}


def _check_processes(before: dict[int, str], where: str) -> None:
    if not os.path.isdir("/proc"):
        return

    def left() -> dict[int, str]:
        return _left(before, lambda: _children(os.getpid()))

    wait_until(
        lambda: not left(),
        GRACE_S,
        f"the processes started by {where} to end",
        interval=0.05,
        describe=lambda: "still running: " + "; ".join(f"{pid} {cmd[:120]}" for pid, cmd in left().items()),
    )


@pytest.fixture(autouse=True)
def _no_process_left_by_the_test(request):
    before = _children(os.getpid()) if os.path.isdir("/proc") else {}
    yield
    _check_processes(before, request.node.nodeid)


@pytest.fixture(scope="module", autouse=True)
def _nothing_left_by_the_module(request):
    processes = _children(os.getpid()) if os.path.isdir("/proc") else {}
    threads = _threads()
    yield
    where = f"the module {request.node.nodeid}"
    _check_processes(processes, where)
    wait_until(
        lambda: not _left(threads, _threads),
        GRACE_S,
        f"the threads started by {where} to end",
        interval=0.05,
        describe=lambda: f"still running: {sorted(_left(threads, _threads).values())}",
    )


class Blocked(Exception):
    """A call blocked (see :func:`never_blocks`)."""


@pytest.fixture
def never_blocks():
    """Interrupt a call that blocks, as opening a FIFO does; a correct refusal or listing is
    immediate, so this guard only ever fires on the bug (the interrupted call raises Blocked
    instead of waiting for ever)."""

    def interrupt(signum, frame):
        raise Blocked

    previous = signal.signal(signal.SIGALRM, interrupt)
    signal.setitimer(signal.ITIMER_REAL, 20.0)
    yield
    signal.setitimer(signal.ITIMER_REAL, 0.0)
    signal.signal(signal.SIGALRM, previous)
