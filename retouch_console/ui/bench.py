"""``retouch-console bench console``: the console streaming to a real browser while a motion runs.

Starts the console on the simulation (paced, real time), opens its page in headless Chromium,
runs ReTouch of a recording (all three arms move; a scripted operator circles the editor's
handle as a drag would) and measures, for ``--seconds``:

- scene updates per second (frames in which arm poses were sent to the page);
- latency from a backend state to the page: the page stamps (with the wall clock) the moment
  the state time it shows changes; the backend state's wall time is its loop time plus the
  loop's epoch (estimated as the smallest wall − loop time seen by the console);
- the loop's period error (p99 since the loop started) and missed deadlines, browser attached.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import tempfile
import threading
import time

import numpy as np

PROBE = """() => {
  window.__stateTimes = [];
  let last = null;
  const look = () => {
    const el = document.querySelector('[data-loop-time]');
    if (!el) return;
    const value = el.getAttribute('data-loop-time');
    if (value !== last) { last = value; window.__stateTimes.push([Date.now(), parseFloat(value)]); }
  };
  new MutationObserver(look).observe(document.body, {subtree: true, childList: true, attributes: true});
}"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    raise RuntimeError(f"timed out waiting for {what}")


class CircleOperator(threading.Thread):
    """Moves the console's handle in a small horizontal circle at 30 Hz (a scripted drag)."""

    def __init__(self, app, radius: float = 0.015, period: float = 3.0) -> None:
        super().__init__(daemon=True)
        self.app, self.radius, self.period = app, radius, period
        self.stop_event = threading.Event()

    def run(self) -> None:
        centre = None
        start = time.monotonic()
        while not self.stop_event.wait(1 / 30):
            if self.app.scene.handle_unit is None:
                centre = None
                continue
            if centre is None:
                centre, wxyz = self.app.scene.handle.position.copy(), self.app.scene.handle.wxyz.copy()
                start = time.monotonic()
            phase = 2 * math.pi * (time.monotonic() - start) / self.period
            offset = self.radius * np.array([math.cos(phase) - 1.0, math.sin(phase), 0.0])
            self.app.move_hand(centre + offset, wxyz)


def ensure_recording(app, seconds: float) -> str:
    """The newest recording of the store, or a take recorded now by a scripted leader drag."""
    if app._names:
        return app._latest()
    app.home()
    wait(lambda: app.runtime.state().mode == "idle", 30, "home")
    outcome = app.record()
    if not outcome.ok:
        raise RuntimeError(f"could not record a take: {outcome.message}")
    time.sleep(seconds)
    outcome = app.save()
    if not outcome.ok:
        raise RuntimeError(f"could not save the take: {outcome.message}")
    return app.loaded.name


def run(argv: list[str]) -> int:
    from retouch_console.commands.console import ConsoleSession
    from retouch_console.ui.browser import headless_browser, open_page

    parser = argparse.ArgumentParser(prog="retouch-console bench console")
    parser.add_argument("--seconds", type=float, default=10.0, help="measured time [s]")
    parser.add_argument("--data-dir", default=None, help="store to use (default: a temporary one)")
    parser.add_argument(
        "--dpr",
        type=float,
        default=0.5,
        help="the headless page's render scale (viser's fixedDpr; software WebGL pays per pixel)",
    )
    args = parser.parse_args(argv)
    data_dir = args.data_dir or tempfile.mkdtemp(prefix="retouch-bench-")
    port = free_port()
    with ConsoleSession("127.0.0.1", port, data_dir, paced=True) as session:
        app = session.app
        operator = CircleOperator(app)
        operator.start()
        name = ensure_recording(app, seconds=6.0)
        with headless_browser() as browser:
            page = open_page(browser, f"http://127.0.0.1:{port}/?fixedDpr={args.dpr:g}")
            page.evaluate(PROBE)
            app.select(name)
            app.frame_log = []
            frames0, t0 = app.frames, time.monotonic()
            misses0 = app.runtime.state().stats.misses
            retouches = 0
            while time.monotonic() - t0 < args.seconds:
                state = app.runtime.state()
                if state.mode == "idle" and state.safety.state == "ok":
                    app.select(name)
                    outcome = app.retouch()
                    retouches += 1
                    if not outcome.ok:
                        raise RuntimeError(f"ReTouch refused: {outcome.message}")
                elif state.safety.state == "off":
                    app.reset_safety()
                time.sleep(0.05)
            elapsed = time.monotonic() - t0
            frames = app.frames - frames0
            stamps = page.evaluate("() => window.__stateTimes")
            log, app.frame_log = app.frame_log, None
            operator.stop_event.set()
            final = app.runtime.state()
            app.stop()
    epoch = min(wall - loop for wall, loop in log)
    latency = np.array([wall_ms - (epoch + loop) * 1000.0 for wall_ms, loop in stamps[1:]])
    stats = final.stats
    misses = stats.misses - misses0
    rate = frames / elapsed
    p50 = float(np.percentile(latency, 50)) if latency.size else float("nan")
    p95 = float(np.percentile(latency, 95)) if latency.size else float("nan")
    print(f"{'figure':<40} {'value':>12}")
    print(f"{'measured for':<40} {elapsed:>10.1f} s")
    print(f"{'ReTouch runs started':<40} {retouches:>12d}")
    print(f"{'scene updates (3 arms)':<40} {rate:>9.1f} Hz")
    print(f"{'states seen by the page':<40} {len(stamps) / elapsed:>9.1f} Hz")
    print(f"{'latency state -> page p50':<40} {p50:>9.1f} ms")
    print(f"{'latency state -> page p95':<40} {p95:>9.1f} ms")
    print(f"{'loop rate':<40} {stats.rate_hz:>9.1f} Hz")
    print(f"{'loop period error p50 (since start)':<40} {stats.total_p50_ms:>9.3f} ms")
    print(f"{'loop period error p99 (since start)':<40} {stats.total_p99_ms:>9.3f} ms")
    print(f"{'loop period error max (since start)':<40} {stats.total_max_ms:>9.3f} ms")
    print(f"{'missed deadlines while measured':<40} {misses:>12d}")
    print(f"{'loop scheduler':<40} {stats.scheduler:>12}")
    print(f"{'headless page render scale (fixedDpr)':<40} {args.dpr:>12g}")
    print(f"{'machine load average (1 min), cores':<40} {os.getloadavg()[0]:>7.2f}, {os.cpu_count()}")
    print(f"reproduce: retouch-console bench console --seconds {args.seconds:g} --dpr {args.dpr:g}")
    print(
        f"console: {rate:.0f} Hz scene updates, latency p50 {p50:.0f} ms, "
        f"loop p99 period error {stats.total_p99_ms:.2f} ms, misses {misses}"
    )
    return 0
