"""``bench runtime --policy POLICY``: the loop's tick with a policy leading against motion copying.

The same motion both ways, in one bench run on one machine: the policy first runs once
headless (as fast as possible) and its run is saved; then the paced loop, in its own process,
motion-copies that run, and then plays with the policy leading (its network in the leader's
inference thread, never in the tick: a prediction not in when due is held and counted late).
The figures are the loop's thread CPU per tick (a stall of the machine does not inflate it) and
the period errors, each from a fresh loop process.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

from retouch_console.backend.learn.policy_leader import open_policy
from retouch_console.backend.runtime import Runtime, SelectPolicy, SelectRecording, SetMode
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.headless import make_engine, replay
from retouch_console.backend.store import RecordingStore
from retouch_console.errors import RetouchError
from retouch_console.robot import load_robot


def _paced_play(options, select, seconds: float):
    """A fresh loop process plays what ``select`` names: (stats, safety, policy counts)."""
    rt = Runtime(options)
    rt.start(timeout=180.0)
    try:
        rt.send(select, timeout=30.0)
        rt.send(SetMode(Mode.PLAY))
        deadline = time.monotonic() + seconds + 60.0
        while rt.state().mode != Mode.IDLE and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(1.5)  # the whole-run percentiles are refreshed about once a second
        state = rt.state()
        return state.stats, state.safety, state.policy_counts
    finally:
        rt.stop()


def compare(folder: Path, options) -> tuple[list[tuple[str, str]], str]:
    """Rows for the bench's table and its last line, for the policy in ``folder``."""
    config = load_robot()
    policy = open_policy(folder, config)
    store = RecordingStore(options.data_root)
    engine = make_engine(config, store, ("follower",), scene=options.scene, save_play=True)
    run = replay(engine, Mode.PLAY, policy, policy.name)
    if run.name is None:
        raise RetouchError(f"the policy's own run was not saved ({run.safety or 'no run'})")
    shutil.copytree(folder, store.root / "policies" / policy.name)  # where the door looks
    copy, copy_safety, _ = _paced_play(options, SelectRecording(run.name), policy.duration)
    led, led_safety, counts = _paced_play(options, SelectPolicy(policy.name), policy.duration)
    used, late = counts if counts is not None else (0, 0)
    ratio = led.tick_cpu_p99_ms / copy.tick_cpu_p99_ms if copy.tick_cpu_p99_ms > 0 else float("nan")

    def figures(stats) -> str:
        return (
            f"{1e3 * stats.tick_cpu_p50_ms:.0f} / {1e3 * stats.tick_cpu_p99_ms:.0f} µs CPU,"
            f" period error p99 {stats.total_p99_ms:.3f} ms, misses {stats.misses}"
        )

    rows = [
        ("policy", f"'{policy.name}', {policy.duration:.2f} s, {run.safety or 'ran whole'} headless"),
        ("motion copying of its run: tick p50 / p99", figures(copy) + f" ({copy_safety.state})"),
        ("the policy leading: tick p50 / p99", figures(led) + f" ({led_safety.state})"),
        ("the policy's predictions", f"{used} used, {late} late (held)"),
        ("policy / motion copying, tick CPU p99", f"{ratio:.2f}"),
    ]
    line = (
        f"policy leading: tick CPU p99 {1e3 * led.tick_cpu_p99_ms:.0f} µs vs motion copying"
        f" {1e3 * copy.tick_cpu_p99_ms:.0f} µs (ratio {ratio:.2f}), {late} of {used + late} predictions late"
    )
    return rows, line
