"""``retouch-console console`` stopped with SIGTERM: it ends, and nothing shared is left behind.

The console runs in its own process group; the test waits for its URL, sends SIGTERM to the
whole group (as ``timeout`` or a service manager does: the loop's processes get it too) and
checks the exit status and that the interpreter's resource tracker reported no leaked
semaphore or shared-memory block. Ctrl-C and a killed loop are covered by
tests/runtime/test_door_signals.py. The timeout is a hang guard, not a timing.
"""

import os
import signal
import subprocess
import sys

import pytest

from retouch_console.tools.console_driver import free_port


@pytest.mark.slow
def test_sigterm_stops_the_console_cleanly(tmp_path):
    port = free_port()
    command = [sys.executable, "-m", "retouch_console.cli", "console", "--no-demo", "--port", str(port)]
    proc = subprocess.Popen(
        [*command, "--data-dir", str(tmp_path)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        lines = []
        for line in proc.stdout:
            lines.append(line)
            if "Ctrl-C stops the console" in line:
                break
        assert any(f"http://127.0.0.1:{port}" in line for line in lines), lines
        os.killpg(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    assert proc.returncode == 0, err[-2000:]
    assert "stopping" in err
    assert "resource_tracker" not in err and "leaked" not in err, err[-2000:]
    assert "Traceback" not in err, err[-2000:]
