"""Recordings from the command line: ``list``, ``inspect``, ``recover``, ``speed-up``,
``export-csv`` and ``import-csv``. Each takes ``--data-dir`` (else ``RETOUCH_DATA_DIR``, else the
default folder); a bad file or name ends as one ``error:`` line with exit status 2.

No command here creates the data folder but ``import-csv``, and that one only once the CSV has
been read and checked: a folder named by flag or environment that does not exist is an error; the
default one not made yet holds no recordings. ``inspect`` also takes the path of a file anywhere.
Every file named is looked at with ``stat`` first: a FIFO or a device is refused, never opened.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.files import regular_file
from retouch_console.backend.store.info import LIST_HEADER, list_line, summary_lines
from retouch_console.backend.store.paths import DATA_DIR_ENV, SUFFIX, check_name, resolve_data_dir
from retouch_console.commands.options import add_data_dir, add_force, add_robot
from retouch_console.commands.terminal import terminal_text
from retouch_console.errors import ConfigError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("list", help="list the recordings in the data folder (metadata only)")
    add_data_dir(p)
    p.set_defaults(func=run_list)

    p = subparsers.add_parser("inspect", help="validate one recording and print its summary")
    p.add_argument("name", help="recording name (the file's name without .h5), or the path of a .h5 file")
    add_data_dir(p)
    p.set_defaults(func=run_inspect)

    p = subparsers.add_parser("recover", help="save interrupted takes as recordings marked incomplete")
    add_data_dir(p)
    p.set_defaults(func=run_recover)

    p = subparsers.add_parser("speed-up", help="make a new recording played k times faster")
    p.add_argument("names", nargs="*", metavar="NAME", help="recording(s) to speed up (left unchanged)")
    p.add_argument("k", type=float, help="speed factor, e.g. 3 (non-integer k resamples)")
    from retouch_console.commands.batch import add_selection_arguments

    add_selection_arguments(p, "speed up")
    add_data_dir(p)
    p.set_defaults(func=run_speed_up)

    p = subparsers.add_parser("export-csv", help="write a recording as CSV (one row per tick)")
    p.add_argument("name", help="recording name")
    p.add_argument("output", nargs="?", help="CSV file to write (default: NAME.csv here)")
    add_force(p, "the CSV and its sidecar if they exist")
    add_data_dir(p)
    p.set_defaults(func=run_export_csv)

    p = subparsers.add_parser("import-csv", help="import a CSV (columns as export-csv writes) as a recording")
    p.add_argument("file", help="CSV file")
    p.add_argument("--name", default=None, help="recording name (default: from the file's name)")
    p.add_argument(
        "--rate",
        type=float,
        default=None,
        help="control rate [Hz] (default: the sidecar's, else from the time column)",
    )
    add_robot(p, None, "robot folder name the data is from (default: the sidecar's, else unknown)")
    p.add_argument("--backend", default=None, choices=["simulation", "hardware", "unknown"])
    p.add_argument("--controller", default=None, help="controller that recorded it")
    add_data_dir(p)
    p.set_defaults(func=run_import_csv)


def _open(args: argparse.Namespace, *, create: bool = True) -> RecordingStore:
    store = RecordingStore(args.data_dir, create=create)
    for name in store.recovered:
        print(f"recovered an interrupted take as '{name}' (marked incomplete)", file=sys.stderr)
    for problem in store.problems:
        print(terminal_text(f"warning: {problem}"), file=sys.stderr)
    return store


def _named_folder(args: argparse.Namespace) -> bool:
    """True when the user named the data folder (flag or environment), not the default."""
    return bool(args.data_dir or os.environ.get(DATA_DIR_ENV))


def run_list(args: argparse.Namespace) -> int:
    root = resolve_data_dir(args.data_dir)
    if not root.exists() and not _named_folder(args):
        print(f"0 recordings in {root} (the folder is made with the first recording)")
        return 0
    store = _open(args, create=False)
    infos = store.list()
    if infos:
        print(LIST_HEADER)
        for info in infos:
            print(terminal_text(list_line(info)))
    bad = sum(info.error is not None for info in infos)
    print(f"{len(infos)} recordings in {store.root}" + (f", {bad} unreadable" if bad else ""))
    return 0


def run_inspect(args: argparse.Namespace) -> int:
    for line in _inspect_lines(args):
        print(terminal_text(line))
    return 0


def _inspect_lines(args: argparse.Namespace) -> list[str]:
    """The summary of a recording by name, or of a file by path (inside the data folder or not)."""
    from retouch_console.backend.store.h5file import read_h5

    text = args.name
    looks_like_path = os.sep in text or (text.endswith(SUFFIX) and Path(text).is_file())
    if not looks_like_path:
        check_name(text)  # a bad name is refused before the folder is opened
        return _open(args, create=False).inspect(text)
    path = Path(text).expanduser()
    if path.is_dir():  # a policy's folder (train): what it is and what it was trained on
        from retouch_console.backend.learn.policy_folder import summary_lines as policy_lines

        return policy_lines(path)
    regular_file(path)  # a FIFO would block the read for ever
    return summary_lines(read_h5(path, path.stem), path)


def run_recover(args: argparse.Namespace) -> int:
    root = resolve_data_dir(args.data_dir)
    if not root.exists() and not _named_folder(args):
        print(f"0 take(s) recovered in {root} (the folder is made with the first recording)")
        return 0
    store = RecordingStore(args.data_dir, recover=False, create=False)
    names = store.recover()
    for name in names:
        print(f"recovered '{name}' (marked incomplete)")
    for problem in store.problems:
        print(terminal_text(f"warning: {problem}"), file=sys.stderr)
    print(f"{len(names)} take(s) recovered in {store.root}")
    return 1 if store.problems else 0


def run_speed_up(args: argparse.Namespace) -> int:
    from retouch_console.backend.edits.speed_up import check_factor
    from retouch_console.commands.batch import is_batch, run_batch

    check_factor(args.k)
    if not args.names and args.tag is None:
        raise ConfigError("give the recording NAME (or several, or --tag TAG)")
    if is_batch(args, args.names):
        return run_batch(args, list(args.names), speed_up_one, "speed-up")
    return speed_up_one(args, args.names[0])


def speed_up_one(args: argparse.Namespace, name: str) -> int:
    """``speed-up`` of one recording."""
    from retouch_console.backend.edits.speed_up import check_factor
    from retouch_console.commands.edit import warn_over_speed_limit
    from retouch_console.robot import load_robot

    args.name = name
    check_name(args.name)
    check_factor(args.k)
    store = _open(args, create=False)
    config = load_robot()
    name = store.speed_up(args.name, args.k)  # its size is checked first
    warning = warn_over_speed_limit(store.load(args.name, config.joint_names), args.k, config, args.name)
    if warning is not None:  # the file is worth having; playing it is refused by the same check
        print(terminal_text(warning), file=sys.stderr)
    print(f"wrote '{name}' (×{args.k:g} of '{args.name}')")
    return 0


def run_export_csv(args: argparse.Namespace) -> int:
    from retouch_console.backend.store.csv_io import sidecar_path

    check_name(args.name)
    out = _open(args, create=False).export_csv(args.name, args.output or f"{args.name}.csv", force=args.force)
    print(f"wrote {out} and {sidecar_path(out)}")
    return 0


def run_import_csv(args: argparse.Namespace) -> int:
    from retouch_console.backend.store.store import read_csv_file

    if args.name is not None:
        check_name(args.name)
    meta = {"rate": args.rate, "robot": args.robot, "backend": args.backend, "controller": args.controller}
    rec = read_csv_file(args.file, **meta)  # read and checked before the data folder is made
    name = _open(args).save_imported(rec, args.file, args.name)
    print(f"imported {args.file} as '{name}'")
    return 0
