"""Batch edits: ``copy``, ``retouch`` and ``speed-up`` of several recordings at once.

``NAME [NAME ...]`` and/or ``--tag TAG`` (every recording of the Library with that tag) choose
the recordings; each is one call of a fan-out (``--workers N``, ``--ray-address ADDR``; serial
without them) that runs the single-recording command on it and saves its result in the data
folder as that command does (atomically, with its lineage; a cluster's workers need the data
folder at the same path). Each run's lines are printed in the recordings' order, under a line
naming the recording, whatever order they finished in; one refused recording is its own
``error:`` line and the others go on. The exit status is the worst of the runs'.
"""

from __future__ import annotations

import argparse
import contextlib
import copy
import io
import sys
from collections.abc import Callable

from retouch_console.commands.terminal import terminal_text
from retouch_console.errors import ConfigError, RetouchError


def add_selection_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """``--tag TAG`` and the fan-out flags (the names are the command's own positional)."""
    from retouch_console.commands.options import add_fanout

    p.add_argument(
        "--tag", default=None, metavar="TAG", help=f"also {what} every recording of the Library tagged TAG"
    )
    add_fanout(p, "the recordings' runs (several recordings)")


def chosen(args: argparse.Namespace, names: list[str]) -> list[str]:
    """The recordings ``names`` and ``--tag`` choose, each once, in the order given (the tag's in
    the Library's order after them); one line when they choose none."""
    from retouch_console.backend.store import RecordingStore
    from retouch_console.backend.store.paths import check_name

    for name in names:
        check_name(name)
    out = list(dict.fromkeys(names))
    if args.tag is not None:
        store = RecordingStore(args.data_dir, create=False)
        tagged = [i.name for i in store.list() if i.meta is not None and args.tag in i.meta.tags]
        if not tagged:
            raise ConfigError(f"--tag {terminal_text(args.tag)}: no recording of {store.root} has that tag")
        out.extend(n for n in tagged if n not in out)
    return out


def is_batch(args: argparse.Namespace, names: list[str]) -> bool:
    """Several recordings, a tag, or fan-out flags: the batch path."""
    return len(names) > 1 or args.tag is not None or args.workers is not None or bool(args.ray_address)


def run_batch(
    args: argparse.Namespace, names: list[str], one: Callable[[argparse.Namespace, str], int], verb: str
) -> int:
    """``one(args, name)`` for every chosen recording on the fan-out the flags ask for."""
    from retouch_console.commands.options import fanout_of

    chosen_names = chosen(args, names)
    if any(getattr(args, unit, None) for unit in ("leader", "follower", "editor")):
        raise ConfigError(f"{verb} of several recordings runs on the simulation: leave out the unit ports")
    if getattr(args, "camera", None):
        raise ConfigError(f"{verb} of several recordings: a USB camera cannot be in several runs at once")
    worst = 0
    from retouch_console.backend.fanout import SerialFanout

    with fanout_of(args) as fanout:
        if not isinstance(fanout, SerialFanout):  # as evaluate says where its trials run
            print(f"workers: {fanout.describe()}")
        calls = [(one, args, name) for name in chosen_names]
        # no retry: a run whose worker died after it saved would save its result twice
        for index, (status, text) in fanout.in_order(captured_run, calls, retry=False):
            print(f"== {terminal_text(chosen_names[index])}")
            sys.stdout.write(text)
            worst = max(worst, status)
    done = "all" if worst == 0 else "not all"
    print(f"{verb}: {len(chosen_names)} recording(s), {done} done")
    return worst


def captured_run(one: Callable[[argparse.Namespace, str], int], args: argparse.Namespace, name: str):
    """``one`` on ``name`` with its output captured: ``(exit status, its lines)``; a refusal is
    its ``error:`` line and status 2, as the command alone would end."""
    single = copy.copy(args)
    single.no_progress = True  # a worker's bar would reach no terminal
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        try:
            status = int(one(single, name) or 0)
        except RetouchError as exc:
            print(terminal_text(f"error: {exc}"))
            status = 2
    return status, out.getvalue()
