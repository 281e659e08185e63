"""kill -9 of the console's whole process group mid-take: the next start cleans up and recovers.

The whole group dies at once (the console, its loop, its recorder and multiprocessing's resource
tracker, as ``kill -9 -PGID`` or a service manager's SIGKILL does), so nobody releases anything:
the state board, the command queue's semaphores and the loop's blocks stay in /dev/shm, and the
take's journal stays in the data folder. The next runtime start releases what the dead console's
ledger names; the next store opening saves the journal as an incomplete recording.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from retouch_console.backend.runtime import Runtime, RuntimeOptions
from retouch_console.backend.runtime.leftovers import ledger_dir
from retouch_console.backend.store import RecordingStore

ROOT = Path(__file__).resolve().parents[2]

SCRIPT = textwrap.dedent(
    """
    import sys, time
    from pathlib import Path
    from retouch_console.backend.runtime import Runtime, RuntimeOptions, SetHandTarget, SetMode
    from retouch_console.backend.runtime.commands import Mode
    from retouch_console.robot import load_robot

    root = Path(sys.argv[1])
    options = RuntimeOptions(data_root=str(root), paced=True, profile="paper", overrun_watchdog=False)
    runtime = Runtime(options)
    runtime.start()
    state = runtime.state()
    k = state.link_names.index(load_robot().hand_link)
    hand = state.link_poses["leader"][0][k]
    runtime.send(SetMode(Mode.RECORD))
    runtime.send(SetHandTarget("leader", tuple(hand)))  # the operator takes hold: the take starts
    while not list((root / ".takes").glob("*.take")):
        time.sleep(0.05)
    time.sleep(1.0)  # a second of take journaled
    print("ready", runtime._ledger, flush=True)
    time.sleep(600)
    """
)


def in_shm(name: str) -> bool:
    return Path("/dev/shm", name.lstrip("/") if not name.startswith("/mp-") else "sem." + name[1:]).exists()


@pytest.mark.slow
def test_kill_9_of_the_group_mid_take_is_cleaned_up_and_recovered(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    )
    line = proc.stdout.readline()
    if not line.startswith("ready"):
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail(f"the script did not start: {line!r} {proc.communicate(timeout=30)[1][-2000:]}")
    ledger_file = Path(line.split()[1])
    ledger = json.loads(ledger_file.read_text())
    other = [tmp_path / "keep.txt"]
    other[0].write_text("not the console's")
    os.killpg(proc.pid, signal.SIGKILL)
    proc.communicate(timeout=60)
    deadline = time.monotonic() + 60
    while any(os.path.exists(f"/proc/{pid}") for pid in ledger["pids"]) and time.monotonic() < deadline:
        time.sleep(0.1)
    leaked = [n for n in ledger["blocks"] + ledger["semaphores"] if in_shm(n)]
    assert leaked, "nothing was left behind: the test did not kill what it meant to"
    assert list((tmp_path / ".takes").glob("*.take"))

    # The next start: the runtime releases the dead console's resources, the store recovers the take.
    runtime = Runtime(
        RuntimeOptions(data_root=str(tmp_path), paced=False, profile="paper", overrun_watchdog=False)
    )
    runtime.start()
    runtime.stop()
    assert [n for n in leaked if in_shm(n)] == []
    assert not ledger_file.exists() and not list(ledger_dir().glob(f"{ledger['owner']}-*.json"))
    store = RecordingStore(tmp_path)
    assert len(store.recovered) == 1, store.problems
    recording = store.load(store.recovered[0])
    assert recording.meta.incomplete and recording.duration >= 0.5
    assert other[0].read_text() == "not the console's"
    print(
        f"\nkill -9 of the group: {len(leaked)} leftovers released,"
        f" take recovered ({recording.duration:.2f} s)"
    )
