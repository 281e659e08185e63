"""The one entry point: ``retouch-console [COMMAND]``.

Each command lives in its own module under :mod:`retouch_console.commands` and exposes
``register(subparsers)``, which adds its sub-parser and sets ``func`` (taking the parsed args,
returning an exit status). A :class:`RetouchError` anywhere, a bad flag included, ends as one
``error:`` line, exit 2.
Output piped into a reader that stops early (``| head``) ends quietly, as a C tool's would.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from retouch_console import __version__
from retouch_console.commands.options import Parser
from retouch_console.commands.terminal import terminal_text
from retouch_console.errors import RetouchError

# One module per job; each registers its own sub-commands. The first is the default.
COMMAND_MODULES = [
    "retouch_console.commands.console",
    "retouch_console.commands.demo",
    "retouch_console.commands.info",
    "retouch_console.commands.bench",
    "retouch_console.commands.recordings",
    "retouch_console.commands.export",
    "retouch_console.commands.hw",
    "retouch_console.commands.headless",
    "retouch_console.commands.edit",
    "retouch_console.commands.evaluate",
    "retouch_console.commands.identify",
    "retouch_console.commands.learn",
]


def build_parser() -> argparse.ArgumentParser:
    # Parser: a bad flag is one ``error:`` line (sub-parsers are made of the same class)
    parser = Parser(
        prog="retouch-console",
        description="Edit four-channel bilateral recordings by Motion ReTouch, in the browser.",
    )
    parser.add_argument("--version", action="version", version=f"retouch-console {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:
            args = parser.parse_args([*(argv or []), "console"] if argv is not None else ["console"])
        return int(args.func(args) or 0)
    except RetouchError as exc:
        print(terminal_text(f"error: {exc}"), file=sys.stderr)  # it may quote a file's text
        return 2
    except KeyboardInterrupt:
        return 130
    except BrokenPipeError:
        _quiet_stdout()
        return 141  # 128 + SIGPIPE, what a shell reports for a writer whose reader left


def _quiet_stdout() -> None:
    """The reader of stdout has gone: later writes (and the flush at exit) go nowhere."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    os.close(devnull)


if __name__ == "__main__":
    sys.exit(main())
