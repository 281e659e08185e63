"""``retouch-console bench soak --minutes N``: the console for N minutes, with a browser attached.

A paced console on the simulation and a headless Chromium on its page; a script cycles Play,
ReTouch (the editor's handle dragged in a small circle), Save, and selecting the original again,
through the console's action methods (what the page's buttons call). It prints the console's
resident memory growth after a warm-up cycle (this process and the loop's), the shared-memory
blocks and semaphores left once the console closed (what its ledger named and is still in
/dev/shm), the errors the console reported (but the scripted drag's refusals as a mode ends),
and the loop's period error p99 against an empty
paced loop's on the same machine. Last line:

    soak: M min, cycles N, RSS +X %, shared-memory leaks L, errors E, loop p99 P ms (baseline B ms)

Goal: RSS growth <= 5 % after warm-up, L = 0, E = 0.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from retouch_console.backend.runtime.commands import Mode
from retouch_console.errors import RetouchError

#: Seconds of ReTouch before Save, in each cycle.
RETOUCH_SECONDS = 3.0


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


def _wait_mode(app, done, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if done(app.runtime.state().mode):
            return
        time.sleep(0.05)
    raise RetouchError(f"the console did not {what} within {timeout:g} s")


def _wait_mode_safety(app, timeout: float = 30.0) -> None:
    """Until a safe stop has finished (damping, then torque off: 'off')."""
    deadline = time.monotonic() + timeout
    while app.runtime.state().safety.state not in ("ok", "off") and time.monotonic() < deadline:
        time.sleep(0.05)


def _wait_idle(app, timeout: float) -> None:
    """Until the mode just started has run and ended (it shows in the state a tick after its reply)."""
    _wait_mode(app, lambda mode: mode != Mode.IDLE, 5.0, "start the mode")
    _wait_mode(app, lambda mode: mode == Mode.IDLE, timeout, "return to idle")


def _cycle(app, name: str, speed: float) -> None:
    """Select the original, Play, ReTouch, Save (a refusal shows as an error event); a safe
    stop (announced as an error) is reset so the next cycle runs."""
    idle = lambda mode: mode == Mode.IDLE  # noqa: E731
    if app.runtime.state().safety.state != "ok":
        _wait_mode_safety(app)
        app.reset_safety()
    _wait_mode(app, idle, 120, "be idle")
    app.select(name)
    app.set_speed(speed)
    if app.play().ok:
        _wait_idle(app, 120)
    _wait_mode(app, idle, 120, "be idle")
    if app.retouch().ok:
        time.sleep(RETOUCH_SECONDS)
        app.save()  # returns once the take is saved
        _wait_mode(app, lambda mode: mode == Mode.IDLE, 60, "return to idle")


def _rss(session) -> int:
    """This process's and the loop's resident memory [B]."""
    return rss_bytes(session.runtime.pid) + rss_bytes(os.getpid())


def run(argv: list[str]) -> int:
    from retouch_console.backend.runtime.leftovers import ledger_dir
    from retouch_console.robot import load_robot
    from retouch_console.tools.bench_runtime import machine_baseline
    from retouch_console.tools.browser import headless_browser, open_page
    from retouch_console.tools.console_driver import CircleOperator, ensure_recording, free_port
    from retouch_console.ui.session import ConsoleSession

    parser = argparse.ArgumentParser(prog="retouch-console bench soak")
    parser.add_argument("--minutes", type=float, default=10.0, help="how long to cycle [min]")
    parser.add_argument("--speed", type=float, default=1.0, help="speed factor of Play and ReTouch")
    parser.add_argument("--baseline-seconds", type=float, default=5.0, help="empty paced loop first [s]")
    parser.add_argument("--data-dir", default=None, help="store to use (default: a temporary one)")
    args = parser.parse_args(argv)
    if not args.minutes > 0:
        raise RetouchError("--minutes must be > 0")
    rate = 1.0 / load_robot().control.period
    baseline = machine_baseline(rate, args.baseline_seconds) if args.baseline_seconds > 0 else None
    data_dir = args.data_dir or tempfile.mkdtemp(prefix="retouch-soak-")
    port = free_port()
    cycles = 0
    with ConsoleSession("127.0.0.1", port, data_dir, paced=True) as session:
        app = session.app
        ledger = json.loads(Path(session.runtime.ledger_path).read_text())
        operator = CircleOperator(app)
        operator.start()
        name = ensure_recording(app, seconds=6.0)
        with headless_browser() as browser:
            open_page(browser, f"http://127.0.0.1:{port}/?fixedDpr=0.5")
            _cycle(app, name, args.speed)  # warm-up: caches, the page's first draws
            cycles += 1
            rss0 = _rss(session)
            app.events.add = _counting(app.events.add, counts := {"error": 0})
            deadline = time.monotonic() + 60.0 * args.minutes
            while time.monotonic() < deadline:
                _cycle(app, name, args.speed)
                cycles += 1
                print(f"cycle {cycles}: RSS {_rss(session) / 1e6:.0f} MB", flush=True)
            rss1 = _rss(session)
            errors = counts["error"]
            stats = app.runtime.state().stats
        operator.stop_event.set()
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


def _counting(add, counts: dict[str, int]):
    """The console's ``events.add``, counting the errors it reports."""

    def counted(level: str, message: str) -> None:
        # The scripted drag's own refusals (a drag sent as ReTouch ends) are the script's race.
        if level == "error" and not message.startswith("hand:"):
            counts["error"] += 1
            print(f"error: {message}", flush=True)
        add(level, message)

    return counted
