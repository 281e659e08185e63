"""A node leaving a Ray cluster mid-trial: a head and a second node started with ``ray start``
on 127.0.0.1 (one CPU each); the second node's raylet and the worker running a trial on it are
killed while the trial runs. The trial runs again on the head, the results are the serial ones
bit for bit, each trial counted once, and no Ray process is left.

Its own module: ``ray stop --force`` at its end must not meet another module's local Ray."""

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from retouch_console.backend.fanout import SerialFanout, open_fanout
from retouch_console.backend.tasks.evaluation import trial_record
from retouch_console.backend.tasks.task_config import load_task
from retouch_console.backend.tasks.trial import copy_trial, still_recording
from retouch_console.robot import load_robot
from tests.fanout.test_ray_fanout import gone, processes_with, ray_pids

ray = pytest.importorskip("ray")
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])

SEEDS = [21, 22, 23, 24]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def ray_command(*args: str) -> None:
    ray_cli = Path(sys.executable).with_name("ray")
    done = subprocess.run([str(ray_cli), *args], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]


def report_then_trial(folder, config, task, recording, seed):
    """A trial that first says which worker on which node runs it (a file named by them)."""
    import ray as worker_ray

    node = worker_ray.get_runtime_context().get_node_id()
    Path(folder, f"{seed}-{os.getpid()}-{node}").touch()
    time.sleep(0.5)  # so the node is killed while the trial runs
    return copy_trial(config, task, recording, seed)


@pytest.fixture
def two_nodes():
    """A head (1 CPU) and a second node (1 CPU, its raylet told apart by its port); yields
    (address, the second node's raylet mark); stops both, whatever the test did."""
    before = ray_pids()
    port, node_port = free_port(), free_port()
    try:
        ray_command("start", "--head", f"--port={port}", "--num-cpus=1", "--disable-usage-stats")
        ray_command("start", f"--address=127.0.0.1:{port}", "--num-cpus=1",
                    f"--node-manager-port={node_port}", "--disable-usage-stats")
        yield f"127.0.0.1:{port}", f"--node_manager_port={node_port}".encode()
    finally:
        ray_command("stop", "--force")
        assert not gone(ray_pids() - before), "the cluster left Ray processes behind"


def test_a_node_leaving_mid_trial_loses_nothing_and_counts_nothing_twice(two_nodes, tmp_path):
    address, second_raylet = two_nodes
    config, task = load_robot(), load_task()
    recording = still_recording(config, 0.4)
    serial = [trial_record("hold", t) for t in SerialFanout().map(
        copy_trial, [(config, task, recording, s) for s in SEEDS])]
    fanout = open_fanout(workers=None, address=address)
    head = ray.get_runtime_context().get_node_id()  # the command's own node: the head
    killed: list[str] = []

    def kill_the_second_node():
        deadline = time.monotonic() + 60
        while not killed and time.monotonic() < deadline:
            for name in os.listdir(tmp_path):
                seed, pid, node = name.split("-")
                if node != head:
                    for raylet in processes_with(second_raylet):
                        os.kill(raylet, signal.SIGKILL)
                    os.kill(int(pid), signal.SIGKILL)
                    killed.append(seed)
                    break
            time.sleep(0.01)

    killer = threading.Thread(target=kill_the_second_node, daemon=True)
    killer.start()
    try:
        trials = fanout.map(report_then_trial, [(str(tmp_path), config, task, recording, s) for s in SEEDS])
    finally:
        fanout.close()
    killer.join(5)
    assert len(killed) == 1, "no trial ran on the second node"
    runs = sorted(name.split("-")[0] for name in os.listdir(tmp_path))
    assert runs.count(killed[0]) == 2  # it ran again, on the head ...
    assert [trial_record("hold", t) for t in trials] == serial  # ... and counted once
