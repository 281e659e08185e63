"""The command-line face of a fan-out: ``--workers N`` and ``--ray-address ADDR``."""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable

from retouch_console.backend.fanout.base import Fanout
from retouch_console.backend.fanout.opening import open_fanout
from retouch_console.errors import ConfigError


def add_fanout_arguments(p: argparse.ArgumentParser, what: str, workers: Callable[[str], int]) -> None:
    """``--workers N`` (a local Ray of N CPUs; ``workers`` parses N) and ``--ray-address ADDR``
    (a running Ray cluster; default ``RAY_ADDRESS``): where ``what`` runs. Neither: serially."""
    p.add_argument(
        "--workers",
        type=workers,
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
