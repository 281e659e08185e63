"""``retouch-console bench NAME``: benchmarks that print figures (never timed tests).

Each benchmark is a function ``(argv: list[str]) -> int`` in the tools room
(``retouch_console/tools/``), listed here by name; it parses its own options and prints a table,
the command line to reproduce it, and a last line summing up the result.
"""

from __future__ import annotations

import argparse
import importlib

from retouch_console.errors import RetouchError

#: name -> (module in the tools room, function); imported only when that benchmark runs.
BENCHMARKS: dict[str, tuple[str, str]] = {
    "control": ("retouch_console.tools.bench_control", "run"),
    "bus": ("retouch_console.tools.bench_bus", "run"),
    "recordings": ("retouch_console.tools.bench_recordings", "run"),
    "runtime": ("retouch_console.tools.bench_runtime", "runtime"),
    "headless": ("retouch_console.tools.bench_runtime", "headless"),
    "free-arm": ("retouch_console.tools.bench_runtime", "free_arm"),
    "console": ("retouch_console.tools.bench_console", "run"),
    "tube-pd": ("retouch_console.tools.physics_proof", "run"),
    "edits": ("retouch_console.tools.bench_edits", "run"),
    "soak": ("retouch_console.tools.soak", "run"),
    "cluster": ("retouch_console.tools.bench_cluster", "run"),
}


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
    module_name, function_name = BENCHMARKS[args.name]
    return int(getattr(importlib.import_module(module_name), function_name)(args.options) or 0)
