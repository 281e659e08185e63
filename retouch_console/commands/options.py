"""The flags several sub-commands share, each defined once here so it means the same everywhere,
and the parser that turns every bad flag into one ``error:`` line with exit status 2.

- ``--data-dir DIR``: the folder of recordings (:func:`add_data_dir`);
- ``--no-progress``: no progress bar on a long run (:func:`add_no_progress`);
- ``--seed N``: the seed of what the command randomizes, 0 .. 2**32 − 1 (:func:`add_seed`);
- ``--force``: replace files of the user's that the output would overwrite, never the store's
  (:func:`add_force`);
- ``--robot NAME``: the robot folder (:func:`add_robot`);
- ``--profile NAME|PATH``: the nominal-model plant profile, checked before anything starts
  (:func:`add_profile`, :func:`check_profile_flag`);
- ``--workers N`` / ``--ray-address ADDR``: independent work as Ray tasks (:func:`add_fanout`,
  :func:`fanout_of`).

Counts (``--trials``, ``--demos``, ``--cycles``) are whole numbers within stated bounds
(:func:`count`); register values are bytes (:func:`byte`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from retouch_console.errors import ConfigError

#: Seeds are numpy's: 32-bit unsigned.
SEED_MAX = 2**32 - 1


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors (an unknown flag, a value of the wrong type, one out of
    bounds) are a ConfigError: the entry point prints it as one ``error:`` line, exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise ConfigError(f"{message} (see '{self.prog} --help')")


def count(low: int, high: int) -> Callable[[str], int]:
    """An argparse type: a whole number in ``low .. high`` (a count: a huge one is a mistake)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"'{text}' is not a whole number") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is not within {low} .. {high}")
        return value

    parse.__name__ = "count"
    return parse


#: A one-byte servo register's value.
byte = count(0, 255)


def seed(text: str) -> int:
    """An argparse type: a seed, 0 .. :data:`SEED_MAX`."""
    return count(0, SEED_MAX)(text)


def add_data_dir(p: argparse.ArgumentParser) -> None:
    """``--data-dir DIR`` (the store's own definition)."""
    from retouch_console.backend.store import add_data_dir_argument

    add_data_dir_argument(p)


def add_no_progress(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def add_seed(p: argparse.ArgumentParser, default: int | None, what: str) -> None:
    """``--seed N``: ``what`` it seeds, e.g. "the encoders' noise"."""
    shown = "" if default is None else f"; default {default}"
    p.add_argument(
        "--seed", type=seed, default=default, metavar="N", help=f"seed of {what} (0 .. 2**32-1{shown})"
    )


def add_force(p: argparse.ArgumentParser, what: str) -> None:
    """``--force``: replace ``what`` (the user's files; the store's files are never replaced)."""
    p.add_argument(
        "--force", action="store_true", help=f"replace {what} (never a file of the data folder)"
    )


def add_robot(p: argparse.ArgumentParser, default: str | None = "crane_x7", help: str | None = None) -> None:
    """``--robot NAME``: a robot folder's name (``robots/NAME/robot.toml``)."""
    p.add_argument(
        "--robot", default=default, metavar="NAME", help=help or f"robot folder name (default {default})"
    )


def add_profile(p: argparse.ArgumentParser) -> None:
    """``--profile NAME|PATH``: the controller's nominal model (checked by :func:`check_profile_flag`)."""
    p.add_argument(
        "--profile",
        default=None,
        metavar="NAME|PATH",
        help="nominal-model profile, a name or a .toml path (default: robot.toml's [control].profile)",
    )


def check_profile_flag(config, profile: str | None) -> None:
    """Refuse a ``--profile`` that is not a readable plant profile of ``config``'s robot, before
    anything starts (the loop process would otherwise find out seconds later, or block on a FIFO)."""
    if profile is None:
        return
    from retouch_console.backend.identify.profile_file import check_profile

    try:
        check_profile(config, profile)
    except ConfigError as exc:
        text = str(exc).removeprefix(f"{profile}: ")  # the path once, when it is what was given
        raise ConfigError(f"--profile {profile}: {text}") from None



def add_fanout(p: argparse.ArgumentParser, what: str) -> None:
    """``--workers N`` / ``--ray-address ADDR``: where ``what`` runs (the fan-out room's own
    definition; :func:`fanout_of` opens what they ask for)."""
    from retouch_console.backend.fanout import add_fanout_arguments

    add_fanout_arguments(p, what)


def fanout_of(args: argparse.Namespace):
    """The fan-out ``--workers`` / ``--ray-address`` ask for (serial for neither); a context
    manager that stops what it started."""
    from retouch_console.backend.fanout import fanout_of_flags

    return fanout_of_flags(args.workers, args.ray_address)

