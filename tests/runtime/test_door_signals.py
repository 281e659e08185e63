"""The loop's processes end cleanly however the program holding the door is stopped.

A script holding a :class:`Runtime` runs in its own process group; the test stops it as a
terminal's Ctrl-C does (SIGINT to the whole group), as a service manager does (SIGTERM to the
group), or kills the loop's process outright (kill -9), and checks that every process ends and
that the interpreter's resource tracker has nothing to report: every semaphore and
shared-memory block was released by its owner. The timeouts are hang guards, not timings.
"""

import os
import signal
import subprocess
import sys
import textwrap

import pytest

SCRIPT = textwrap.dedent(
    """
    import signal, sys, time
    from retouch_console.backend.runtime import Runtime, RuntimeOptions

    def stop(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    runtime = Runtime(RuntimeOptions(data_root=sys.argv[1], paced=True, overrun_watchdog=False))
    try:
        runtime.start()
        print("ready", runtime._process.pid, runtime._resources.pids[0], flush=True)
        while runtime.running:
            time.sleep(0.05)
        print("loop ended", flush=True)
    except KeyboardInterrupt:
        print("interrupted", flush=True)
    finally:
        runtime.stop()
    """
)


def start_script(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT, str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,  # its own process group, as a terminal's foreground job
    )
    line = proc.stdout.readline()
    if not line.startswith("ready"):
        proc.kill()
        pytest.fail(f"the script did not start: {line!r} {proc.communicate(timeout=30)[1][-2000:]}")
    _, loop_pid, recorder_pid = line.split()
    return proc, int(loop_pid), int(recorder_pid)


def finish(proc) -> tuple[str, str]:
    """Its remaining output, once it and every process holding its stderr (the tracker) ended."""
    try:
        return proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("the processes did not end within 60 s")


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["ctrl-c", "sigterm"])
def test_a_signal_to_the_group_stops_in_order_and_leaks_nothing(tmp_path, signum):
    # Ctrl-C in a terminal, `timeout`, a service manager: every process of the group gets it.
    proc, loop_pid, recorder_pid = start_script(tmp_path)
    os.killpg(proc.pid, signum)
    out, err = finish(proc)
    assert proc.returncode == 0, err[-2000:]
    assert "interrupted" in out
    assert "resource_tracker" not in err and "leaked" not in err, err[-2000:]
    assert "Traceback" not in err, err[-2000:]  # the loop's processes are not interrupted halfway
    assert not alive(loop_pid) and not alive(recorder_pid)


@pytest.mark.slow
def test_a_killed_loop_leaves_nothing_behind(tmp_path):
    proc, loop_pid, recorder_pid = start_script(tmp_path)
    os.kill(loop_pid, signal.SIGKILL)  # a hard crash: the loop's process releases nothing itself
    out, err = finish(proc)
    assert proc.returncode == 0, err[-2000:]
    assert "loop ended" in out
    assert "resource_tracker" not in err and "leaked" not in err, err[-2000:]
    assert not alive(recorder_pid)  # its orphaned recorder was ended by the door
