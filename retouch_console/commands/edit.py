"""Time-domain editing from the command line (``docs/time-domain-editing.md``).

- ``retime NAME --profile "T0-T1:K,…"``: a new recording re-timed by a piecewise speed profile
  (parent-time intervals and their factors, ×1 elsewhere; smooth borders), printed as
  ``re-timed: saved 'NAME2'``;
- the segment options of ``retouch`` (``--segment T0-T1 [--edit-speed S] [--blend SEC]``), which
  edit one segment of a recording and splice it back (``retouched: saved 'NAME2'``).

Both refuse bad input before any work, with one ``error:`` line and exit status 2.

The speed checks of ``copy`` / ``retouch --speed k`` and ``speed-up`` live here too
(:func:`speed_limit_problem`): a recording's peak joint velocity × k is known before the run.
"""

from __future__ import annotations

import argparse
import math

import numpy as np

from retouch_console.errors import RefusedError


def add_segment_arguments(p: argparse.ArgumentParser) -> None:
    """``retouch``'s segment options (strings, checked by :func:`segment_command`)."""
    p.add_argument(
        "--segment", default=None, metavar="T0-T1", help="edit only this segment [s] and splice it back"
    )
    p.add_argument(
        "--edit-speed",
        default=None,
        metavar="S",
        help="replay the segment at ×S of the recording's timing (0.25..5; 0.5 = twice as slowly; default 1)",
    )
    p.add_argument(
        "--blend", default=None, metavar="SEC", help="α's ramp time at both ends of the segment (default 0.5)"
    )
    p.add_argument(
        "--pre-roll",
        default=None,
        metavar="SEC",
        help="context before the segment (default: the blend, >= 0.5)",
    )
    p.add_argument(
        "--post-roll",
        default=None,
        metavar="SEC",
        help="context after the segment (default: the blend, >= 0.5)",
    )


def _number(text: str | None, flag: str) -> float | None:
    if text is None:
        return None
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise RefusedError(f"{flag} '{text}' must be a number") from None
    if not math.isfinite(value):
        raise RefusedError(f"{flag} '{text}' must be a finite number")
    return value


def parse_segment(text: str) -> tuple[float, float]:
    """``"T0-T1"`` -> (t0, t1) [s]."""
    parts = str(text).split("-")
    if len(parts) != 2 or not all(p.strip() for p in parts):
        raise RefusedError(f"--segment '{text}' must look like T0-T1 (seconds, e.g. 12-17)")
    t0, t1 = (_number(p.strip(), "--segment") for p in parts)
    return t0, t1


def checked_alpha(alpha: float | str | None) -> float | None:
    """α in [0, 1] (None stays None: the configured α)."""
    if alpha is None:
        return None
    value = _number(str(alpha), "--alpha")
    if not 0.0 <= value <= 1.0:
        raise RefusedError(f"--alpha {alpha} must lie between 0 and 1")
    return value


def segment_command(args: argparse.Namespace, duration: float):
    """The ``SetSegment`` the flags ask for, checked against a recording of ``duration`` [s]
    (None without ``--segment``). Refuses everything the issue lists before any work."""
    from retouch_console.backend.edits.segment import DEFAULT_BLEND, Segment
    from retouch_console.backend.runtime import commands as c

    extra = [
        f for f in ("edit_speed", "blend", "pre_roll", "post_roll") if getattr(args, f, None) is not None
    ]
    if args.segment is None:
        if extra:
            raise RefusedError(f"--{extra[0].replace('_', '-')} needs --segment T0-T1")
        return None
    if getattr(args, "speed", 1.0) != 1.0:
        raise RefusedError("--segment plays the segment at --edit-speed; leave out --speed")
    t0, t1 = parse_segment(args.segment)
    speed = _number(args.edit_speed, "--edit-speed")
    blend = _number(args.blend, "--blend")
    segment = Segment(
        t0,
        t1,
        1.0 if speed is None else speed,
        DEFAULT_BLEND if blend is None else blend,
        _number(args.pre_roll, "--pre-roll"),
        _number(args.post_roll, "--post-roll"),
    )
    segment.check_within(duration)
    return c.SetSegment(
        segment.start, segment.end, segment.edit_speed, segment.blend, segment.pre_roll, segment.post_roll
    )


def velocity_limits(config) -> np.ndarray:
    """Each joint's velocity limit [rad/s] as the safety monitor trips on it: the lower of the
    joint's own (robot.toml ``[[joint]] velocity``) and ``[safety] velocity_limit``."""
    return np.minimum(config.velocity_limit, config.safety.velocity_limit)


def speed_limit_problem(recording, k: float, config) -> str | None:
    """What playing ``recording`` at ×``k`` would exceed (the joint, its velocity and its limit,
    in one line), or None: its command's and follower's velocities sped up by k against
    :func:`velocity_limits`. Known before a run, so checked before any work."""
    from retouch_console.backend.edits.speed_up import speed_limit_excess

    tracks = [recording.command.velocity]
    if "follower" in recording.units:
        tracks.append(recording.follower.velocity)
    # the factor it suggests leaves the share of the limit a scripted hand plans for: the
    # following arm overshoots what it is played
    headroom = config.safety.scripted_velocity_fraction
    return speed_limit_excess(tracks, k, velocity_limits(config), recording.joint_names, headroom)


def refuse_over_speed_limit(recording, k: float, config, name: str) -> None:
    """For a run that moves the robot (``copy``, ``retouch`` at ``--speed k``): a RefusedError
    when :func:`speed_limit_problem` finds a joint over its limit (the run would end in a safe
    stop part way)."""
    problem = speed_limit_problem(recording, k, config)
    if problem is not None:
        raise RefusedError(f"--speed {k:g}: '{name}' {problem}; nothing was run")


def warn_over_speed_limit(recording, k: float, config, name: str) -> str | None:
    """For ``speed-up`` (a file edit; nothing moves): the one warning line when playing the
    result would exceed a limit, or None. A warning, not a refusal: the sped-up file is still
    worth having (to export, to compare), and playing it is refused by the same check."""
    problem = speed_limit_problem(recording, k, config)
    if problem is None:
        return None
    return f"warning: '{name}' {problem}: playing the sped-up recording would trip the safety stop"


def register(subparsers: argparse._SubParsersAction) -> None:
    from retouch_console.commands.options import add_data_dir, add_no_progress

    p = subparsers.add_parser("retime", help="re-time a recording by a piecewise speed profile")
    p.add_argument("name", help="recording to re-time")
    p.add_argument(
        "--profile",
        required=True,
        metavar='"T0-T1:K,…"',
        help="parent-time intervals [s] and their speed factors, e.g. 0-5.5:4,7-9:1.5 (×1 elsewhere)",
    )
    p.add_argument(
        "--border",
        default=None,
        metavar="SEC",
        help="width of the smooth borders (default 0.25 s; at most the recording's duration)",
    )
    add_data_dir(p)
    add_no_progress(p)  # as every long edit takes it; re-timing draws no bar
    p.set_defaults(func=run_retime)


def run_retime(args: argparse.Namespace) -> int:
    from retouch_console.backend.edits.time_warp import DEFAULT_BORDER, SpeedProfile
    from retouch_console.backend.store import RecordingStore
    from retouch_console.backend.store.paths import check_name

    border = _number(args.border, "--border")
    if border is not None and border < 0:
        raise RefusedError(f"--border {args.border}: a width must be >= 0 s")
    profile = SpeedProfile.parse(args.profile, DEFAULT_BORDER if border is None else border)
    check_name(args.name)
    store = RecordingStore(args.data_dir, create=False)  # the recording must be there: so its folder
    info = store.info(args.name)
    if info.error:
        raise RefusedError(info.error)
    if border is not None and border > info.duration:
        raise RefusedError(
            f"--border {args.border}: wider than '{args.name}' ({info.duration:.2f} s); at most its duration"
        )
    profile.check_within(info.duration)
    name = store.retime(args.name, profile)
    print(f"re-timed: saved '{name}' ({store.info(name).duration:.2f} s, from {info.duration:.2f} s)")
    return 0
