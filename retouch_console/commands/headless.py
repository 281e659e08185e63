"""``retouch-console record / copy / retouch``: headless runs on the simulation with scripted hands.

``--leader/--follower/--editor PORT`` put a unit on a real arm (the others stay simulated); such a
run holds real time, and the operator moves the real arm (it has no scripted hand).

- ``record``: four-channel bilateral control; the leader's virtual hand follows a built-in script
  (``--script press|reach``); the take is saved to the store.
- ``copy NAME --speed k``: motion copying of a recording (sped up by k) with the follower; the
  follower's run is saved (its parent is NAME) unless ``--no-save``.
- ``retouch NAME --alpha a``: Motion ReTouch of a recording with follower and editor; the editor's
  hand may be pushed (``--push fx,fy,fz@t0-t1``, N and s of the recording); the follower's
  command values are saved as a new recording whose parent is NAME.

``--cameras`` records the robot's simulated cameras with every take (``--cameras scene,wrist``:
those), ``--camera NAME=DEVICE`` a USB camera (OpenCV: an index such as 0, or a path; a video
file plays as one); the frames go into the saved recording as ``/cameras/<cam>``.

Each prints a summary (saved name, tracking, simulated vs wall time) and a progress bar on runs
longer than a few seconds. Every flag and the recording's name are checked before anything is
loaded; the bar appears only once the run moves, so an error is never glued to it.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from retouch_console.backend.runtime.commands import Mode
from retouch_console.commands.terminal import terminal_text
from retouch_console.errors import ConfigError, RefusedError

PROGRESS_SECONDS = 3.0  # simulated runs longer than this get a progress bar


def _common(p: argparse.ArgumentParser) -> None:
    from retouch_console.commands.hw import add_unit_ports
    from retouch_console.commands.options import add_data_dir, add_no_progress, add_profile

    add_data_dir(p)
    add_unit_ports(p)
    p.add_argument(
        "--no-pace",
        action="store_true",
        help="with real units: run as fast as the bus allows (only for 'hw emulate --no-realtime')",
    )
    p.add_argument("--scene", default="desk", help="follower scene by name: desk (default) or tube")
    add_profile(p)
    add_no_progress(p)
    add_camera_arguments(p)


def add_camera_arguments(p: argparse.ArgumentParser, *, default_on: bool = False) -> None:
    """``--cameras [NAME,…]``, ``--camera NAME=DEVICE`` (and ``--no-cameras`` where they are on
    by default, as in the console)."""
    what = "record the simulated cameras" + (" (default in the console)" if default_on else "")
    p.add_argument(
        "--cameras",
        nargs="?",
        const="",
        default=None,
        metavar="NAME,...",
        help=f"{what}: all of robot.toml's [cameras], or those named",
    )
    p.add_argument(
        "--camera",
        action="append",
        default=[],
        metavar="NAME=DEVICE",
        help="a USB camera through OpenCV (DEVICE: an index such as 0, or a path); repeatable",
    )
    if default_on:
        p.add_argument("--no-cameras", action="store_true", help="record no cameras")


def camera_choice(args: argparse.Namespace, config, *, default_on: bool = False, real_follower: bool = False):
    """The ``CameraChoice`` the flags ask for (None: no cameras), checked before any work: unknown
    names, a bad ``NAME=DEVICE``, a device that gives no frame, OpenCV missing."""
    from retouch_console.backend.runtime.cameras import CameraChoice, resolve_choice

    if getattr(args, "no_cameras", False):
        if args.cameras is not None or args.camera:
            raise ConfigError("--no-cameras cannot go with --cameras or --camera")
        return None
    devices = []
    for text in args.camera:
        name, sep, device = text.partition("=")
        if not sep or not name.strip() or not device.strip():
            raise ConfigError(f"--camera {text}: must be NAME=DEVICE (e.g. wrist=0 or wrist=/dev/video2)")
        devices.append((name.strip(), device.strip()))
    if args.cameras is None and not devices and not default_on:
        return None
    if args.cameras is None:
        # on by default or given devices only: every simulated camera, unless the follower is real
        names = () if (devices and not default_on) or real_follower else None
    elif args.cameras.strip() == "":
        names = None
    else:
        names = tuple(n.strip() for n in args.cameras.split(",") if n.strip())
        if not names:
            raise ConfigError("--cameras: name at least one camera, or none for all")
    choice = CameraChoice(names, tuple(devices))
    resolve_choice(config.cameras, choice, not real_follower)
    if devices:
        from retouch_console.backend.plants.usb_camera import check_device, require_cv2

        require_cv2()
        for name, device in devices:
            check_device(name, device)
    return choice


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("record", help="record a bilateral take in the simulation, hand scripted")
    p.add_argument("--seconds", type=float, default=6.0, help="length of the take [s]")
    p.add_argument("--script", default="press", help="leader-hand script: press (default) or reach")
    from retouch_console.commands.options import add_seed

    add_seed(
        p,
        None,
        "the take's variation: encoder noise, the hand's path and timing, the tube's start"
        " (none: the nominal take)",
    )
    _common(p)
    p.set_defaults(func=run_record)

    from retouch_console.commands.batch import add_selection_arguments

    p = subparsers.add_parser("copy", help="motion-copy a recording with the simulated follower")
    p.add_argument("names", nargs="*", metavar="NAME", help="recording(s) to replay (several: one run each)")
    add_selection_arguments(p, "copy")
    _policy_option(p, "leads the follower instead of a recording (its own pace, its own length)")
    p.add_argument("--speed", type=float, default=1.0, help="speed-up factor k >= 1")
    p.add_argument("--no-save", action="store_true", help="do not save the follower's run")
    _common(p)
    p.set_defaults(func=run_copy)

    p = subparsers.add_parser("retouch", help="Motion ReTouch of a recording in the simulation")
    p.add_argument("names", nargs="*", metavar="NAME", help="recording(s) to edit (several: one run each)")
    add_selection_arguments(p, "retouch")
    _policy_option(p, "leads instead of a recording: the editor corrects what the policy does")
    p.add_argument(
        "--alpha", type=float, default=None, help="internal-division ratio 0..1 (default: [control])"
    )
    p.add_argument("--speed", type=float, default=1.0, help="speed-up factor k >= 1 applied first")
    p.add_argument(
        "--push",
        default=None,
        help="editor-hand push fx,fy,fz@t0-t1 [N, s], e.g. 0,3,0@1.0-2.0 (at most [virtual_hand]"
        " max_push N for max_push_seconds s)",
    )
    from retouch_console.commands.edit import add_segment_arguments

    add_segment_arguments(p)
    _common(p)
    p.set_defaults(func=run_retouch)


def _policy_option(p: argparse.ArgumentParser, what: str) -> None:
    p.add_argument(
        "--policy", type=Path, default=None, metavar="POLICY", help=f"a trained policy folder: it {what}"
    )


def parse_push(text: str | None, hand=None) -> tuple[np.ndarray, float, float] | None:
    """``fx,fy,fz@t0-t1`` -> (force [N] (3,), t0 [s], t1 [s]); None stays None. ``hand``: the
    robot's ``HandGains`` (None: the configured robot's), whose ``max_push`` [N] bounds the
    force's magnitude and ``max_push_seconds`` [s] the window, as for the console's push pad."""
    if text is None:
        return None
    try:
        force_text, window = text.split("@")
        force = np.array([float(v) for v in force_text.split(",")])
        t0, t1 = (float(v) for v in window.split("-"))
    except ValueError:
        raise ConfigError(f"--push '{text}' must look like fx,fy,fz@t0-t1 (e.g. 0,3,0@1.0-2.0)") from None
    if force.shape != (3,) or not np.all(np.isfinite(force)) or not math.isfinite(t1) or not t1 > t0 >= 0:
        raise ConfigError(f"--push '{text}': three finite force components and 0 <= t0 < t1")
    if hand is None:
        from retouch_console.robot import load_robot

        hand = load_robot().virtual_hand
    magnitude = float(np.linalg.norm(force))
    if magnitude > hand.max_push:
        raise ConfigError(
            f"--push '{text}': a push of {magnitude:.4g} N is more than a hand may push"
            f" ({hand.max_push:g} N, [virtual_hand] max_push)"
        )
    if t1 - t0 > hand.max_push_seconds:
        raise ConfigError(
            f"--push '{text}': a push of {t1 - t0:g} s is longer than one press may hold"
            f" ({hand.max_push_seconds:g} s, [virtual_hand] max_push_seconds)"
        )
    return force, t0, t1


def check_speed(speed: float) -> float:
    """``--speed``: a finite factor > 0 (< 1 slows down), by the edits' one check of a speed
    factor; a ConfigError naming the option otherwise."""
    from retouch_console.backend.edits.time_warp import check_factor

    try:
        return check_factor(speed)
    except RefusedError as exc:
        raise ConfigError(f"--speed {speed:g}: {exc}") from None


class _Bar:
    """A tqdm bar over simulated seconds, only for runs longer than a few seconds; it appears
    with the first progress past zero (nothing is drawn for a run that fails while starting)."""

    def __init__(self, total: float, label: str, enabled: bool) -> None:
        self.bar = None
        self.total, self.label = total, label
        self.enabled = enabled and total > PROGRESS_SECONDS

    def __call__(self, done: float, total: float) -> None:
        if self.bar is None and self.enabled and done > 0:
            from tqdm import tqdm

            self.bar = tqdm(
                total=round(self.total, 2), desc=self.label, unit="s", file=sys.stderr, leave=False
            )
        if self.bar is not None:
            self.bar.update(round(done, 2) - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _print_summary(summary, store, what: str, engine=None) -> None:
    joints = " ".join(f"{v:.4f}" for v in summary.tracking_rms)
    if summary.name:
        duration = getattr(store.info(summary.name), "duration", None)
        extra = f" ({duration:.2f} s)" if duration else ""
        print(f"{summary.operation}: saved '{summary.name}'{extra}")
    else:
        print(f"{summary.operation}: not saved")
    for line in getattr(engine, "camera_lines", ()):
        print(line)
    print(f"{what} rms per joint [rad]: {joints}")
    print(
        f"simulated {summary.simulated:.2f} s ({summary.motion:.2f} s of motion) "
        f"in {summary.wall:.2f} s wall: {summary.realtime_factor:.1f}x real time"
    )
    if summary.safety:
        print(f"safe stop: {summary.safety}")


def _open_hardware(config, args: argparse.Namespace, units: tuple[str, ...], command: str) -> dict:
    """The real arms the flags name, among the run's ``units`` (checked before any is opened)."""
    from retouch_console.backend.plants.hardware_arm import open_hardware_units
    from retouch_console.commands.hw import unit_ports

    ports = {u: port for u, port in unit_ports(args).items() if port}
    unused = [u for u in ports if u not in units]
    if unused:
        raise ConfigError(
            f"{command} does not use the {' and '.join(unused)}: leave out --{' --'.join(unused)}"
        )
    return open_hardware_units(config, ports)


def _close(hardware: dict) -> None:
    for unit in hardware.values():
        unit.close()


def _close_run(engine, hardware: dict) -> None:
    """The camera process (its last take's frames are in the file by now), then the real arms."""
    from retouch_console.backend.runtime.headless import close_cameras

    try:
        if engine is not None:
            problem = close_cameras(engine)
            if problem is not None:
                print(problem, file=sys.stderr)
    finally:
        _close(hardware)


def _store(args, *, create: bool = True):
    from retouch_console.backend.store import RecordingStore

    return RecordingStore(args.data_dir, create=create)


def run_record(args: argparse.Namespace) -> int:
    from retouch_console.backend.runtime.headless import SCRIPTS, make_engine, record_take, script_for
    from retouch_console.robot import load_robot

    if not (math.isfinite(args.seconds) and args.seconds > 0):
        raise ConfigError(f"--seconds {args.seconds:g}: a take needs a duration > 0 s")
    if args.script not in SCRIPTS:
        raise ConfigError(f"--script {args.script}: unknown hand script (known: {', '.join(SCRIPTS)})")
    from retouch_console.backend.tasks.takes import draw_variation, varied_scene, varied_script, vary_encoders
    from retouch_console.backend.tasks.task_config import load_take_bounds
    from retouch_console.commands.hw import unit_ports
    from retouch_console.commands.options import check_profile_flag

    config = load_robot()
    check_profile_flag(config, args.profile)
    scene = varied_scene(args.scene, None)  # an unknown scene is refused before any work
    bounds = variation = None
    if args.seed is not None:
        bounds = load_take_bounds()
        variation = draw_variation(args.seed, bounds, len(SCRIPTS[args.script][0]))
        scene = varied_scene(args.scene, variation)
    cameras = camera_choice(args, config, real_follower=bool(unit_ports(args).get("follower")))
    store = _store(args)
    store.check_writable()
    units = ("leader", "follower")
    hardware = _open_hardware(config, args, units, "record")
    bar = engine = None
    try:
        engine = make_engine(
            config,
            store,
            units,
            profile=args.profile,
            scene=scene,
            seed=args.seed,
            hardware=hardware,
            cameras=cameras,
        )
        vary_encoders(engine, variation)
        leader = engine.arms["leader"]
        script = None
        if "leader" not in hardware:
            # The scripted hand plans each joint up to a share of the limit the safety monitor trips at.
            limit = np.minimum(config.velocity_limit, config.safety.velocity_limit)
            arm = [i for i in range(config.n_joints) if i != config.gripper_index]
            planned = dict(
                jacobian=leader.hand_jacobian()[:3, arm],
                velocity_limit=limit[arm] * config.safety.scripted_velocity_fraction,
            )
            start = leader.hand_pose()[0]
            if variation is None:
                script = script_for(args.script, start, args.seconds, **planned)
            else:
                script = varied_script(args.script, start, args.seconds, variation, bounds=bounds, **planned)
        if "leader" in hardware:
            print(f"the leader is a real arm: move it by hand for {args.seconds:g} s", flush=True)
        if variation is None:
            print("seed: none (the nominal take; --seed N varies it)", flush=True)
        else:
            print(variation.describe(args.scene), flush=True)
        bar = _Bar(args.seconds, "record", not args.no_progress)
        summary = record_take(engine, script, args.seconds, bar, paced=False if args.no_pace else None)
    finally:
        if bar is not None:
            bar.close()
        _close_run(engine, hardware)
    _print_summary(summary, store, "leader-follower distance", engine)
    return 1 if summary.safety else 0


def _replay(args: argparse.Namespace, mode: Mode) -> int:
    from retouch_console.backend.runtime.headless import make_engine, replay
    from retouch_console.backend.store.paths import check_name
    from retouch_console.backend.tasks.scenes import scene_named
    from retouch_console.commands.edit import checked_alpha, segment_command
    from retouch_console.commands.hw import unit_ports
    from retouch_console.commands.options import check_profile_flag
    from retouch_console.robot import load_robot

    # every refusal that needs no recording comes before any loading
    if (args.name is None) == (args.policy is None):
        raise ConfigError("give the recording NAME or --policy POLICY (one of them)")
    if args.policy is None:
        check_name(args.name)
    elif args.speed != 1.0 or getattr(args, "segment", None) is not None:
        raise ConfigError("--policy leads at its own pace over its whole run: leave out --speed, --segment")
    check_speed(args.speed)
    alpha = checked_alpha(getattr(args, "alpha", None))
    config = load_robot()
    push = parse_push(getattr(args, "push", None), config.virtual_hand)
    check_profile_flag(config, args.profile)
    cameras = camera_choice(args, config, real_follower=bool(unit_ports(args).get("follower")))
    store = _store(args, create=False)  # the recording must be there, so must its folder
    units = ("follower",) if mode == Mode.PLAY else ("follower", "editor")
    save = mode == Mode.RETOUCH or not args.no_save
    if save:
        store.check_writable()
    segment = None
    if args.policy is not None:
        from retouch_console.backend.learn.policy_leader import open_policy

        lead = open_policy(args.policy, config)
        name, duration = lead.name, lead.duration
    else:
        info = store.info(args.name)
        if info.error is None:  # else load says what is wrong
            # a run at --speed k records the recording's duration / k: bounded as an edit's result
            store.check_edit_size(info, info.duration / args.speed, f"--speed {args.speed:g}")
        lead = store.load(args.name, config.joint_names)
        name, duration = args.name, lead.duration
        # its peak velocities × k against the safety limit: a run that would trip it is not started
        from retouch_console.commands.edit import refuse_over_speed_limit

        refuse_over_speed_limit(lead, args.speed, config, args.name)
        # then the segment against the recording
        segment = segment_command(args, lead.duration) if mode == Mode.RETOUCH else None
    if push is not None and push[1] > duration:
        raise ConfigError(
            f"--push window {push[1]:g}-{push[2]:g} s lies beyond '{terminal_text(name)}' ({duration:.2f} s)"
        )
    if cameras is not None and not save:
        raise ConfigError("--cameras with --no-save: the cameras' frames would have no recording to go into")
    hardware = _open_hardware(config, args, units, "copy" if mode == Mode.PLAY else "retouch")
    bar = engine = None
    try:
        engine = make_engine(
            config, store, units, profile=args.profile, scene=scene_named(args.scene), save_play=save,
            hardware=hardware, cameras=cameras,
        )
        played = duration / max(args.speed, 1.0)
        if segment is not None:
            played = (min(segment.end + 2, duration) - max(segment.start - 2, 0)) / segment.edit_speed
        total = config.safety.ease_in_seconds + played
        bar = _Bar(total, "copy" if mode == Mode.PLAY else "retouch", not args.no_progress)
        summary = replay(
            engine,
            mode,
            lead,
            name,
            speed=args.speed,
            alpha=alpha,
            push=push,
            progress=bar,
            paced=False if args.no_pace else None,
            segment=segment,
        )
    finally:
        if bar is not None:
            bar.close()
        _close_run(engine, hardware)
    _print_summary(summary, store, "follower tracking", engine)
    return 1 if summary.safety else 0


def run_copy(args: argparse.Namespace) -> int:
    return _one_or_batch(args, copy_one, "copy")


def run_retouch(args: argparse.Namespace) -> int:
    return _one_or_batch(args, retouch_one, "retouch")


def copy_one(args: argparse.Namespace, name: str | None) -> int:
    """``copy`` of one recording (or of ``--policy`` when ``name`` is None)."""
    args.name = name
    return _replay(args, Mode.PLAY)


def retouch_one(args: argparse.Namespace, name: str | None) -> int:
    """``retouch`` of one recording (or of ``--policy`` when ``name`` is None)."""
    args.name = name
    return _replay(args, Mode.RETOUCH)


def _one_or_batch(args: argparse.Namespace, one, verb: str) -> int:
    """One recording (or the policy) as before; several, a tag or fan-out flags: a batch."""
    from retouch_console.commands.batch import is_batch, run_batch

    names = list(args.names)
    if args.policy is not None or not is_batch(args, names):
        if len(names) > 1:
            raise ConfigError("--policy leads one run: give no recording NAME with it")
        return one(args, names[0] if names else None)
    return run_batch(args, names, one, verb)
