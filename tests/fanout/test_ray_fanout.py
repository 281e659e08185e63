"""Trials on a local Ray (2 CPUs) give what they give serially, bit for bit; a killed worker's
trial runs again and counts once; a dead cluster address is one line; Ctrl-C and the end of a
command leave no Ray process behind."""

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from retouch_console.backend.fanout import SerialFanout, open_fanout
from retouch_console.backend.tasks.evaluation import trial_record
from retouch_console.backend.tasks.task_config import load_task
from retouch_console.backend.tasks.trial import copy_trial, still_recording, warm_worker
from retouch_console.robot import load_robot

ray = pytest.importorskip("ray")
# this module's helpers travel to the workers by value (the workers cannot import tests/)
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])

SEEDS = [11, 12, 13]


def hold(config, seconds=0.4):
    """A short recording that holds the home pose: a trial of it is about a second."""
    return still_recording(config, seconds)


def processes_with(*marks: bytes) -> set[int]:
    """Processes on this machine whose command line holds any of ``marks``."""
    found = set()
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            command = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        if any(mark in command for mark in marks):
            found.add(int(entry.name))
    return found


def ray_pids() -> set[int]:
    """Processes of Ray's on this machine (its daemons and workers), by their command lines."""
    return processes_with(b"ray/core/src", b"default_worker.py", b"raylet")


def gone(pids: set[int], seconds: float = 20.0) -> set[int]:
    """Of ``pids``, those still alive after up to ``seconds``."""
    deadline = time.monotonic() + seconds
    alive = set(pids)
    while alive and time.monotonic() < deadline:
        alive = {p for p in alive if Path(f"/proc/{p}").exists() and not _zombie(p)}
        time.sleep(0.2)
    return alive


def _zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(") ", 1)[1].startswith("Z")
    except (OSError, IndexError):
        return False


@pytest.fixture(scope="module")
def setup():
    return load_robot(), load_task()


@pytest.fixture(scope="module")
def serial_records(setup):
    config, task = setup
    recording = hold(config)
    trials = SerialFanout().map(copy_trial, [(config, task, recording, s) for s in SEEDS])
    return [trial_record("hold", t) for t in trials]


def direct_children() -> set[int]:
    me = str(os.getpid())
    found = set()
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and (entry / "stat").read_text().rsplit(")", 1)[1].split()[1] == me:
                found.add(int(entry.name))
        except (OSError, IndexError):
            continue
    return found


@pytest.fixture(scope="module")
def local_ray(kept):
    """One local Ray for the module: its daemons (and the workers they start, a killed one's
    replacement too) and its threads are kept out of the per-test leftover checks until it is
    closed; then every process of it must be gone."""
    before, children = ray_pids(), direct_children()
    threads = {t.ident for t in threading.enumerate()}
    fanout = open_fanout(workers=2)
    fanout.warm_up(warm_worker)
    daemons = direct_children() - children
    own_threads = {t.ident for t in threading.enumerate()} - threads
    kept.trees.update({pid: () for pid in daemons})
    kept.threads.update(own_threads)
    yield fanout
    fanout.close()
    for pid in daemons:
        kept.trees.pop(pid, None)
    kept.threads.difference_update(own_threads)
    assert not gone(ray_pids() - before), "the local Ray left processes behind"


def test_ray_gives_the_serial_verdicts_and_traces_bit_for_bit(setup, serial_records, local_ray):
    config, task = setup
    shared = local_ray.put(hold(config))
    trials = local_ray.map(copy_trial, [(config, task, shared, s) for s in SEEDS])
    assert local_ray.workers == 2
    assert [trial_record("hold", t) for t in trials] == serial_records
    assert len({r["traces_sha256"] for r in serial_records}) == len(SEEDS)  # each seed its own run


def report_then_trial(pid_folder, config, task, recording, seed):
    """A trial that first says which worker runs it (a file named by its pid)."""
    Path(pid_folder, f"{seed}-{os.getpid()}").touch()
    return copy_trial(config, task, recording, seed)


def test_a_killed_worker_s_trial_runs_again_and_counts_once(setup, serial_records, local_ray, tmp_path):
    config, task = setup
    shared = local_ray.put(hold(config))
    killed = []

    def kill_the_first_worker():
        deadline = time.monotonic() + 60
        while not killed and time.monotonic() < deadline:
            for name in os.listdir(tmp_path):
                seed, pid = (int(v) for v in name.split("-"))
                os.kill(pid, signal.SIGKILL)  # mid-trial: the file is written before the trial
                killed.append(seed)
                break
            time.sleep(0.01)

    killer = threading.Thread(target=kill_the_first_worker, daemon=True)
    killer.start()
    calls = [(str(tmp_path), config, task, shared, s) for s in SEEDS]
    trials = local_ray.map(report_then_trial, calls)
    killer.join(5)
    assert len(killed) == 1
    runs = sorted(int(name.split("-")[0]) for name in os.listdir(tmp_path))
    assert runs.count(killed[0]) == 2  # it ran again ...
    assert [trial_record("hold", t) for t in trials] == serial_records  # ... and counted once


def test_a_dead_cluster_address_is_one_line_and_exit_2_at_once():
    start = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "retouch_console.cli", "evaluate", "--trials", "1", "--no-progress",
         "--ray-address", "127.0.0.1:1"],
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: --ray-address 127.0.0.1:1: no Ray cluster answers there (Connection refused)"
    ]
    assert time.monotonic() - start < 30


def test_workers_and_an_address_together_are_refused(monkeypatch):
    from retouch_console.cli import main

    assert main(["evaluate", "--workers", "2", "--ray-address", "127.0.0.1:1"]) == 2


def test_ctrl_c_stops_the_trials_and_leaves_no_ray_process(tmp_path):
    from retouch_console.tools.synthetic import synthetic_policy

    before = ray_pids()
    policy = synthetic_policy(tmp_path / "policies" / "wander", duration=20.0)  # trials of 20 s
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "retouch_console.cli", "evaluate", "--policy", str(policy), "--trials", "4",
         "--no-progress", "--workers", "2"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
    )
    lines = []
    try:
        for line in proc.stdout:
            lines.append(line)
            if line.startswith("seeds:"):  # Ray runs, the trials are submitted now
                break
        started = ray_pids() - before
        time.sleep(1.0)
        proc.send_signal(signal.SIGINT)
        proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert any(line.startswith("workers: a local Ray, 2 CPUs") for line in lines), lines
    assert started, "no Ray process was seen while the trials ran"
    assert proc.returncode == 130
    assert not gone(ray_pids() - before)
