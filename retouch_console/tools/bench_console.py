"""``retouch-console bench console``: the console streaming to a real browser while a motion runs.

Starts the console on the simulation (paced, real time), opens its page in headless Chromium,
runs ReTouch of a recording (all three arms move; a scripted operator circles the editor's
handle as a drag would) and measures, for ``--seconds``, each side on its own:

- the console's process (server side): scene updates per second (frames in which arm poses
  were sent), viser messages per frame by kind, the Python time of a frame (p50/p99), the
  bytes the page received per second (its websocket frames), the process's CPU share;
- the page: how many backend states per second it applied and the latency from a state to
  the page having drawn it: the loop stamps each published state with its wall clock
  (``StateSnapshot.wall_time``), the console writes that stamp into the page in the same batch
  as that frame's poses, and the page notes its own wall clock (``Date.now()``, the same
  machine's clock) when its document holds the new stamp. viser applies a batch in its render
  loop: pose messages (the arms' link frames) before that frame's render, the panel's text
  after it, so when the stamp shows the canvas already shows the poses
  (``--verify-drawn`` checks exactly that on the canvas's pixels). The moment the next frame
  ran is printed as well, an upper bound. Also the browser's CPU share (all its processes)
  and its main thread's busy share;
- the loop: its rate, period error p99 (since it started) and missed deadlines meanwhile.

Baselines, to tell the page's own limits from the console's: ``--scene empty`` hides every 3D
node (the page still renders a frame for every scene update, of nothing: the fixed cost of a
frame in this browser), ``--canvas hidden`` does not lay out the 3D canvas at all (what the
panels and messages cost). The browser's CPU time per applied state compares them whatever
else the machine runs.
"""

from __future__ import annotations

import argparse
import collections
import os
import tempfile
import threading
import time
from collections.abc import Callable

import numpy as np

from retouch_console.backend.runtime.commands import Mode
from retouch_console.tools.console_driver import CircleOperator, ensure_recording, free_port

PROBE = """() => {
  window.__stateTimes = [];
  let last = null;
  const look = () => {
    const el = document.querySelector('[data-state-wall]');
    if (!el) return;
    const value = el.getAttribute('data-state-wall');
    if (value === last) return;
    last = value;
    const seen = Date.now();
    // And once the next frame ran: the first task after its animation callbacks (an upper bound).
    requestAnimationFrame(() => setTimeout(
      () => window.__stateTimes.push([seen, Date.now(), parseFloat(value)]), 0));
  };
  new MutationObserver(look).observe(document.body, {subtree: true, childList: true, attributes: true});
}"""
#: For ``--verify-drawn``: on each new stamp, is the canvas already showing that batch's pose?
DRAWN_PROBE = """() => {
  window.__drawn = [];
  let last = null;
  new MutationObserver(() => {
    const el = document.querySelector('[data-mover]');
    if (!el || el.getAttribute('data-mover') === last) return;
    last = el.getAttribute('data-mover');
    const canvas = [...document.querySelectorAll('canvas')].sort((a, b) => b.width - a.width)[0];
    const copy = document.createElement('canvas');
    copy.width = canvas.width; copy.height = canvas.height;
    const g = copy.getContext('2d');
    g.drawImage(canvas, 0, 0);
    const alpha = g.getImageData(canvas.width >> 1, canvas.height >> 1, 1, 1).data[3];
    window.__drawn.push([last === 'centre', alpha > 200]);
  }).observe(document.body, {subtree: true, childList: true, attributes: true});
}"""
HIDE_CANVAS = "canvas { display: none !important; }"


def cpu_seconds(pids: list[int]) -> float:
    """User + system CPU time [s] the processes ``pids`` used so far (Linux /proc)."""
    total = 0
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        total += int(fields[11]) + int(fields[12])
    return total / os.sysconf("SC_CLK_TCK")


def descendants(root: int) -> list[int]:
    """``root`` and every process below it (Linux /proc)."""
    children = collections.defaultdict(list)
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                parent = int(f.read().rsplit(")", 1)[1].split()[1])
        except OSError:
            continue
        children[parent].append(int(entry))
    out, todo = [], [root]
    while todo:
        pid = todo.pop()
        out.append(pid)
        todo += children.get(pid, [])
    return out


def message_bytes(message) -> int:
    """A viser message's size before the wire's compression [bytes]: its metadata (msgpack) plus
    its binary arrays, as the server encodes a window of messages."""
    import msgspec.msgpack

    buffers: list[memoryview] = []
    meta = msgspec.msgpack.encode(message.as_serializable_dict(buffers))
    return len(meta) + sum(b.nbytes for b in buffers)


def watch_broadcasts(server, watcher: Callable[[object], None]) -> None:
    """Call ``watcher`` with every message the viser ``server`` broadcasts, before it is queued.

    viser (1.1) has no public hook on its outgoing messages: every broadcast goes through its
    websocket server's ``queue_message``, a private member, so this one adapter wraps it and
    is the only place that knows of it.
    """
    interface = server._websock_server
    queue = interface.queue_message

    def watched(message) -> None:
        watcher(message)
        queue(message)

    interface.queue_message = watched


class MessageMeter:
    """Counts the viser messages the console queues and their serialized bytes, by kind
    (serializing again costs the console a little while it measures)."""

    def __init__(self, server) -> None:
        self.counts: collections.Counter[str] = collections.Counter()
        self.bytes: collections.Counter[str] = collections.Counter()
        watch_broadcasts(server, self._count)

    def _count(self, message) -> None:
        kind = type(message).__name__
        self.counts[kind] += 1
        self.bytes[kind] += message_bytes(message)

    def clear(self) -> None:
        self.counts.clear()
        self.bytes.clear()


class WireMeter:
    """Bytes and websocket frames the page received (playwright's websocket events)."""

    def __init__(self, page) -> None:
        self.frames = self.bytes = 0
        page.on("websocket", self._attach)

    def _attach(self, ws) -> None:
        ws.on("framereceived", self._frame)

    def _frame(self, payload) -> None:
        self.frames += 1
        self.bytes += len(payload)


def percentiles(values, *qs: float) -> list[float]:
    values = np.asarray(values, dtype=float)
    return [float(np.percentile(values, q)) if values.size else float("nan") for q in qs]


def run(argv: list[str]) -> int:
    from retouch_console.robot import load_robot
    from retouch_console.tools.browser import headless_browser, open_page
    from retouch_console.ui.session import ConsoleSession

    parser = argparse.ArgumentParser(prog="retouch-console bench console")
    parser.add_argument("--seconds", type=float, default=10.0, help="measured time [s]")
    parser.add_argument("--data-dir", default=None, help="store to use (default: a temporary one)")
    parser.add_argument(
        "--dpr",
        type=float,
        default=0.5,
        help="the headless page's render scale (viser's fixedDpr; software WebGL pays per pixel)",
    )
    parser.add_argument(
        "--baseline-seconds",
        type=float,
        default=5.0,
        help="first run an empty paced loop this long: the machine's own period error (0 = skip)",
    )
    parser.add_argument(
        "--scene",
        choices=("full", "empty"),
        default="full",
        help="empty: every 3D node hidden (the baseline cost of a frame in the page)",
    )
    parser.add_argument(
        "--canvas",
        choices=("shown", "hidden"),
        default="shown",
        help="hidden: the page without its 3D canvas drawn (the baseline of the panels alone)",
    )
    parser.add_argument(
        "--verify-drawn",
        action="store_true",
        help="only check that a pose message is drawn by the time its batch's text shows",
    )
    args = parser.parse_args(argv)
    if args.verify_drawn:
        return verify_drawn(args.dpr)
    baseline = None
    if args.baseline_seconds > 0:
        from retouch_console.tools.bench_runtime import machine_baseline

        rate = 1.0 / load_robot().control.period
        baseline = machine_baseline(rate, args.baseline_seconds)
    data_dir = args.data_dir or tempfile.mkdtemp(prefix="retouch-bench-")
    port = free_port()
    with ConsoleSession("127.0.0.1", port, data_dir, paced=True) as session:
        app = session.app
        meter = MessageMeter(session.server)
        operator = CircleOperator(app)
        operator.start()
        name = ensure_recording(app, seconds=6.0)
        with headless_browser() as browser:
            meters: list[WireMeter] = []
            page = open_page(
                browser,
                f"http://127.0.0.1:{port}/?fixedDpr={args.dpr:g}",
                before_load=lambda p: meters.append(WireMeter(p)),
            )
            wire = meters[0]
            page.evaluate(PROBE)
            if args.scene == "empty":
                session.server.scene.set_global_visibility(False)
            if args.canvas == "hidden":
                page.add_style_tag(content=HIDE_CANVAS)
            cdp = page.context.new_cdp_session(page)
            cdp.send("Performance.enable")
            app.select(name)
            log = []
            stop_logging = app.on_frame(log.append)
            meter.clear()
            wire.frames = wire.bytes = 0
            browser_pids = descendants(browser.process.pid) if hasattr(browser, "process") else []
            if not browser_pids:
                browser_pids = [p for p in descendants(os.getpid()) if _is_chromium(p)]
            loop_pid = session.runtime.pid
            cpu0 = (cpu_seconds(browser_pids), cpu_seconds([os.getpid()]), cpu_seconds([loop_pid]))
            busy0 = _task_seconds(cdp)
            seen0 = page.evaluate("() => window.__stateTimes.length")
            frames0, t0 = app.frames, time.monotonic()
            misses0 = app.runtime.state().stats.misses
            retouches = 0
            while time.monotonic() - t0 < args.seconds:
                state = app.runtime.state()
                if state.mode == Mode.IDLE and state.safety.state == "ok":
                    app.select(name)
                    outcome = app.retouch()
                    retouches += 1
                    if not outcome.ok:
                        raise RuntimeError(f"ReTouch refused: {outcome.message}")
                elif state.safety.state == "off":
                    app.reset_safety()
                time.sleep(0.05)
            elapsed = time.monotonic() - t0
            cpu1 = (cpu_seconds(browser_pids), cpu_seconds([os.getpid()]), cpu_seconds([loop_pid]))
            busy = (_task_seconds(cdp) - busy0) / elapsed
            frames = app.frames - frames0
            counts, sizes = dict(meter.counts), dict(meter.bytes)
            wire_bytes, wire_frames = wire.bytes, wire.frames
            stop_logging()
            stamps = page.evaluate("() => window.__stateTimes")[seen0:]
            operator.stop_event.set()
            final = app.runtime.state()
            app.stop()
    cpu = [(b - a) / elapsed for a, b in zip(cpu0, cpu1)]
    drawn_ms = [seen - wall * 1000.0 for seen, _, wall in stamps if wall > 0]
    next_ms = [after - wall * 1000.0 for _, after, wall in stamps if wall > 0]
    p50, p95 = percentiles(drawn_ms, 50, 95)
    read_ms = [1000.0 * (f.read_at - f.state_wall_time) for f in log if f.state_wall_time > 0]
    frame_ms = [1000.0 * f.python_seconds for f in log]
    n_frames = max(len(log), 1)
    stats = final.stats
    misses = stats.misses - misses0
    rate = frames / elapsed
    rows = [
        ("measured for", f"{elapsed:.1f} s"),
        ("ReTouch runs started", f"{retouches}"),
        ("-- console process (server side)", ""),
        ("scene updates (3 arms)", f"{rate:.1f} Hz"),
        ("frames run", f"{len(log) / elapsed:.1f} Hz"),
        ("viser messages per frame", f"{sum(counts.values()) / n_frames:.1f}"),
    ]
    rows += [
        (f"  {kind}", f"{count / n_frames:.2f} ({sizes.get(kind, 0) / n_frames / 1024:.1f} KiB)")
        for kind, count in sorted(counts.items())
    ]
    rows += [
        ("Python time per frame p50 / p99", "{:.2f} / {:.2f} ms".format(*percentiles(frame_ms, 50, 99))),
        ("state age when the console read it p50", "{:.1f} ms".format(*percentiles(read_ms, 50))),
        (
            "bytes to the page",
            f"{wire_bytes / elapsed / 1024:.1f} KiB/s in {wire_frames / elapsed:.0f} frames/s",
        ),
        ("console process CPU", f"{cpu[1]:.2f} cores"),
        ("-- page (headless Chromium, software WebGL)", ""),
        ("3D canvas", args.canvas),
        ("render scale (fixedDpr)", f"{args.dpr:g}"),
        ("3D scene", args.scene),
        ("states applied by the page", f"{len(stamps) / elapsed:.1f} Hz"),
        ("browser CPU per applied state", f"{1000 * cpu[0] * elapsed / max(len(stamps), 1):.0f} ms"),
        ("latency state -> page drawn it p50", f"{p50:.1f} ms"),
        ("latency state -> page drawn it p95", f"{p95:.1f} ms"),
        ("latency state -> page's next frame p50", "{:.1f} ms".format(*percentiles(next_ms, 50))),
        ("browser CPU (all its processes)", f"{cpu[0]:.2f} cores"),
        ("page main thread busy", f"{100 * busy:.0f} %"),
        ("-- loop", ""),
        ("loop rate", f"{stats.rate_hz:.1f} Hz"),
        ("loop process CPU", f"{cpu[2]:.2f} cores"),
        ("loop period error p50 (since start)", f"{stats.total_p50_ms:.3f} ms"),
        ("loop period error p99 (since start)", f"{stats.total_p99_ms:.3f} ms"),
        ("loop period error max (since start)", f"{stats.total_max_ms:.3f} ms"),
        ("missed deadlines while measured", f"{misses}"),
        ("loop scheduler", stats.scheduler),
    ]
    if baseline is not None:
        rows.append(
            (
                "machine baseline (empty paced loop)",
                f"p99 {1e3 * baseline.error_p99:.2f} ms, "
                f"misses {baseline.misses} in {args.baseline_seconds:g} s",
            )
        )
    rows += [
        ("machine load average (1 min), cores", f"{os.getloadavg()[0]:.2f}, {os.cpu_count()}"),
    ]
    print(f"{'figure':<44} {'value':>24}")
    for label, value in rows:
        print(f"{label:<44} {value:>24}")
    print(
        f"reproduce: retouch-console bench console --seconds {args.seconds:g} --dpr {args.dpr:g}"
        f" --scene {args.scene} --canvas {args.canvas}"
    )
    print(
        f"console: {rate:.0f} Hz scene updates, latency p50 {p50:.0f} ms, "
        f"loop p99 period error {stats.total_p99_ms:.2f} ms, misses {misses}"
    )
    return 0


def _is_chromium(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return b"chrom" in f.read().split(b"\0", 1)[0]
    except OSError:
        return False


def _task_seconds(cdp) -> float:
    """The page main thread's busy time so far [s] (Chrome's TaskDuration metric)."""
    metrics = cdp.send("Performance.getMetrics")["metrics"]
    return next((m["value"] for m in metrics if m["name"] == "TaskDuration"), 0.0)


def verify_drawn(dpr: float, seconds: float = 6.0) -> int:
    """Move a box between the view's centre and far away with each batch (a frame pose message,
    as the arms' links are) and read the canvas's centre when the batch's text shows."""
    import viser

    from retouch_console.tools.browser import headless_browser, open_page
    from retouch_console.ui.arm_geometry import unit_box

    server = viser.ViserServer(host="127.0.0.1", port=(port := free_port()), verbose=False)
    server.scene.configure_environment_map(None)
    server.scene.set_up_direction("+z")
    server.initial_camera.position, server.initial_camera.look_at = (0.0, -3.0, 0.0), (0.0, 0.0, 0.0)
    vertices, faces = unit_box()
    mover = server.scene.add_frame("/mover", show_axes=False)
    one = np.ones((1, 3))
    server.scene.add_batched_meshes_simple(
        "/mover/box", vertices, faces, np.array([[1.0, 0, 0, 0]]), np.zeros((1, 3)), batched_scales=one
    )
    text = server.gui.add_html("")
    server.gui.add_button("EMERGENCY STOP")  # what open_page waits for
    stop = threading.Event()

    def move() -> None:
        k = 0
        while not stop.wait(0.2):
            k += 1
            with server.atomic():
                mover.position = (0.0, 0.0, 0.0) if k % 2 else (100.0, 0.0, 0.0)
                text.content = f'<div data-mover="{"centre" if k % 2 else "away"}" data-k="{k}"></div>'

    threading.Thread(target=move, daemon=True).start()
    try:
        with headless_browser() as browser:
            page = open_page(browser, f"http://127.0.0.1:{port}/?fixedDpr={dpr:g}", width=800, height=600)
            time.sleep(1.0)
            page.evaluate(DRAWN_PROBE)
            time.sleep(seconds)
            results = page.evaluate("() => window.__drawn")
    finally:
        stop.set()
        server.stop()
    agree = sum(centre == shown for centre, shown in results)
    print(f"drawn: {agree}/{len(results)} batches were on the canvas when their text showed")
    return 0 if results and agree == len(results) else 1
