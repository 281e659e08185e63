"""``retouch-console bench recordings``: write/read throughput and size of a long recording, and
the per-tick cost of journaling a take.

Throughput is array bytes per second of wall time: write includes the fsync and the atomic
rename; read includes validation. The read usually comes from the page cache (the file was just
written), so it measures parsing, not the disk.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from retouch_console.backend.store.recording import UNITS
from retouch_console.backend.store.store import RecordingStore
from retouch_console.tools.synthetic import synthetic_recording


def run(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="retouch-console bench recordings", description=__doc__)
    parser.add_argument("--minutes", type=float, default=10.0, help="recording length [min]")
    parser.add_argument("--rate", type=float, default=500.0, help="control rate [Hz]")
    parser.add_argument("--units", type=int, default=3, choices=[2, 3], help="units recorded")
    parser.add_argument("--dir", default=None, help="folder to write in (default: a temporary one)")
    args = parser.parse_args(argv)
    units = UNITS if args.units == 3 else ("leader", "follower")
    n = int(round(args.minutes * 60 * args.rate))
    root = Path(args.dir) if args.dir else Path(tempfile.mkdtemp(prefix="retouch-bench-"))
    try:
        store = RecordingStore(root)
        rec = synthetic_recording(n, rate=args.rate, units=units)
        mb = rec.nbytes / 1e6

        start = time.perf_counter()
        name = store.save(rec)
        t_write = time.perf_counter() - start
        size = store.path(name).stat().st_size / 1e6
        start = time.perf_counter()
        store.load(name)
        t_read = time.perf_counter() - start
        start = time.perf_counter()
        store.list()
        t_list = time.perf_counter() - start

        take = store.begin_take(rec.meta.with_(name="bench-take"), units, rec.joint_names, args.rate)
        rows = [{u: tuple(s[i] for s in rec.units[u].signals().values()) for u in units} for i in range(1000)]
        commands = [tuple(s[i] for s in rec.command.signals().values()) for i in range(1000)]
        per_tick = np.empty(n)
        for i in range(n):
            t0 = time.perf_counter()
            take.append(rec.time[i], rows[i % 1000], commands[i % 1000])
            per_tick[i] = time.perf_counter() - t0
        start = time.perf_counter()
        take.finish()
        t_finish = time.perf_counter() - start
    finally:
        if not args.dir:
            shutil.rmtree(root, ignore_errors=True)

    us = per_tick * 1e6
    print(f"{'what':<34} {'figure':>14}")
    print(f"{'samples x units x joints':<34} {f'{n} x {len(units)} x {len(rec.joint_names)}':>14}")
    print(f"{'array data':<34} {mb:>11.1f} MB")
    print(f"{'file size':<34} {size:>11.1f} MB")
    print(f"{'save (write, fsync, rename)':<34} {t_write:>12.2f} s  {mb / t_write:>6.0f} MB/s")
    print(f"{'load (read, validate)':<34} {t_read:>12.2f} s  {mb / t_read:>6.0f} MB/s")
    print(f"{'list (metadata only)':<34} {t_list * 1e3:>11.2f} ms")
    print(f"{'take append, mean':<34} {us.mean():>11.2f} µs")
    print(f"{'take append, p99 / max':<34} {np.percentile(us, 99):>7.1f} / {us.max():.0f} µs")
    print(f"{'take finish (journal -> .h5)':<34} {t_finish:>12.2f} s")
    print(f"reproduce: retouch-console bench recordings --minutes {args.minutes:g} --units {args.units}")
    print(
        f"{args.minutes:g} min {len(units)}-unit recording: write {mb / t_write:.0f} MB/s,"
        f" read {mb / t_read:.0f} MB/s, {size:.0f} MB"
    )
    return 0
