"""``retouch-console hw check --port PORT``: what a CRANE-X7 bus says, and how fast it cycles.
``retouch-console hw emulate``: a bus of emulated servos on a pseudo-terminal, to try the
hardware path without robots (``hw check --port`` and ``--follower`` accept its port).
"""

from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from retouch_console.backend.dynamixel import protocol as p
from retouch_console.backend.dynamixel.driver import ServoArm, StartupReport
from retouch_console.commands.options import add_robot, byte, count
from retouch_console.errors import ConfigError, RetouchError
from retouch_console.robot import load_robot

#: Most read/write cycles ``hw check`` times: 100000 cycles are a few minutes on the bus.
MAX_CYCLES = 100_000


def register(subparsers: argparse._SubParsersAction) -> None:
    hw = subparsers.add_parser("hw", help="check a CRANE-X7 servo bus, or emulate one")
    sub = hw.add_subparsers(dest="hw_command", metavar="{check,emulate}", required=True)

    c = sub.add_parser("check", help="servos, firmware, timing registers, latency, and cycle time")
    c.add_argument("--port", required=True, help="serial port of the arm's U2D2 (e.g. /dev/ttyUSB0)")
    add_robot(c)
    c.add_argument(
        "--cycles",
        type=count(1, MAX_CYCLES),
        default=200,
        help=f"read/write cycles to time (default 200; 1 .. {MAX_CYCLES})",
    )
    c.add_argument("--fix", action="store_true", help="write Return Delay Time and Status Return Level")
    c.add_argument("--latency-ms", type=float, default=None, help="override the SDK's latency allowance")
    c.set_defaults(func=run_check)

    e = sub.add_parser("emulate", help="run a bus emulator (8 servos + MuJoCo arm) on a pseudo-terminal")
    add_robot(e)
    e.add_argument("--firmware", type=byte, default=None, help="firmware version the servos report (0..255)")
    e.add_argument(
        "--return-delay-time", type=byte, default=None, help="Return Delay Time register value (0..255)"
    )
    e.add_argument("--pose-deg", type=float, nargs="+", default=None, help="initial joint angles [deg]")
    e.add_argument("--no-realtime", action="store_true", help="advance the arm only on the host's ticks")
    e.add_argument("--print-port", action="store_true", help="print only the port name (for scripts)")
    e.set_defaults(func=run_emulate)


def add_unit_ports(parser: argparse.ArgumentParser) -> None:
    """``--leader PORT``, ``--follower PORT``, ``--editor PORT``: units on real arms (any left out
    runs in the simulation). Open them with ``open_hardware_units(config, unit_ports(args))``."""
    for unit in ("leader", "follower", "editor"):
        parser.add_argument(
            f"--{unit}", metavar="PORT", default=None, help=f"run the {unit} on the arm at this serial port"
        )


def unit_ports(args: argparse.Namespace) -> dict[str, str | None]:
    return {unit: getattr(args, unit, None) for unit in ("leader", "follower", "editor")}


# ------------------------------------------------------------------------------------- check


def _cell(value, fmt: str = "{}") -> str:
    return "-" if value is None else fmt.format(value)


def print_report(report: StartupReport, arm: ServoArm) -> None:
    bus = arm.bus
    print(f"bus {report.port} at {bus.baudrate} bit/s, protocol {bus.protocol:g}")
    latency = report.latency_timer_ms
    if latency is None:
        verdict = "none (not a USB serial adapter)"
    else:
        verdict = f"{latency} ms " + ("(ok)" if latency <= bus.latency_timer_ms else "(too slow)")
    print(f"USB latency timer: {verdict}; SDK reply allowance {report.sdk_latency_ms:g} ms")
    print(
        f"{'ID':>3} {'joint':<17} {'model':<11} {'fw':>3} {'RDT':>4} {'SRL':>4} {'mode':>4} {'torque':>6} "
        f"{'limit':>6} {'volt':>6} {'temp':>5}  hardware error"
    )
    for s in report.servos:
        torque = None if s.torque_enable is None else ("on" if s.torque_enable else "off")
        model = s.model if s.model_number is not None else "(silent)"
        error = None if s.hardware_error is None else p.hardware_error_text(s.hardware_error)
        print(
            f"{s.id:>3} {s.joint:<17} {model:<11} {_cell(s.firmware):>3} {_cell(s.return_delay_time):>4} "
            f"{_cell(s.status_return_level):>4} {_cell(s.operating_mode):>4} {_cell(torque):>6} "
            f"{_cell(s.current_limit):>6} {_cell(s.voltage, '{:.1f}V'):>6} "
            f"{_cell(s.temperature, '{}°C'):>5}  {_cell(error)}"
        )
    method = "Fast Sync Read" if report.fast_sync_read else "Sync Read"
    print(f"per tick: one {method} of Present Current..Position, one Sync Write of Goal Current")
    for note in report.notes:
        print(f"note: {note}")
    for problem in report.problems:
        print(f"problem: {problem}")


def time_cycles(arm: ServoArm, cycles: int) -> tuple[np.ndarray, int]:
    """Time ``cycles`` read + write cycles that change nothing: each servo's own Goal Current is
    written back. Returns (seconds per cycle, failed reads)."""
    bus, link = arm.bus, arm.link
    goal = bus.reg("goal_current")
    result = link.sync_read(goal.address, goal.size, arm.ids, arm.fast)
    if not result.ok:
        raise RetouchError(f"{arm.port_name}: cannot read Goal Current ({result.reason})")
    values = {i: int.from_bytes(result.data[i], "little", signed=True) for i in arm.ids}
    times, failed = [], 0
    for _ in range(cycles):
        start = time.perf_counter()
        failed += not link.sync_read(arm.read_address, arm.read_length, arm.ids, arm.fast).ok
        link.sync_write(goal, values)
        times.append(time.perf_counter() - start)
    return np.array(times), failed


def run_check(args: argparse.Namespace) -> int:
    if args.latency_ms is not None and not (math.isfinite(args.latency_ms) and 0 < args.latency_ms <= 1000):
        raise ConfigError(f"--latency-ms {args.latency_ms:g}: an allowance in 0 .. 1000 ms")
    config = load_robot(args.robot)
    arm = ServoArm(config, args.port, name=args.port, latency_timer_ms=args.latency_ms)
    try:
        if args.fix:
            for line in arm.fix_registers() or ["nothing to fix"]:
                print(f"fixed: {line}")
        report = arm.check()
        print_report(report, arm)
        answered = sum(s.model_number is not None for s in report.servos)
        if answered and args.cycles > 0:
            times, failed = time_cycles(arm, args.cycles)
            ms = times * 1e3
            print(
                f"{args.cycles} read+write cycles: median {np.median(ms):.3f} ms, p99 "
                f"{np.percentile(ms, 99):.3f} ms, max {ms.max():.3f} ms, {failed} failed reads; "
                f"wire time {arm.wire_time() * 1e3:.3f} ms; control period {arm.bus.period * 1e3:g} ms"
            )
    finally:
        arm.link.close()
    status = "ok" if report.ok else f"{len(report.problems)} problem(s)"
    print(f"hw check: {status} ({answered} of {arm.bus.n} servos answer on {args.port})")
    return 0 if report.ok else 1


# ------------------------------------------------------------------------------------- emulate


def run_emulate(args: argparse.Namespace) -> int:
    from retouch_console.backend.emulator.bus_emulator import BusEmulator
    from retouch_console.backend.emulator.pty_bus import PtyBus

    config = load_robot(args.robot)
    emulator = BusEmulator(config)
    for servo in emulator.ordered:
        if args.firmware is not None:
            servo.set_present("firmware_version", args.firmware)
        if args.return_delay_time is not None:
            servo.set_present("return_delay_time", args.return_delay_time)
    if args.pose_deg is not None:
        if len(args.pose_deg) != config.n_joints:
            raise RetouchError(f"--pose-deg needs {config.n_joints} angles, got {len(args.pose_deg)}")
        if not all(math.isfinite(a) for a in args.pose_deg):
            raise ConfigError("--pose-deg: the angles must be finite numbers")
        emulator.physics.arm.set_angles(np.radians(args.pose_deg))
        emulator.physics.publish(emulator.ordered)
    bus = PtyBus(emulator, realtime=not args.no_realtime)
    if args.print_port:
        print(bus.port, flush=True)
    else:
        print(
            f"bus emulator on {bus.port}: {emulator.bus.n} servos (IDs {emulator.bus.ids}), MuJoCo arm; "
            f"try 'retouch-console hw check --port {bus.port}'; Ctrl-C stops",
            flush=True,
        )
    try:
        bus.serve()
    except KeyboardInterrupt:
        pass
    finally:
        bus.stop()
    if not args.print_port:
        degrees = ", ".join(f"{math.degrees(a):.1f}" for a in emulator.physics.arm.angle)
        print(f"emulator stopped after {emulator.physics.steps} steps; arm at [{degrees}]°", file=sys.stderr)
    return 0
