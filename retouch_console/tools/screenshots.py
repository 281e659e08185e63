"""The documentation's screenshots of the console, one per mode, taken in headless Chromium.

    python -m retouch_console.tools.screenshots [--out docs/screenshots] [--data-dir DIR] [--only NAMES]

Runs the console on the simulation (paced), selects the newest recording (or records one with
a scripted drag), then shows: scrubbing (idle), the *Cameras* tab on a copy of the recording
filmed by the robot's cameras, Record, Play, ReTouch with the editor pushed aside, a ReTouch
pushed with the push pad (the hands' force arrows), that take compared with its original (the
green ghost, the difference lane), the Library, and a safe stop after the emergency stop. Each
picture waits for the software renderer.
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # the cameras render offscreen, without a display

import argparse  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from retouch_console.backend.runtime.commands import Mode  # noqa: E402
from retouch_console.tools.console_driver import CircleOperator, ensure_recording, free_port, wait  # noqa: E402

#: Every picture, by the name of its file (``--only`` picks some; compare needs push-and-force).
SHOTS = (
    "idle-scrub",
    "cameras",
    "retouch",
    "play",
    "record",
    "push-and-force",
    "compare",
    "library",
    "safe-stop",
)


def film(store, name: str, rate: float) -> str:
    """A copy of recording ``name`` filmed by the robot's cameras (``[cameras]`` of robot.toml):
    rendered at ``rate`` [Hz] from its follower's angles in the console's task scene and attached
    as a take's frames are (the tube stays where the scene puts it). Returns the copy's name."""
    from retouch_console.backend.plants.sim_arm import SimArm
    from retouch_console.backend.plants.sim_camera import CameraRenderer, add_cameras
    from retouch_console.backend.store.camera_file import CameraFileWriter, attach_cameras
    from retouch_console.robot import load_robot
    from retouch_console.robot.cameras import load_cameras
    from retouch_console.ui.session import TASK_SCENE

    copy = f"{name}-filmed"
    if store.exists(copy):
        return copy
    config = load_robot()
    setup = load_cameras(config)
    spec = TASK_SCENE(config)
    add_cameras(spec, setup, config)
    arm = SimArm(config, spec)
    renderer = CameraRenderer(arm.model, setup)
    recording = store.load(name)
    side = Path(tempfile.mkdtemp(prefix="retouch-shots-cameras-")) / "take.cameras.h5"
    writer = CameraFileWriter(side, setup.names, (setup.height, setup.width, 3), rate)
    try:
        for t in np.arange(recording.time[0], recording.time[-1], 1.0 / rate):
            row = max(int(np.searchsorted(recording.time, t, side="right")) - 1, 0)
            arm.set_angles(recording.follower.angle[row])
            writer.append(float(t), renderer.render(arm.data.qpos.copy()))
    finally:
        writer.close()
        renderer.close()
    saved = store.save(recording, copy)
    attach_cameras(store.path(saved), side)
    side.unlink()
    return saved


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
    parser.add_argument("--only", default=",".join(SHOTS), help=f"pictures to take, of {','.join(SHOTS)}")
    parser.add_argument(
        "--camera-rate",
        type=float,
        default=2.0,
        help="frames per second [Hz] rendered for the Cameras picture (software rendering is slow)",
    )
    args = parser.parse_args(argv)
    wanted = {shot.strip() for shot in args.only.split(",") if shot.strip()}
    unknown = wanted - set(SHOTS)
    if unknown:
        parser.error(f"--only: no picture {', '.join(sorted(unknown))}; the pictures are {', '.join(SHOTS)}")
    if not args.camera_rate > 0:
        parser.error("--camera-rate must be above 0 Hz")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    port = free_port()
    data_dir = args.data_dir or tempfile.mkdtemp(prefix="retouch-shots-")
    # Pictures, not measurements: the overrun watchdog stays off on a busy machine.
    with ConsoleSession("127.0.0.1", port, data_dir, paced=True, watchdog=False) as session:
        app = session.app
        name = ensure_recording(app, seconds=6.0)
        filmed = film(app.store, name, args.camera_rate) if "cameras" in wanted else None
        if filmed is not None:
            app.refresh_recordings(None)
        with headless_browser() as browser:
            page = open_page(browser, f"http://127.0.0.1:{port}", timeout_s=300.0)  # a loaded machine
            cid = next(iter(app.server.get_clients()))
            app.arbiter.take(cid)

            if "idle-scrub" in wanted:
                app.select(name)
                app.set_plot_joint(3)
                app.scrub(0.45 * app.loaded.duration)
                shoot(page, out / "idle-scrub.png", args.settle)

            if filmed is not None:
                # The approach to the tube (the demonstration's tube is still in its rack then).
                app.select(filmed)
                app.scrub(min(4.0, 0.3 * app.loaded.duration))
                page.get_by_role("tab", name="Cameras").click()
                page.wait_for_function("() => document.querySelector('img[src^=\"blob:\"]') !== null")
                shoot(page, out / "cameras.png", args.settle)
                page.get_by_role("tab", name="Plots").click()

            if "retouch" in wanted:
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

            if "play" in wanted:
                replay(app, name, app.play)
                wait(lambda: app.runtime.state().phase == "run", 30, "play")
                time.sleep(4.0)
                shoot(page, out / "play.png", 3.0)
                app.stop()
                wait(lambda: app.runtime.state().mode == Mode.IDLE, 30, "idle")

            if "record" in wanted:
                app.home()
                wait(lambda: app.runtime.state().mode == Mode.IDLE, 30, "home")
                operator = CircleOperator(app, radius=0.04, period=4.0)
                app.record()
                operator.start()
                time.sleep(2.5)
                shoot(page, out / "record.png", 3.0)
                operator.stop_event.set()
                save(app)

            if {"push-and-force", "compare"} & wanted:
                # The push pad instead of a drag, with the hand's force as arrows at each hand.
                replay(app, name, app.retouch)
                wait(lambda: app.runtime.state().phase == "run", 30, "retouch")
                app.push_pad.hold.value = 3.0
                app.push_pad.start("+y", force=6.0)
                time.sleep(1.5)
                page.get_by_text("Push (fast)").first.scroll_into_view_if_needed()
                shoot(page, out / "push-and-force.png", 1.0)
                save(app)

            if "compare" in wanted:
                # Compare: the pushed take (selected) beside its original, the difference lane in view.
                edited = app.loaded
                app.scrub(0.6 * edited.duration)
                time.sleep(1.0)  # the lane is redrawn with its cursor: scroll to it in one step
                page.wait_for_function("() => document.querySelector('[data-compare]') !== null")
                page.evaluate("() => document.querySelector('[data-compare]').scrollIntoView()")
                page.get_by_text("Compare with").first.scroll_into_view_if_needed()
                shoot(page, out / "compare.png", 2.0)

            if "library" in wanted:
                # The Library: labels, search, lineage.
                app.library.set_quality("accepted")
                app.library.save_labels("demo, tube", "the demonstration's ReTouch")
                page.get_by_role("tab", name="Library").click()
                page.get_by_text("Lineage").first.click()
                shoot(page, out / "library.png", 2.0)
                page.get_by_role("tab", name="Console").click()

            if "safe-stop" in wanted:
                app.emergency_stop()
                time.sleep(1.0)
                shoot(page, out / "safe-stop.png", 1.0)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
