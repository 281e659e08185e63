"""The command-line face of a fan-out: ``--workers N`` and ``--ray-address ADDR``."""

from __future__ import annotations

import argparse
import os

from retouch_console.backend.fanout.base import Fanout
from retouch_console.backend.fanout.opening import open_fanout
from retouch_console.errors import ConfigError

#: Most workers of a local Ray: a count past the cores of a large workstation is a typo.
MAX_WORKERS = 512


def worker_count(text: str) -> int:
    """An argparse type: ``--workers`` is a whole number in 1 .. :data:`MAX_WORKERS`."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
    if not 1 <= value <= MAX_WORKERS:
        raise argparse.ArgumentTypeError(f"{value} is not within 1 .. {MAX_WORKERS}")
    return value


def add_fanout_arguments(p: argparse.ArgumentParser, what: str) -> None:
    """``--workers N`` (a local Ray of N CPUs) and ``--ray-address ADDR`` (a running Ray
    cluster; default ``RAY_ADDRESS``): where ``what`` runs. Neither: serially."""
    p.add_argument(
        "--workers",
        type=worker_count,
        default=None,
        metavar="N",
        help=f"run {what} as tasks of a local Ray with N CPUs (pip install 'retouch-console[cluster]')",
    )
    p.add_argument(
        "--ray-address",
        default=os.environ.get("RAY_ADDRESS") or None,
        metavar="ADDR",
        help=f"run {what} on the running Ray cluster at ADDR (host:port or ray://host:port; "
        "default: RAY_ADDRESS)",
    )


def fanout_of_flags(workers: int | None, address: str | None) -> Fanout:
    """The fan-out the two flags ask for; one line when they ask for both."""
    if workers is not None and address:
        raise ConfigError(
            "--workers starts a local Ray; a cluster (--ray-address or RAY_ADDRESS) brings its own"
            " CPUs: give one of them"
        )
    return open_fanout(workers, address)
