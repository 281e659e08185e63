"""Dataset exports for imitation learning: ``export-aloha`` (ACT's HDF5 episodes) and
``export-lerobot`` (a LeRobot dataset, through LeRobot's own API). Both resample to ``--fps``
anti-aliased, skip incomplete takes unless ``--include-incomplete`` and offer the bilateral
layout (``--layout bilateral``); see ``docs/recording-format.md``, "Datasets for imitation
learning"."""

from __future__ import annotations

import argparse
import sys

from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.episodes import INCOMPLETE, LAYOUTS, NOT_ACCEPTED
from retouch_console.backend.store.paths import check_name
from retouch_console.commands.options import add_data_dir, add_force


def _common_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("names", nargs="+", metavar="NAME", help="recordings, one episode each, in this order")
    p.add_argument("--out", required=True, metavar="DIR", help="folder to write the dataset into")
    p.add_argument(
        "--fps",
        type=float,
        default=None,
        help="sample rate of the dataset [Hz], at most the recordings' (default: their common rate);"
        " low-passed before sampling, so nothing above fps/2 aliases in",
    )
    p.add_argument(
        "--accepted-only",
        action="store_true",
        help="keep only recordings labelled accepted (unlabelled: a complete take whose outcome is success)",
    )
    p.add_argument(
        "--include-incomplete",
        action="store_true",
        help="keep incomplete takes (cut short by a safe stop, a fault or a crash), skipped by default",
    )
    p.add_argument(
        "--layout",
        choices=LAYOUTS,
        default="joint",
        help="joint (default): state = the follower's angle, action = the command angle; bilateral"
        " (Bi-ACT): state = the follower's angle, velocity, torque, action = the command's (3 x joints)",
    )
    add_data_dir(p)


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "export-aloha", help="write recordings as ALOHA/ACT episodes (episode_0.hdf5 …, float32)"
    )
    _common_arguments(p)
    add_force(p, "the episode files already in DIR")
    p.add_argument(
        "--pad-state",
        type=int,
        default=None,
        metavar="N",
        help="zero-pad qpos, qvel and action to N columns (ACT's model is built for 14); the real"
        " width is in the files' attributes",
    )
    p.add_argument(
        "--equal-length",
        action="store_true",
        help="lengthen every episode to the longest by holding its last sample, marked in /is_pad"
        " (ACT stacks and batches episodes of one length)",
    )
    p.set_defaults(func=run_export_aloha)

    p = subparsers.add_parser(
        "export-lerobot",
        help="write recordings as a LeRobot dataset through LeRobot's API (extra: retouch-console[lerobot])",
    )
    _common_arguments(p)
    p.add_argument("--task", default=None, help="the task text of every frame (LeRobot's 'task')")
    p.add_argument("--repo-id", default=None, help="the dataset's repo id (default: local/<DIR's name>)")
    p.add_argument(
        "--images", action="store_true", help="store camera frames as PNG images (lossless) instead of videos"
    )
    p.set_defaults(func=run_export_lerobot)


def _store(args: argparse.Namespace) -> RecordingStore:
    """The store, opened only after the names are checked, never created (the recordings must be
    there), with ``--out`` checked to lie outside it (an export never writes among its files)."""
    for name in args.names:
        check_name(name)
    store = RecordingStore(args.data_dir, create=False)
    store.check_outside(args.out, "--out")
    for problem in store.problems:
        print(f"warning: {problem}", file=sys.stderr)
    return store


def _report_skipped(skipped: dict[str, str]) -> None:
    """Each recording left out as not accepted, one line each; the incomplete ones in one line."""
    for name, why in skipped.items():
        if why == NOT_ACCEPTED:
            print(f"skipped '{name}' (not labelled accepted)")
    incomplete = [f"'{name}'" for name, why in skipped.items() if why == INCOMPLETE]
    if incomplete:
        print(
            f"skipped {len(incomplete)} incomplete take(s), cut short by a safe stop, a fault or a crash:"
            f" {', '.join(incomplete)} (--include-incomplete keeps them)"
        )


def _common(args: argparse.Namespace) -> dict:
    """The options both exports take, by their keywords."""
    return {
        "fps": args.fps,
        "accepted_only": args.accepted_only,
        "include_incomplete": args.include_incomplete,
        "layout": args.layout,
    }


def run_export_aloha(args: argparse.Namespace) -> int:
    from retouch_console.backend.store.export_aloha import export_aloha

    written, skipped = export_aloha(
        _store(args), args.names, args.out, **_common(args),
        force=args.force, pad_state=args.pad_state, equal_length=args.equal_length,
    )  # fmt: skip
    _report_skipped(skipped)
    for name, path in written:
        print(f"wrote {path} from '{name}'")
    return 0


def run_export_lerobot(args: argparse.Namespace) -> int:
    from retouch_console.backend.store.export_lerobot import export_lerobot

    dataset, skipped = export_lerobot(
        _store(args), args.names, args.out, **_common(args),
        task=args.task, repo_id=args.repo_id, videos=not args.images,
    )  # fmt: skip
    _report_skipped(skipped)
    print(
        f"wrote {dataset.meta.total_episodes} episode(s), {dataset.meta.total_frames} frames at"
        f" {dataset.fps} fps into {args.out}"
    )
    return 0
