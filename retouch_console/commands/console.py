"""``retouch-console console`` (the default): the operator console in the browser, on the simulation.

Parses the options and starts a :class:`~retouch_console.ui.session.ConsoleSession` (the control
loop in its own process, the recording store, the page), then prints its URL. The server binds
127.0.0.1 unless told otherwise; bound to any other address it requires a token (printed in the
URL, or set with ``--token``; see :mod:`retouch_console.ui.access`). Takes record the robot's
simulated cameras by default (``--no-cameras``: none; ``--cameras NAME,…``: those;
``--camera NAME=DEVICE``: a USB camera). A first run records the task's demonstration, filmed by
the same simulated cameras (:func:`~retouch_console.commands.demo.record_first_demo`; ``--no-demo``:
none). Every flag is checked before
anything starts: an address that cannot be bound, a port in use, a data folder that cannot be
written or a ``--profile`` that is not a plant profile is one ``error:`` line.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import sys
import time

from retouch_console.errors import ConfigError, RecordingError
from retouch_console.ui.access import (
    check_bindable,
    check_origin,
    check_token,
    console_urls,
    is_loopback,
    new_token,
)

#: The environment variable that may hold the token instead of ``--token`` (not seen by ``ps``).
TOKEN_ENV = "RETOUCH_CONSOLE_TOKEN"


def register(subparsers: argparse._SubParsersAction) -> None:
    from retouch_console.commands.hw import add_unit_ports
    from retouch_console.commands.options import add_data_dir, add_profile

    p = subparsers.add_parser(
        "console",
        help="the operator console in the browser (default command)",
        description="Serve the ReTouch console on the simulation and print its URL.",
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080; 0 = any free port)")
    p.add_argument(
        "--token",
        default=None,
        help=f"secret a browser must present (default: ${TOKEN_ENV}; off the loopback a new one"
        " is made and printed in the URL)",
    )
    p.add_argument(
        "--allow-origin",
        action="append",
        default=[],
        metavar="ORIGIN",
        help="a web origin besides the console's own whose pages may use it, e.g. a reverse proxy's"
        " https://lab-proxy:8443 (repeatable; pages of any other site are refused)",
    )
    add_data_dir(p)
    add_profile(p)
    p.add_argument(
        "--no-demo", action="store_true", help="do not record the demonstration when it is missing"
    )
    p.add_argument("--seconds", type=float, default=None, help=argparse.SUPPRESS)  # run this long, then exit
    add_unit_ports(p)
    from retouch_console.commands.headless import add_camera_arguments

    add_camera_arguments(p, default_on=True)
    p.set_defaults(func=run_console)


def _interrupt(signum, frame) -> None:
    """The first SIGINT or SIGTERM stops the console; more while it stops are ignored (in order:
    the loop saves a running take and switches torque off, then everything shared is released)."""
    for other in (signal.SIGINT, signal.SIGTERM):
        signal.signal(other, _already_stopping)
    raise KeyboardInterrupt


def _already_stopping(signum, frame) -> None:
    print("already stopping", file=sys.stderr, flush=True)


def check_data_folder(data_dir: str | None) -> None:
    """A RecordingError unless the data folder (or the folder it will be made in) is writable."""
    from retouch_console.backend.store.paths import resolve_data_dir

    root = resolve_data_dir(data_dir)
    existing = root
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise RecordingError(f"{root}: not a folder ({existing} is a file)")
    if not os.access(existing, os.W_OK | os.X_OK):
        where = "the data folder" if existing == root else f"{existing}, where the data folder would be made"
        raise RecordingError(f"{root}: cannot write to {where}")


def check_console_args(args: argparse.Namespace) -> str | None:
    """Check every flag before anything starts; returns the token the page will require (or None)."""
    token = args.token if args.token is not None else os.environ.get(TOKEN_ENV) or None
    if token is not None:
        check_token(token)
    elif not is_loopback(args.host):
        token = new_token()
    check_bindable(args.host, args.port)
    for origin in args.allow_origin:
        check_origin(origin)
    check_data_folder(args.data_dir)
    if args.seconds is not None and not args.seconds > 0:
        raise ConfigError("--seconds must be > 0")
    from retouch_console.commands.headless import camera_choice
    from retouch_console.commands.hw import unit_ports
    from retouch_console.commands.options import check_profile_flag
    from retouch_console.robot import load_robot

    config = load_robot()
    check_profile_flag(config, args.profile)  # the loop process would find out seconds later
    real_follower = bool(unit_ports(args).get("follower"))
    args.camera_choice = camera_choice(args, config, default_on=True, real_follower=real_follower)
    return token


def run_console(args: argparse.Namespace) -> int:
    token = check_console_args(args)
    from retouch_console.commands.terminal import TerminalFormatter

    handler = logging.StreamHandler()  # a log line quoting a file's text stays one line
    handler.setFormatter(TerminalFormatter("%(asctime)s %(levelname)s %(name)s: %(message)s"))
    logging.basicConfig(level=logging.INFO, handlers=[handler])
    log = logging.getLogger("retouch_console.console")
    if not is_loopback(args.host):
        # The token itself is only ever printed in the URL on stdout, never logged.
        log.warning(
            "listening on %s: a browser needs the token in the printed URL; whoever has it can move"
            " the robot",
            args.host,
        )
    # A polite kill (SIGTERM) ends the console as Ctrl-C does: the loop's process is stopped too.
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    try:
        return _serve(args, log, token)
    except KeyboardInterrupt:  # stopped while starting
        print("stopping", file=sys.stderr)
        return 0


def _serve(args: argparse.Namespace, log: logging.Logger, token: str | None) -> int:
    from retouch_console.commands.hw import unit_ports
    from retouch_console.ui.session import ConsoleSession

    if not args.no_demo:  # here, not in the session: the demonstration is filmed as takes are
        from retouch_console.backend.store import RecordingStore
        from retouch_console.commands.demo import record_first_demo
        from retouch_console.robot import load_robot

        store = RecordingStore(args.data_dir)
        store.check_writable()
        record_first_demo(store, load_robot(), args.camera_choice)
    with ConsoleSession(
        args.host,
        args.port,
        args.data_dir,
        profile=args.profile,
        ports=unit_ports(args),
        demo=False,
        token=token,
        cameras=args.camera_choice,
        allow_origins=tuple(args.allow_origin),
    ) as console:
        for url in console_urls(args.host, console.server.get_port(), token):
            print(f"ReTouch console: {url}")
        print(f"recordings in {console.store.root}; Ctrl-C stops the console", flush=True)
        deadline = None if args.seconds is None else time.monotonic() + args.seconds
        try:
            while deadline is None or time.monotonic() < deadline:
                time.sleep(0.2)
                if not console.runtime.running:
                    log.error("the control loop ended; stopping the console")
                    return 1
        except KeyboardInterrupt:
            print("stopping", file=sys.stderr)
    return 0
