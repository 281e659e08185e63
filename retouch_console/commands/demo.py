"""``retouch-console demo``: a headless check that the model loads and the physics runs; and the
console's first-run demonstration, filmed by the robot's simulated cameras.

:func:`record_first_demo` records the task's demonstration (``backend/tasks/demonstrator.py``)
as a console's first run does, and films it as a take in the console is filmed: the follower's
scene as stepped, the tube included, by the cameras the console records (``[cameras]`` of
robot.toml, all by default), at :data:`DEMO_CAMERA_RATE`. The take's observer keeps the scene's
pose every 0.5 s of the take; a child process renders them afterwards (MuJoCo chooses its OpenGL
when it is imported: the child gets EGL without a display, as the console's camera process
does) and the frames are attached to the saved recording, on its clock.
"""

from __future__ import annotations

import argparse
import logging
import multiprocessing
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from retouch_console.errors import ConfigError, RetouchError
from retouch_console.robot import load_robot
from retouch_console.robot.description import arm_model

log = logging.getLogger("retouch_console.console")

#: Frames a second [Hz] the first run's demonstration is filmed at: the take reports to its
#: observer every 0.5 s, and a software renderer takes up to a second for a frame of both cameras.
DEMO_CAMERA_RATE = 2.0
#: Longest wait [s] for the child that renders the demonstration's frames (a hang guard).
FILM_TIMEOUT_S = 900.0

#: Longest simulated fall [s]: the arm has settled long before; more only burns CPU.
MAX_DEMO_SECONDS = 600.0


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("demo", help="load the simulated arm, let it fall limp, print a summary")
    p.add_argument(
        "--seconds",
        type=float,
        default=1.0,
        help=f"simulated time [s] (default 1; at most {MAX_DEMO_SECONDS:g})",
    )
    p.set_defaults(func=run_demo)


def run_demo(args: argparse.Namespace) -> int:
    if not (np.isfinite(args.seconds) and 0 < args.seconds <= MAX_DEMO_SECONDS):
        raise ConfigError(
            f"--seconds {args.seconds:g}: a fall of more than 0 s, at most {MAX_DEMO_SECONDS:g} s"
        )
    config = load_robot()
    model = arm_model(config)
    data = mujoco.MjData(model)
    hand = model.site("hand").id
    mujoco.mj_forward(model, data)
    zero_pose_height = float(data.site_xpos[hand][2])
    data.qpos[model.joint("shoulder_tilt").qposadr] = 0.3
    mujoco.mj_forward(model, data)
    start = data.site_xpos[hand].copy()
    steps = int(round(args.seconds / model.opt.timestep))
    for _ in range(steps):
        mujoco.mj_step(model, data)
    moved = np.linalg.norm(data.site_xpos[hand] - start)
    print(f"model {config.name}: {model.nbody - 1} bodies, {model.njnt} joints, {model.nu} actuators")
    print(f"mass {model.body_subtreemass[0]:.4f} kg, hand at zero pose {zero_pose_height:.3f} m high")
    print(f"limp for {args.seconds:.1f} s from shoulder tilt 0.3 rad: hand moved {moved * 1000:.0f} mm")
    return 0


@dataclass
class DemoFilm:
    """The scene's poses of a take while it is recorded: ``observer(engine)`` of
    ``record_demonstration`` (called every 0.5 s of the take) keeps (take time [s], the follower
    scene's qpos) for each call inside the take, the frames to render afterwards."""

    shots: list[tuple[float, np.ndarray]] = field(default_factory=list)

    def __call__(self, engine) -> None:
        if engine.writer is None:  # no take open: before it began, or after it was saved
            return
        follower = engine.rig.arms["follower"]
        follower.settle()  # the period just applied is stepped: the pose the next row records
        # the state after this tick is the next row's, as the console's camera frames are stamped
        take_time = (engine.ticks - engine.take_start) * engine.period
        self.shots.append((float(take_time), np.array(follower.data.qpos, dtype=float)))


def _film_child(names: tuple[str, ...], shots: list, path: str, rate: float, errors) -> None:
    """In the child: render ``shots`` by the cameras ``names`` into the camera file ``path``."""
    try:
        from retouch_console.backend.plants.sim_camera import CameraRenderer, add_cameras
        from retouch_console.backend.store.camera_file import CameraFileWriter
        from retouch_console.backend.tasks.scenes import tube_scene

        config = load_robot()
        setup = config.cameras.choose(list(names))
        spec = tube_scene(config)  # the demonstration's scene (the packaged task, not varied)
        add_cameras(spec, setup, config)
        model = spec.compile()
        if shots and len(shots[0][1]) != model.nq:
            raise ConfigError(f"the take's scene has {len(shots[0][1])} coordinates, the cameras' {model.nq}")
        renderer = CameraRenderer(model, setup)
        writer = CameraFileWriter(Path(path), setup.names, (setup.height, setup.width, 3), rate)
        try:
            for take_time, qpos in shots:
                writer.append(take_time, renderer.render(qpos))
        finally:
            writer.close()
            renderer.close()
        errors.put(None)
    except Exception as exc:  # one line back to the console, which starts without the frames
        errors.put(f"{type(exc).__name__}: {exc}".splitlines()[0])


def film_shots(names: tuple[str, ...], shots: list[tuple[float, np.ndarray]], path: Path) -> None:
    """Render ``shots`` (take time [s], qpos) by the simulated cameras ``names`` into the camera
    file ``path``, in a child process; a RetouchError says why not."""
    from retouch_console.backend.runtime.camera_process import egl_without_display

    context = multiprocessing.get_context("spawn")
    errors = context.Queue()
    child = context.Process(
        target=_film_child, args=(names, shots, str(path), DEMO_CAMERA_RATE, errors), daemon=True
    )
    with egl_without_display():
        child.start()
    try:
        problem = errors.get(timeout=FILM_TIMEOUT_S)
    except Exception:  # no answer: it died or hangs
        problem = f"the renderer gave no answer (exit code {child.exitcode})"
    finally:
        child.join(5.0)
        if child.is_alive():
            child.kill()
            child.join()
        errors.close()
    if problem is not None:
        raise RetouchError(f"cannot film the demonstration: {problem}")


def demo_cameras(config, cameras) -> tuple[str, ...]:
    """The simulated cameras that film the first run's demonstration: those of the console's
    ``CameraChoice`` (None: none). A USB camera cannot film a simulated past: left out."""
    if cameras is None:
        return ()
    from retouch_console.backend.runtime.cameras import resolve_choice

    sim, _ = resolve_choice(config.cameras, cameras, True)  # the demonstration is simulated
    devices = {name for name, _ in cameras.devices}
    return tuple(n for n in sim.names if n not in devices)


def record_first_demo(store, config, cameras=None) -> str | None:
    """A first run has something to show: the task's demonstration, recorded if it is missing,
    filmed by ``cameras`` (a runtime ``CameraChoice``; None: not filmed). Returns its name, or
    None when it was there already or could not be made (logged; the console starts without it).
    Frames that cannot be rendered are logged and the demonstration is kept without them."""
    try:
        from retouch_console.backend.tasks.demonstrator import DEMO_NAME, record_demonstration
    except ImportError:
        return None  # no demonstrator in this build
    if store.exists(DEMO_NAME):
        return None
    names = demo_cameras(config, cameras)
    filmed = f"; then its frames by {', '.join(names)} at {DEMO_CAMERA_RATE:g} Hz" if names else ""
    log.info(
        "recording the demonstration '%s' in the simulation (first run%s: up to a minute in all)",
        DEMO_NAME,
        filmed,
    )
    film = DemoFilm()
    try:
        name, *_ = record_demonstration(config, store, observer=film if names else None)
    except RetouchError as exc:
        log.warning("could not record the demonstration: %s", exc)
        return None
    if names and film.shots:
        from retouch_console.backend.store.camera_file import attach_cameras

        try:
            with tempfile.TemporaryDirectory(prefix="retouch-demo-cameras-") as side:
                path = Path(side) / "demo.cameras.h5"
                film_shots(names, film.shots, path)
                frames = attach_cameras(store.path(name), path)
            log.info("demonstration saved as '%s' with %d frames of each camera", name, frames)
            return name
        except (RetouchError, OSError) as exc:
            log.warning("the demonstration '%s' has no camera frames: %s", name, exc)
            return name
    log.info("demonstration saved as '%s'", name)
    return name
