"""``retouch-console bench soak --minutes N``: the console for N minutes, with a browser attached.

A paced console on the simulation and a headless Chromium on its page; a script cycles Select,
Play, ReTouch (the editor's handle dragged in a small circle), Save, through the console's
action methods (what the page's buttons call). The script acts as an operator does: on what the
console shows (``app.state``, what its page is sent), never before: a button only once the mode
before it has ended, the drag once ReTouch runs (after its ease-in), Save once the drag has let
go; a safe stop is waited out and reset. It prints the console's resident memory growth after a
warm-up cycle (this process and the loop's), the shared-memory blocks and semaphores left once
the console closed (what its ledger named and is still in /dev/shm), the errors: every message
the console told as an error or a safe stop, from the first cycle on (each printed with what
the loop and the script did just before), and the loop's period error p99 against an empty
paced loop's on the same machine. Last line:

    soak: M min, cycles N, RSS +X %, shared-memory leaks L, errors E, loop p99 P ms (baseline B ms)

Goal: RSS growth <= 5 % after warm-up, L = 0, E = 0.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import json
import os
import signal
import tempfile
import threading
import time
from pathlib import Path

from retouch_console.backend.runtime.commands import Mode
from retouch_console.errors import RetouchError

#: Seconds of ReTouch editing (after its ease-in) before Save, in each cycle.
RETOUCH_SECONDS = 3.0
#: Message levels the soak counts as errors: refusals and failures, and safe stops.
COUNTED = ("error", "stop")


def rss_bytes(pid: int | None) -> int:
    """Resident memory of process ``pid`` [B] (0 once it is gone)."""
    if pid is None:
        return 0
    try:
        with open(f"/proc/{pid}/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def _in_shm(name: str) -> bool:
    stem = name.lstrip("/")
    return Path("/dev/shm", f"sem.{stem}" if name.startswith("/") else stem).exists()


def _until(app, done, timeout: float, what: str):
    """Poll what the console shows (``app.state``) every 20 ms until ``done(state)``; the state.

    Raises RetouchError naming ``what`` after ``timeout`` [s] (a hang guard)."""
    deadline = time.monotonic() + timeout
    while True:
        state = app.state
        if done(state):
            return state
        if time.monotonic() > deadline:
            raise RetouchError(f"the console did not {what} within {timeout:g} s (mode {state.mode})")
        time.sleep(0.02)


def _ready(app, timeout: float = 120.0) -> None:
    """Until the console shows idle with safety ok, as an operator waits before the next button;
    a safe stop (counted when the console told it) is waited out until torque off, then reset."""
    deadline = time.monotonic() + timeout
    while True:
        state = _until(app, lambda s: s.mode == Mode.IDLE, timeout, "be idle")
        if state.safety.state == "ok":
            return
        _until(app, lambda s: s.safety.state != "stopping", max(1.0, deadline - time.monotonic()), "stop")
        if app.state.safety.state == "off":
            app.reset_safety()
            _until(app, lambda s: s.safety.state == "ok", 30.0, "reset safety")
        if time.monotonic() > deadline:
            raise RetouchError(f"the console was not ready within {timeout:g} s")


def _cycle(app, operator, name: str, speed: float) -> None:
    """Select the original, Play it, ReTouch it while dragging the editor, Save; each step once
    the console shows the one before has ended (a refusal shows as an error event)."""
    _ready(app)
    app.select(name)
    app.set_speed(speed)
    if app.play().ok:
        _until(app, lambda s: s.mode != Mode.PLAY, 120, "end Play")
    _ready(app)
    if not app.retouch().ok:
        return
    state = _until(app, lambda s: s.mode != Mode.RETOUCH or s.phase == "run", 60, "run ReTouch")
    if state.mode == Mode.RETOUCH:
        operator.drag()
        time.sleep(RETOUCH_SECONDS)  # the operator edits
        operator.let_go()
        if app.state.mode == Mode.RETOUCH:  # else it ended by itself, and the console said why
            app.save()  # returns once the take is saved
    _until(app, lambda s: s.mode == Mode.IDLE, 60, "return to idle")


class Trace(threading.Thread):
    """What happened lately, to say what each error was: the loop's mode, phase, safety and
    message as they changed (sampled every ``period`` [s]) and the driver's own steps."""

    def __init__(self, app, period: float = 0.005, keep: int = 40) -> None:
        super().__init__(daemon=True)
        self.app, self.period = app, period
        self.items: collections.deque[tuple[float, str]] = collections.deque(maxlen=keep)
        self.stop_event = threading.Event()
        self.t0 = time.monotonic()

    def note(self, what: str) -> None:
        self.items.append((time.monotonic() - self.t0, what))

    def run(self) -> None:
        last = None
        while not self.stop_event.wait(self.period):
            try:
                s = self.app.runtime.state()
            except RetouchError:  # the console has closed
                return
            now = (s.mode, s.phase, s.safety.state, s.message, s.last_saved)
            if now != last:
                self.note(f"loop: {s.mode} {s.phase!r} safety {s.safety.state} msg {s.message!r}")
                last = now

    def dump(self) -> str:
        return "\n".join(f"  {t:9.3f} {what}" for t, what in list(self.items))


def _rss(session) -> int:
    """This process's and the loop's resident memory [B]."""
    return rss_bytes(session.runtime.pid) + rss_bytes(os.getpid())


def run(argv: list[str]) -> int:
    """The soak (see the module's docs). SIGTERM ends it as Ctrl-C does: everything it started
    is ended first (killed without that, it left the console's queue semaphores and state block
    in /dev/shm)."""
    if threading.current_thread() is not threading.main_thread():
        return _run(argv)
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        return _run(argv)
    finally:
        signal.signal(signal.SIGTERM, previous)


def _terminated(signum: int, frame) -> None:
    raise SystemExit(128 + signum)  # unwinds like Ctrl-C: every clean-up on the way runs


def _run(argv: list[str]) -> int:
    from retouch_console.backend.runtime.leftovers import ledger_dir
    from retouch_console.robot import load_robot
    from retouch_console.tools.bench_runtime import machine_baseline
    from retouch_console.tools.browser import PAGE_TIMEOUT_S, headless_browser, open_page
    from retouch_console.tools.console_driver import CircleOperator, ensure_recording, free_port
    from retouch_console.ui.session import ConsoleSession, ensure_demo

    parser = argparse.ArgumentParser(prog="retouch-console bench soak")
    parser.add_argument("--minutes", type=float, default=10.0, help="how long to cycle [min]")
    parser.add_argument("--speed", type=float, default=1.0, help="speed factor of Play and ReTouch")
    parser.add_argument("--baseline-seconds", type=float, default=5.0, help="empty paced loop first [s]")
    parser.add_argument("--data-dir", default=None, help="store to use (default: a temporary one)")
    parser.add_argument(
        "--page-timeout",
        type=float,
        default=PAGE_TIMEOUT_S,
        help="how long the browser's page may take to open [s]",
    )
    args = parser.parse_args(argv)
    if not args.minutes > 0:
        raise RetouchError("--minutes must be > 0")
    if not args.page_timeout > 0:
        raise RetouchError("--page-timeout must be > 0")
    config = load_robot()
    rate = 1.0 / config.control.period
    baseline = machine_baseline(rate, args.baseline_seconds) if args.baseline_seconds > 0 else None
    data_dir = args.data_dir or tempfile.mkdtemp(prefix="retouch-soak-")
    port = free_port()
    cycles = 0
    # Whatever ends the run (the page not opening, an error mid-cycle, Ctrl-C), everything it
    # started ends with it, in reverse order: the trace, the browser (every Chromium process),
    # the scripted operator, then the console with its loop, recorder, shared memory and
    # semaphores.
    with contextlib.ExitStack() as started:
        # The demonstration (recorded on a first run) once the page is open, not before.
        session = started.enter_context(ConsoleSession("127.0.0.1", port, data_dir, paced=True, demo=False))
        app = session.app
        ledger = json.loads(Path(session.runtime.ledger_path).read_text())
        operator = CircleOperator(app, dragging=False)
        operator.start()
        started.callback(_end_thread, operator)
        browser = started.enter_context(headless_browser())
        try:  # before anything else: a page that cannot open fails the run at once
            open_page(browser, f"http://127.0.0.1:{port}/?fixedDpr=0.5", timeout_s=args.page_timeout)
        except RetouchError as exc:
            longer = 2 * max(args.page_timeout, PAGE_TIMEOUT_S)
            raise RetouchError(
                f"{exc}; the machine may be too busy: try again when it is quieter, or give the page"
                f" longer with --page-timeout {longer:g}"
            ) from None
        ensure_demo(session.store, config)
        name = ensure_recording(app, seconds=6.0)
        trace = Trace(app)
        trace.start()
        started.callback(_end_thread, trace)
        for action in ("select", "set_speed", "play", "retouch", "save", "reset_safety"):
            setattr(app, action, _traced(getattr(app, action), action, trace))
        app.events.add = _counting(app.events.add, counts := {"error": 0}, trace)
        _cycle(app, operator, name, args.speed)  # warm-up: caches, the page's first draws
        cycles += 1
        rss0 = _rss(session)
        deadline = time.monotonic() + 60.0 * args.minutes
        while time.monotonic() < deadline:
            _cycle(app, operator, name, args.speed)
            cycles += 1
            print(f"cycle {cycles}: RSS {_rss(session) / 1e6:.0f} MB", flush=True)
        rss1 = _rss(session)
        errors = counts["error"]
        stats = app.runtime.state().stats
    leaks = sum(_in_shm(n) for n in ledger["blocks"] + ledger["semaphores"])
    leaks += len(list(ledger_dir().glob(f"{ledger['owner']}-*.json")))
    growth = 100.0 * (rss1 - rss0) / rss0 if rss0 else float("nan")
    base = f"{1e3 * baseline.error_p99:.3f} ms" if baseline is not None else "not measured"
    print(f"reproduce: retouch-console bench soak --minutes {args.minutes:g} --speed {args.speed:g}")
    print(
        f"soak: {args.minutes:g} min, cycles {cycles}, RSS {growth:+.1f} %, shared-memory leaks {leaks}, "
        f"errors {errors}, loop p99 {stats.total_p99_ms:.3f} ms (baseline {base})"
    )
    return 0 if leaks == 0 and errors == 0 else 1


def _end_thread(thread: threading.Thread, timeout: float = 5.0) -> None:
    """Stop one of the soak's threads (its ``stop_event``) and wait for it [s]."""
    thread.stop_event.set()
    thread.join(timeout)


def _traced(action, name: str, trace: Trace):
    """The console's action ``action``, noting in ``trace`` when the script pressed it and what it gave."""

    def traced(*args, **kwargs):
        trace.note(f"driver: {name}{args!r}")
        outcome = action(*args, **kwargs)
        trace.note(f"driver: {name} -> {outcome}")
        return outcome

    return traced


def _counting(add, counts: dict[str, int], trace: Trace):
    """The console's ``events.add``, counting every error and safe stop it tells (:data:`COUNTED`)."""

    def counted(level: str, message: str) -> None:
        trace.note(f"console {level}: {message}")
        if level in COUNTED:
            counts["error"] += 1
            print(f"error ({level}): {message}\n{trace.dump()}", flush=True)
        add(level, message)

    return counted
