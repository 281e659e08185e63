"""``retouch-console bench recordings``: write/read throughput and size of a long recording, and
the per-tick cost of journaling a take; with cameras (``--camera-seconds``, 0 skips it), the size
and write rate of a minute of the simulated cameras' frames.

Throughput is array bytes per second of wall time: write includes the fsync and the atomic
rename; read includes validation. The read usually comes from the page cache (the file was just
written), so it measures parsing, not the disk.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from retouch_console.backend.store.recording import UNITS
from retouch_console.backend.store.store import RecordingStore
from retouch_console.tools.synthetic import synthetic_recording


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="retouch-console bench recordings", description=__doc__)
    parser.add_argument("--minutes", type=float, default=10.0, help="recording length [min]")
    parser.add_argument("--rate", type=float, default=500.0, help="control rate [Hz]")
    parser.add_argument("--units", type=int, default=3, choices=[2, 3], help="units recorded")
    parser.add_argument("--dir", default=None, help="folder to write in (default: a temporary one)")
    parser.add_argument(
        "--camera-seconds",
        type=float,
        default=10.0,
        help="seconds of camera frames to render and write, scaled to a minute (0: skip)",
    )
    args = parser.parse_args(argv)
    units = UNITS if args.units == 3 else ("leader", "follower")
    n = int(round(args.minutes * 60 * args.rate))
    root = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="retouch-bench-"))
    try:
        store = RecordingStore(root)
        rec = synthetic_recording(n, rate=args.rate, units=units)
        mb = rec.nbytes / 1e6

        start = time.perf_counter()
        name = store.save(rec)
        t_write = time.perf_counter() - start
        size = store.path(name).stat().st_size / 1e6
        start = time.perf_counter()
        store.load(name)
        t_read = time.perf_counter() - start
        start = time.perf_counter()
        store.list()
        t_list = time.perf_counter() - start

        take = store.begin_take(rec.meta.with_(name="bench-take"), units, rec.joint_names, args.rate)
        rows = [{u: tuple(s[i] for s in rec.units[u].signals().values()) for u in units} for i in range(1000)]
        commands = [tuple(s[i] for s in rec.command.signals().values()) for i in range(1000)]
        per_tick = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter()
            take.append(rec.time[i], rows[i % 1000], commands[i % 1000])
            per_tick[i] = time.perf_counter() - t0
        start = time.perf_counter()
        take.finish()
        t_finish = time.perf_counter() - start
    finally:
        if not args.dir:
            shutil.rmtree(root, ignore_errors=True)

    us = per_tick * 1e6
    print(f"{'what':<34} {'figure':>14}")
    print(f"{'samples x units x joints':<34} {f'{n} x {len(units)} x {len(rec.joint_names)}':>14}")
    print(f"{'array data':<34} {mb:>11.1f} MB")
    print(f"{'file size':<34} {size:>11.1f} MB")
    print(f"{'save (write, fsync, rename)':<34} {t_write:>12.2f} s  {mb / t_write:>6.0f} MB/s")
    print(f"{'load (read, validate)':<34} {t_read:>12.2f} s  {mb / t_read:>6.0f} MB/s")
    print(f"{'list (metadata only)':<34} {t_list * 1e3:>11.2f} ms")
    print(f"{'take append, mean':<34} {us.mean():>11.2f} µs")
    print(f"{'take append, p99 / max':<34} {np.percentile(us, 99):>7.1f} / {us.max():.0f} µs")
    print(f"{'take finish (journal -> .h5)':<34} {t_finish:>12.2f} s")
    cameras = camera_figures(args.camera_seconds, args.rate, units) if args.camera_seconds > 0 else None
    if cameras is not None:
        for key, value in cameras[0]:
            print(f"{key:<34} {value}")
    print(
        f"reproduce: retouch-console bench recordings --minutes {args.minutes:g} --units {args.units}"
        f" --camera-seconds {args.camera_seconds:g}"
    )
    print(
        f"{args.minutes:g} min {len(units)}-unit recording: write {mb / t_write:.0f} MB/s,"
        f" read {mb / t_read:.0f} MB/s, {size:.0f} MB"
    )
    if cameras is not None:
        print(cameras[1])
    return 0


def camera_figures(seconds: float, rate: float, units) -> tuple[list[tuple[str, str]], str]:
    """:func:`measure_cameras` in a process of its own (MuJoCo picks its OpenGL when it is
    imported: EGL there without a display, as in the camera process)."""
    import multiprocessing as mp

    from retouch_console.backend.runtime.camera_process import egl_without_display

    context = mp.get_context("spawn")
    with egl_without_display(), context.Pool(1) as pool:
        return pool.apply(measure_cameras, (seconds, rate, tuple(units)))


def measure_cameras(seconds: float, rate: float, units) -> tuple[list[tuple[str, str]], str]:
    """Render ``seconds`` of the robot's simulated cameras at their rate along the follower's
    motion of a synthetic recording of ``seconds`` (control ``rate`` [Hz], ``units``), write them
    as a take's camera file and attach it to a copy of the recording:
    (rows, the one-line summary), sizes and rates per minute of recording. Rendering is timed
    apart from writing (the camera process does both, the loop neither)."""
    import os

    from retouch_console.backend.plants.sim_arm import SimArm
    from retouch_console.backend.plants.sim_camera import CameraRenderer, add_cameras
    from retouch_console.backend.runtime.rig import desk_scene
    from retouch_console.backend.store.camera_file import CameraFileWriter, attach_cameras
    from retouch_console.errors import ConfigError
    from retouch_console.robot import load_robot

    os.environ.setdefault("LP_NUM_THREADS", "1")  # as in the camera process
    config = load_robot()
    setup = config.cameras
    spec = desk_scene(config)
    add_cameras(spec, setup, config)
    arm = SimArm(config, spec)
    try:
        renderer = CameraRenderer(arm.model, setup)
    except ConfigError as exc:
        return [("cameras", f"not measured: {exc}")], f"cameras: not measured ({exc})"
    rec = synthetic_recording(int(round(seconds * rate)) + 1, rate=rate, units=units)
    count = max(1, int(round(seconds * setup.rate)))
    times = np.arange(count) / setup.rate
    rows_of = np.minimum(np.searchsorted(rec.time, times), rec.n_samples - 1)
    shape = (setup.height, setup.width, 3)
    root = Path(tempfile.mkdtemp(prefix="retouch-bench-cameras-"))
    try:
        images, render = [], 0.0
        for row in rows_of:
            arm.set_angles(rec.follower.angle[row])
            start = time.perf_counter()
            images.append(renderer.render(arm.data.qpos.copy()))
            render += time.perf_counter() - start
        renderer.close()
        side = root / "take.cameras.h5"
        start = time.perf_counter()
        writer = CameraFileWriter(side, setup.names, shape, setup.rate)
        for t, frame in zip(times, images):
            writer.append(float(t), frame)
        writer.close()
        write = time.perf_counter() - start
        store = RecordingStore(root / "data")
        name = store.save(rec, "bench-cameras")
        before = store.path(name).stat().st_size
        start = time.perf_counter()
        attach_cameras(store.path(name), side)
        attach = time.perf_counter() - start
        added = (store.path(name).stat().st_size - before) / 1e6
    finally:
        shutil.rmtree(root, ignore_errors=True)
    per_minute = 60.0 / (count / setup.rate)
    raw = count * len(setup.names) * int(np.prod(shape)) / 1e6
    cams = f"{' + '.join(setup.names)}, {setup.width}x{setup.height} @ {setup.rate:g} Hz"
    rows = [
        ("cameras", f"{cams}: {count} frames each ({count / setup.rate:g} s)"),
        ("cameras, raw per minute", f"{raw * per_minute:>11.1f} MB"),
        ("cameras, in the file per minute", f"{added * per_minute:>11.1f} MB"),
        (
            "cameras, write (gzip 1) per minute",
            f"{write * per_minute:>12.2f} s  {raw / write:>6.0f} MB/s raw",
        ),
        ("cameras, render per frame (all)", f"{1e3 * render / count:>11.2f} ms"),
        ("cameras, attach per minute", f"{attach * per_minute:>12.2f} s"),
    ]
    line = (
        f"cameras on ({cams}): {added * per_minute:.1f} MB per minute of recording, written at"
        f" {raw / write:.0f} MB/s raw ({write * per_minute:.1f} s per minute), rendered"
        f" {1e3 * render / count:.1f} ms a frame"
    )
    return rows, line
