"""``retouch-console bench NAME``: benchmarks that print figures (never timed tests).

Each benchmark is a function ``run(argv: list[str]) -> int`` in the room it measures, listed
here by name; it parses its own options and prints a table, the command line to reproduce it,
and a last line summing up the result.
"""

from __future__ import annotations

import argparse
import importlib

from retouch_console.errors import RetouchError

# name -> "module:function"; each room adds its own line.
BENCHMARKS: dict[str, str] = {}
BENCHMARKS["recordings"] = "retouch_console.backend.store.bench:run"
BENCHMARKS["bus"] = "retouch_console.backend.dynamixel.bench:run"
BENCHMARKS["console"] = "retouch_console.ui.bench:run"
BENCHMARKS["runtime"] = "retouch_console.backend.runtime.bench:runtime"
BENCHMARKS["headless"] = "retouch_console.backend.runtime.bench:headless"
BENCHMARKS["free-arm"] = "retouch_console.backend.runtime.bench:free_arm"
BENCHMARKS["control"] = "retouch_console.backend.control.bench:run"
BENCHMARKS["tube-pd"] = "retouch_console.backend.tasks.physics_proof:run"
BENCHMARKS["edits"] = "retouch_console.tools.bench_edits:run"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "bench",
        help="run a benchmark and print its figures",
        description="Benchmarks: " + ", ".join(sorted(BENCHMARKS)) if BENCHMARKS else None,
    )
    p.add_argument("name", help="which benchmark: " + ", ".join(sorted(BENCHMARKS)))
    p.add_argument("options", nargs=argparse.REMAINDER, help="options of that benchmark")
    p.set_defaults(func=run_bench)


def run_bench(args: argparse.Namespace) -> int:
    if args.name not in BENCHMARKS:
        raise RetouchError(f"unknown benchmark '{args.name}' (known: {', '.join(sorted(BENCHMARKS))})")
    module_name, function_name = BENCHMARKS[args.name].split(":")
    return int(getattr(importlib.import_module(module_name), function_name)(args.options) or 0)
