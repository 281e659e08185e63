"""The documentation's screenshots of the console, one per mode, taken in headless Chromium.

    python -m retouch_console.tools.screenshots [--out docs/screenshots] [--data-dir DIR]

Runs the console on the simulation (paced), selects the newest recording (or records one with
a scripted drag), then shows: scrubbing (idle), Record, Play, ReTouch with the editor pushed
aside, a ReTouch pushed with the push pad (the hands' force arrows), that take compared with
its original (the green ghost, the difference lane), the Library, and a safe
stop after the emergency stop. Each picture waits for the software renderer.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from retouch_console.backend.runtime.commands import Mode
from retouch_console.tools.console_driver import CircleOperator, ensure_recording, free_port, wait


def shoot(page, path: Path, settle: float) -> None:
    from retouch_console.tools.browser import dismiss_notifications

    time.sleep(settle)
    dismiss_notifications(page)
    time.sleep(0.5)
    page.screenshot(path=str(path))
    print(f"wrote {path}")


def replay(app, name: str, start):
    """Home (ReTouch refuses to start where the follower's pose differs from the editor's), select
    recording ``name`` and ``start`` it (``app.play`` or ``app.retouch``); its outcome."""
    app.home()
    wait(lambda: app.runtime.state().mode == Mode.IDLE, 30, "home")
    app.select(name)
    return start()


def save(app) -> None:
    """Save the take and wait until the console is idle again."""
    app.save()
    wait(lambda: app.runtime.state().mode == Mode.IDLE, 30, "saved")


def main(argv: list[str] | None = None) -> int:
    from retouch_console.tools.browser import headless_browser, open_page
    from retouch_console.ui.session import ConsoleSession

    parser = argparse.ArgumentParser(prog="python -m retouch_console.tools.screenshots")
    parser.add_argument("--out", default="docs/screenshots", help="folder for the PNG files")
    parser.add_argument("--data-dir", default=None, help="store to use (default: a temporary one)")
    parser.add_argument("--settle", type=float, default=6.0, help="seconds to let the page render")
    args = parser.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    port = free_port()
    data_dir = args.data_dir or tempfile.mkdtemp(prefix="retouch-shots-")
    # Pictures, not measurements: the overrun watchdog stays off on a busy machine.
    with ConsoleSession("127.0.0.1", port, data_dir, paced=True, watchdog=False) as session:
        app = session.app
        name = ensure_recording(app, seconds=6.0)
        with headless_browser() as browser:
            page = open_page(browser, f"http://127.0.0.1:{port}", timeout_s=300.0)  # a loaded machine
            cid = next(iter(app.server.get_clients()))
            app.arbiter.take(cid)

            app.select(name)
            app.set_plot_joint(3)
            app.scrub(0.45 * app.loaded.duration)
            shoot(page, out / "idle-scrub.png", args.settle)

            outcome = replay(app, name, app.retouch)
            if not outcome.ok:
                raise RuntimeError(f"ReTouch refused: {outcome.message}")
            wait(lambda: app.runtime.state().phase == "run", 30, "retouch")
            # An edit while the tube is held over the target (the demonstration aligns from
            # 12.5 s): the editor's hand is pushed aside and up, and the shot is taken at once.
            align = min(12.6, 0.5 * app.loaded.duration)
            wait(lambda: app.runtime.state().recording_time >= align, 60, "the alignment")
            start = app.scene.handle.position.copy()
            app.move_hand(start + np.array([0.0, 0.02, 0.01]), app.scene.handle.wxyz)
            time.sleep(0.3)
            shoot(page, out / "retouch.png", 1.0)
            save(app)

            replay(app, name, app.play)
            wait(lambda: app.runtime.state().phase == "run", 30, "play")
            time.sleep(4.0)
            shoot(page, out / "play.png", 3.0)
            app.stop()
            wait(lambda: app.runtime.state().mode == Mode.IDLE, 30, "idle")

            app.home()
            wait(lambda: app.runtime.state().mode == Mode.IDLE, 30, "home")
            operator = CircleOperator(app, radius=0.04, period=4.0)
            app.record()
            operator.start()
            time.sleep(2.5)
            shoot(page, out / "record.png", 3.0)
            operator.stop_event.set()
            save(app)

            # The push pad instead of a drag, with the hand's force as arrows at each hand.
            replay(app, name, app.retouch)
            wait(lambda: app.runtime.state().phase == "run", 30, "retouch")
            app.push_pad.hold.value = 3.0
            app.push_pad.start("+y", force=6.0)
            time.sleep(1.5)
            page.get_by_text("Push (fast)").first.scroll_into_view_if_needed()
            shoot(page, out / "push-and-force.png", 1.0)
            save(app)

            # Compare: the pushed take (selected) beside its original, the difference lane in view.
            edited = app.loaded
            app.scrub(0.6 * edited.duration)
            time.sleep(1.0)  # the lane is redrawn with its cursor: scroll to it in one step
            page.wait_for_function("() => document.querySelector('[data-compare]') !== null")
            page.evaluate("() => document.querySelector('[data-compare]').scrollIntoView()")
            page.get_by_text("Compare with").first.scroll_into_view_if_needed()
            shoot(page, out / "compare.png", 2.0)

            # The Library: labels, search, lineage.
            app.library.set_quality("accepted")
            app.library.save_labels("demo, tube", "the demonstration's ReTouch")
            page.get_by_role("tab", name="Library").click()
            page.get_by_text("Lineage").first.click()
            shoot(page, out / "library.png", 2.0)
            page.get_by_role("tab", name="Console").click()

            app.emergency_stop()
            time.sleep(1.0)
            shoot(page, out / "safe-stop.png", 1.0)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
