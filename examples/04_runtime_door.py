"""Drive the runtime's door: the 500 Hz bilateral loop in its own process, from outside.

The console never calls the loop directly: it starts a :class:`Runtime` (which spawns the loop
process, simulated arms included), sends it commands and reads state snapshots from shared
memory. This script does the same without a browser: it records a take of about 1.3 s while
moving the leader's virtual hand 3 cm sideways (the follower follows by bilateral control),
stops the take (the runtime saves it), reads a snapshot and stops the loop. ``with Runtime(...)``
stops the loop process and releases its shared memory on every exit path, so nothing is left
running when the script ends.

Run from the repository: ``python examples/04_runtime_door.py [--data-dir DIR]`` (about 6 s:
most of it the loop process's start; the take goes into DIR, by default a temporary folder).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import tempfile
import time
from pathlib import Path

import numpy as np

from retouch_console.backend.runtime import Mode, Runtime, RuntimeOptions, SetHandTarget, SetMode, Stop

#: How far the leader's hand is moved [m] (world y, sideways) and over how long [s].
SHIFT, SECONDS = 0.03, 1.0


def wait_for(check, seconds: float = 30.0):
    """Poll ``check()`` every 20 ms until it gives something truthy (a hang guard of ``seconds`` [s])."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = check()
        if value:
            return value
        time.sleep(0.02)
    raise TimeoutError(f"waited {seconds:g} s for {check.__name__}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data-dir", default=None, help="the take's folder (default: a new temporary one)")
    args = parser.parse_args()
    data = Path(args.data_dir or tempfile.mkdtemp(prefix="retouch-example-"))

    # Paced: real time, one tick every 2 ms. The overrun watchdog would stop a simulated loop
    # that a busy machine makes late; off here, as in the tests (misses are still counted).
    options = RuntimeOptions(data_root=str(data), paced=True, overrun_watchdog=False, realtime_priority=False)
    with Runtime(options) as runtime:  # start(): spawn the loop, return at its first state
        loop_pid = runtime.pid
        first = runtime.state()
        print(f"loop process {loop_pid} running: units {sorted(first.units)}, mode {first.mode}")

        runtime.send(SetMode(Mode.RECORD), timeout=15.0)  # refused (RefusedError) if it cannot be done now
        start = first.hands["leader"]  # the leader's hand site [m], world frame
        steps = int(SECONDS / 0.05)
        for k in range(1, steps + 1):  # a hand moving smoothly: one target every 50 ms
            target = start + np.array([0.0, SHIFT * k / steps, 0.0])
            runtime.send(SetHandTarget("leader", tuple(target)), wait=False)
            time.sleep(0.05)
        time.sleep(0.3)  # let the follower catch up
        state = runtime.state()  # a snapshot: never blocks the loop
        gap = np.abs(state.units["leader"].angle - state.units["follower"].angle).max()
        moved = np.linalg.norm(state.hands["follower"] - first.hands["follower"])
        print(f"recording at {state.stats.rate_hz:.0f} Hz for {state.mode_time:.2f} s: follower hand moved "
              f"{moved * 100:.1f} cm, largest leader-follower angle gap {np.degrees(gap):.2f} deg")

        runtime.send(Stop(), timeout=15.0)  # ends the take: the loop saves it
        saved = wait_for(lambda: runtime.state().last_saved)
        print(f"saved take '{saved}' in {data} after {runtime.state().stats.ticks} ticks")
    # Leaving the block stopped the loop process (and its recorder) and released shared memory.
    assert not runtime.running and not mp.active_children()
    assert not Path(f"/proc/{loop_pid}").exists()
    assert (data / f"{saved}.h5").exists()
    print(f"runtime stopped: loop process {loop_pid} gone, take '{saved}' on disk")


if __name__ == "__main__":
    main()
