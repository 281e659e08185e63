"""``retouch-console console`` (the default): the operator console in the browser, on the simulation.

Parses the options and starts a :class:`~retouch_console.ui.session.ConsoleSession` (the control
loop in its own process, the recording store, the page), then prints its URL. The server binds
127.0.0.1 unless told otherwise and warns when it listens elsewhere: anyone who reaches the page
can move the robot.
"""

from __future__ import annotations

import argparse
import ipaddress
import logging
import signal
import sys
import time

from retouch_console.errors import RetouchError

LOCAL_HOSTS = ("localhost",)


def register(subparsers: argparse._SubParsersAction) -> None:
    from retouch_console.backend.store import add_data_dir_argument
    from retouch_console.commands.hw import add_unit_ports

    p = subparsers.add_parser(
        "console",
        help="the operator console in the browser (default command)",
        description="Serve the ReTouch console on the simulation and print its URL.",
    )
    p.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8080, help="port (default 8080)")
    add_data_dir_argument(p)
    p.add_argument("--profile", default=None, help="nominal-model profile (default: robot.toml's)")
    p.add_argument(
        "--no-demo", action="store_true", help="do not record the demonstration when it is missing"
    )
    p.add_argument("--seconds", type=float, default=None, help=argparse.SUPPRESS)  # run this long, then exit
    add_unit_ports(p)
    p.set_defaults(func=run_console)


def _interrupt(signum, frame) -> None:
    """The first SIGINT or SIGTERM stops the console; more while it stops are ignored (in order:
    the loop saves a running take and switches torque off, then everything shared is released)."""
    for other in (signal.SIGINT, signal.SIGTERM):
        signal.signal(other, _already_stopping)
    raise KeyboardInterrupt


def _already_stopping(signum, frame) -> None:
    print("already stopping", file=sys.stderr, flush=True)


def is_loopback(host: str) -> bool:
    """True when ``host`` only reaches this machine (127.0.0.0/8, ::1, localhost)."""
    if host in LOCAL_HOSTS:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def run_console(args: argparse.Namespace) -> int:
    if not 0 < args.port < 65536:
        raise RetouchError(f"--port {args.port}: not a port number (1..65535)")
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    log = logging.getLogger("retouch_console.console")
    if not is_loopback(args.host):
        log.warning(
            "listening on %s: anyone who can reach this address can move the robot "
            "(use the default 127.0.0.1 unless the network is yours)",
            args.host,
        )
    # A polite kill (SIGTERM) ends the console as Ctrl-C does: the loop's process is stopped too.
    signal.signal(signal.SIGTERM, _interrupt)
    signal.signal(signal.SIGINT, _interrupt)
    try:
        return _serve(args, log)
    except KeyboardInterrupt:  # stopped while starting
        print("stopping", file=sys.stderr)
        return 0


def _serve(args: argparse.Namespace, log: logging.Logger) -> int:
    from retouch_console.commands.hw import unit_ports
    from retouch_console.ui.session import ConsoleSession

    with ConsoleSession(
        args.host,
        args.port,
        args.data_dir,
        profile=args.profile,
        ports=unit_ports(args),
        demo=not args.no_demo,
    ) as console:
        print(f"ReTouch console: http://{'127.0.0.1' if args.host == '0.0.0.0' else args.host}:{args.port}")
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
