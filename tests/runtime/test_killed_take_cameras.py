"""kill -9 of a headless take with cameras: the next store opening recovers it with its frames.

The real path: ``retouch-console record --cameras`` (the loop and the store's journal in one
process, the simulated cameras drawn by the real camera process) killed once 1.5 s of take is
in the journal: with its whole process group, or the loop's process alone (its camera process
then sees it gone, finishes the take's file and ends). Left behind: the journal and the camera
process's log (or file) of the frames it drew. The recovered recording holds every frame of it
that lies within the recovered take, and ``.takes/`` is empty afterwards.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from waiting import wait_until

from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.camera_file import (
    FINISHED,
    WRITING,
    camera_file_of,
    camera_file_state,
    partial_path,
    read_frame_log,
)
from retouch_console.backend.store.cameras import CAMERAS_GROUP, camera_streams
from retouch_console.backend.store.journal import journal_cameras, read_journal

ROOT = Path(__file__).resolve().parents[2]
TAKEN = 1.5  # [s] of take in the journal when it is killed


def _journaled(takes: Path) -> float:
    """Seconds of take the journal holds on disk so far (0 before it exists)."""
    for journal in takes.glob("*.take"):
        rows = read_journal(journal)[2]
        return float(rows[-1, 0]) if rows.shape[0] else 0.0
    return 0.0


def _drawn(cameras: Path) -> tuple[list[str], list[np.ndarray]]:
    """The cameras and frame times [s] the camera process wrote: its log, or the file it finished."""
    if camera_file_state(cameras) == FINISHED:
        import h5py

        with h5py.File(cameras, "r") as f:
            group = f[CAMERAS_GROUP]
            names = sorted(group)
            return names, [group[n]["time"][()] for n in names]
    log = read_frame_log(partial_path(cameras))
    return list(log.names), [np.array(t) for t in log.times]


@pytest.mark.slow
@pytest.mark.parametrize("killed", ["the group", "the loop alone"])
def test_kill_9_of_a_take_with_cameras_recovers_its_frames(tmp_path, killed):
    root = tmp_path / "data"
    takes = root / ".takes"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    env.setdefault("MUJOCO_GL", "egl")
    command = [sys.executable, "-m", "retouch_console.cli", "record", "--seconds", "30", "--cameras"]
    proc = subprocess.Popen(
        [*command, "--data-dir", str(root), "--no-progress"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=env,
        start_new_session=True,  # its own group: the camera process dies with it
    )
    try:
        wait_until(
            lambda: _journaled(takes) >= TAKEN or proc.poll() is not None,
            timeout=180.0,
            what=f"{TAKEN} s of take in the journal",
            interval=0.05,
        )
        if killed == "the group":
            os.killpg(proc.pid, signal.SIGKILL)
        else:
            os.kill(proc.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=60)
        assert proc.returncode == -signal.SIGKILL, err.decode()[-2000:]
        (journal,) = takes.glob("*.take")
        cameras = journal_cameras(journal)
        if cameras is None:  # no OpenGL here: takes run without cameras
            pytest.skip("the cameras did not start")
        assert camera_file_of(partial_path(cameras).name) == cameras.name
        # Killed with the group, the camera process dies too; alone, it sees its parent gone and
        # ends. The kernel lets go of its file's lock once it has.
        wait_until(
            lambda: camera_file_state(cameras) != WRITING, timeout=60.0, what="the camera process to end"
        )
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever is left of the group
        except ProcessLookupError:
            pass
    names, times = _drawn(cameras)  # what it drew before it ended

    store = RecordingStore(root)
    assert len(store.recovered) == 1 and store.problems == []
    rec = store.load(store.recovered[0])
    assert rec.meta.incomplete and rec.duration >= TAKEN - 0.01
    streams = camera_streams(store.path(store.recovered[0]))
    assert sorted(streams) == sorted(names) == ["scene", "wrist"]
    for k, name in enumerate(names):
        drawn = np.array(times[k])
        within = drawn[drawn <= rec.time[-1] + 1e-9]
        np.testing.assert_array_equal(streams[name].time, within)
        # An unpaced loop waits for the cameras (at most 8 frames behind): 1.5 s holds ≥ 37.
        assert within.shape[0] >= 30, within.shape
        (frame,) = streams[name].frames(np.array([within.shape[0] - 1]))
        assert frame.shape == (1, 240, 320, 3) and frame.any()
    assert list(takes.iterdir()) == []
    print(
        f"\nkill -9 of a take with cameras: {rec.duration:.2f} s recovered with"
        f" {streams['scene'].time.shape[0]} frames per camera"
    )
