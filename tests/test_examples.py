"""Every numbered example runs as a user runs it, and does its job.

Each example runs as its own process (``python examples/NN_topic.py``) in a temporary folder,
writing there (``--data-dir`` / ``--out``, and TMPDIR for what it puts in a temporary folder of
its own), without a display (MUJOCO_GL=egl). It must exit 0 and end on its own final line (the
figures it prints checked, not just that it ran), leave what it says it made, and leave no
process behind: its processes carry a mark in their environment, and none may still run once it
has ended. The timeout (120 s) is a hang guard only: the examples take seconds.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
#: A hang guard [s], far above any example's time.
TIMEOUT_S = 120.0
#: How long [s] an example's processes get to end after it exits before they count as left behind.
GRACE_S = 10.0
MARK = "RETOUCH_EXAMPLE_RUN"

#: file -> (arguments, with {tmp} for the test's folder; the final line's pattern; what it leaves, a glob)
CASES = {
    "01_render_arm.py": (["--out", "{tmp}/arm.png"], r"^wrote .*/arm\.png$", "arm.png"),
    "02_camera_frames.py": (["--out", "{tmp}/frames.png"], r"^wrote .*/frames\.png$", "frames.png"),
    "03_controller_step.py": (
        [],
        r"^controller step done: follower - leader torque \+\d+\.\d+ N·m on 'shoulder_tilt'$",
        None,
    ),
    "04_runtime_door.py": (
        ["--data-dir", "{tmp}/data"],
        r"^runtime stopped: loop process \d+ gone, take '[\w-]+-recorded' on disk$",
        "data/*-recorded.h5",
    ),
    "05_edit_recording.py": (
        ["--data-dir", "{tmp}/data"],
        r"^edited recordings saved in .*/data: ([\w-]+-recorded), \1-x2, \1-x2-rt$",
        "data/*-x2-rt.h5",
    ),
    "06_export_aloha.py": (
        ["--data-dir", "{tmp}/data"],
        r"^exported 3 episodes to .*/data/aloha; episode_2\.hdf5 has 50 samples$",
        "data/aloha/episode_2.hdf5",
    ),
    "07_policy_leader.py": (
        ["--data-dir", "{tmp}/data"],
        r"^policy-led trial done: verdict 'missed' after 50 policy steps$",
        "data/random-policy/config.json",
    ),
    "08_fanout_trials.py": (
        [],
        r"^fanned out 3 trials \(seeds 1, 2, 3\): missed, missed, missed; seed 1 repeated bit for bit$",
        None,
    ),
}


def marked_processes(mark: str) -> list[int]:
    """Processes of this user whose environment holds ``MARK=mark`` (those of one example's run)."""
    needle = f"{MARK}={mark}".encode()
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            environ = Path(f"/proc/{entry}/environ").read_bytes()
            state = Path(f"/proc/{entry}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:  # gone, or another user's
            continue
        if needle in environ.split(b"\0") and state != "Z":
            found.append(int(entry))
    return found


def test_every_numbered_example_is_tested():
    numbered = sorted(p.name for p in EXAMPLES.glob("[0-9][0-9]_*.py"))
    assert numbered == sorted(CASES)


#: Examples run at once (each is one process on one core: two use this machine's two).
AT_ONCE = 2


@dataclass
class Run:
    """One example's run: its folder, exit status, output and the processes it left."""

    folder: Path
    mark: str
    process: subprocess.Popen | None = None
    returncode: int | None = None
    stdout: str = ""
    stderr: str = ""
    left: list[int] = field(default_factory=list)


def start(name: str, folder: Path) -> Run:
    arguments = CASES[name][0]
    (folder / "tmp").mkdir(parents=True)
    run = Run(folder, uuid.uuid4().hex)
    env = {**os.environ, "MUJOCO_GL": "egl", "TMPDIR": str(folder / "tmp"), MARK: run.mark}
    env.pop("DISPLAY", None)
    command = [sys.executable, str(EXAMPLES / name), *(a.format(tmp=folder) for a in arguments)]
    run.process = subprocess.Popen(
        command, cwd=folder, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    return run


def finish(run: Run) -> None:
    try:
        run.stdout, run.stderr = run.process.communicate(timeout=TIMEOUT_S)
    except subprocess.TimeoutExpired:
        run.process.kill()
        run.stdout, run.stderr = run.process.communicate()
    run.returncode = run.process.returncode
    deadline = time.monotonic() + GRACE_S
    while (left := marked_processes(run.mark)) and time.monotonic() < deadline:
        time.sleep(0.2)
    run.left = left


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Run]:
    """Every example, run as a user runs it, ``AT_ONCE`` at a time, each in a folder of its own."""
    base = tmp_path_factory.mktemp("examples")
    waiting, running, done = sorted(CASES), [], {}
    while waiting or running:
        while waiting and len(running) < AT_ONCE:
            name = waiting.pop(0)
            running.append((name, start(name, base / name.removesuffix(".py"))))
        name, run = running.pop(0)
        finish(run)
        done[name] = run
    return done


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(CASES))
def test_example_runs_and_does_its_job(name, runs):
    _, final, leaves = CASES[name]
    run = runs[name]
    assert run.returncode == 0, f"{name} exited {run.returncode}:\n{run.stdout}\n{run.stderr}"
    lines = [line for line in run.stdout.splitlines() if line.strip()]
    assert lines, f"{name} printed nothing"
    assert re.match(final, lines[-1]), f"{name}'s last line: {lines[-1]!r}\n{run.stdout}"
    if leaves is not None:
        assert list(run.folder.glob(leaves)), f"{name} left no {leaves} in {run.folder}"
    assert not run.left, f"{name} left processes running: {run.left}"
