"""The console over a large data folder: how long the page takes to be ready and a selection.

    python -m retouch_console.tools.bench_library [--recordings 1000] [--seconds 24]

Fills a temporary data folder with ``--recordings`` synthetic recordings (metadata like real
takes, ``--seconds`` long each), then measures: the store's listing (metadata only, cold and
cached), the console's start over it, a headless Chromium's page until it shows the emergency
stop, one Library refresh and a selection (load, validate, send the track to the loop, redraw).
Prints figures; asserts nothing (timings depend on the machine and its load).
"""

from __future__ import annotations

import argparse
import tempfile
import time


def main(argv: list[str] | None = None) -> int:
    from retouch_console.backend.store import RecordingStore
    from retouch_console.tools.browser import headless_browser, open_page
    from retouch_console.tools.console_driver import free_port
    from retouch_console.tools.synthetic import synthetic_recording
    from retouch_console.ui.session import ConsoleSession

    parser = argparse.ArgumentParser(
        prog="python -m retouch_console.tools.bench_library", description=__doc__
    )
    parser.add_argument("--recordings", type=int, default=1000)
    parser.add_argument("--seconds", type=float, default=2.0, help="length of each recording [s]")
    args = parser.parse_args(argv)
    root = tempfile.mkdtemp(prefix="retouch-library-")
    store = RecordingStore(root)
    base = synthetic_recording(int(args.seconds * 500), seed=1)
    started = time.perf_counter()
    for k in range(args.recordings):
        store.save(base.with_meta(created=f"2026-01-01T{k // 3600:02d}:{k // 60 % 60:02d}:{k % 60:02d}Z"))
    took = time.perf_counter() - started
    print(f"wrote {args.recordings} recordings of {args.seconds:g} s in {took:.1f} s")

    fresh = RecordingStore(root, recover=False)
    started = time.perf_counter()
    infos = fresh.list()
    cold = time.perf_counter() - started
    started = time.perf_counter()
    fresh.list()
    warm = time.perf_counter() - started
    print(f"listing (metadata only): cold {cold * 1e3:.0f} ms, cached {warm * 1e3:.0f} ms ({len(infos)})")

    port = free_port()
    started = time.perf_counter()
    with ConsoleSession("127.0.0.1", port, root, paced=True, watchdog=False) as session:
        app = session.app
        print(f"console started over them in {time.perf_counter() - started:.1f} s")
        with headless_browser() as browser:
            started = time.perf_counter()
            open_page(browser, f"http://127.0.0.1:{port}", timeout_s=300.0)
            print(f"page ready (e-stop shown) {time.perf_counter() - started:.1f} s after the request")
        started = time.perf_counter()
        app.refresh_recordings(None)
        print(f"Library refresh {1e3 * (time.perf_counter() - started):.0f} ms")
        name = infos[len(infos) // 2].name
        started = time.perf_counter()
        outcome = app.select(name)
        print(f"select one ({outcome.ok}) {1e3 * (time.perf_counter() - started):.0f} ms")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
