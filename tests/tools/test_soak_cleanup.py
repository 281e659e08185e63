"""``bench soak`` whose page cannot open in time: one ``error:`` line, exit 2, nothing left.

The soak runs as the command it is (its own process, a paced console, a headless Chromium) with
a page timeout far too short for any page. It must say so in one line (how long it waited, what
to try) and end everything it started: every process it started (the loop's, the recorder's,
Chromium's, playwright's driver: found by a mark in their environment, which they inherit, or
by their temporary folder, so that even one orphaned on the way is found) and every
shared-memory block and semaphore. Where
this test may mount, the soak gets a /dev/shm of its own (a mount namespace), so that nothing
another program does meanwhile counts; elsewhere /dev/shm is compared before and after.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import uuid
from pathlib import Path

import pytest
from waiting import wait_until

from retouch_console.tools.browser import chromium_path

#: Runs the command with a private /dev/shm and writes what it left there to $SHM_LEFT.
PRIVATE_SHM = 'mount -t tmpfs tmpfs /dev/shm || exit 99; "$@"; rc=$?; ls -A /dev/shm > "$SHM_LEFT"; exit $rc'


def marked(mark: str, folder: Path) -> list[str]:
    """The processes whose environment holds ``mark`` or whose command line names ``folder``
    (Chromium's helpers start with an environment of their own, but name their profile, which
    playwright makes in the temporary folder): pid and command line."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/environ", "rb") as f:
                environ = f.read().split(b"\0")
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                command = f.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if mark.encode() in environ or str(folder) in command:
            found.append(f"{entry} {command[:100]}")
    return found


def private_shm_works() -> bool:
    if os.geteuid() != 0 or shutil.which("unshare") is None:
        return False
    done = subprocess.run(["unshare", "-m", "sh", "-c", "mount -t tmpfs tmpfs /dev/shm"], capture_output=True)
    return done.returncode == 0


def test_a_page_that_does_not_open_in_time_ends_the_soak_in_one_line_and_leaves_nothing(tmp_path):
    try:
        import playwright.sync_api  # noqa: F401

        chromium_path()
    except Exception as exc:
        pytest.skip(f"no headless browser here: {exc}")
    mark = f"RETOUCH_SOAK_TEST={uuid.uuid4().hex}"
    # The soak's temporary folder: its browser's profile goes there (a short path: Chromium's
    # socket in it must fit a socket address).
    temporary = Path(tempfile.mkdtemp(prefix="soak-", dir="/tmp" if os.path.isdir("/tmp") else None))
    env = {**os.environ, mark.split("=")[0]: mark.split("=")[1], "SHM_LEFT": str(tmp_path / "left")}
    env["TMPDIR"] = str(temporary)
    command = [sys.executable, "-m", "retouch_console.cli", "bench", "soak", "--minutes", "0.1"]
    command += ["--baseline-seconds", "0", "--page-timeout", "0.001", "--data-dir", str(tmp_path / "data")]
    private = private_shm_works()
    shm_before = set(os.listdir("/dev/shm"))
    if private:
        command = ["unshare", "-m", "sh", "-c", PRIVATE_SHM, "sh", *command]
    try:
        done = subprocess.run(command, env=env, capture_output=True, text=True, timeout=600)
    finally:
        shutil.rmtree(temporary, ignore_errors=True)

    assert done.returncode == 2, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error: ")]
    assert len(errors) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "did not open within 0.001 s" in errors[0] and "--page-timeout" in errors[0]
    wait_until(
        lambda: not marked(mark, temporary),
        30.0,
        "the soak's processes to end",
        describe=lambda: marked(mark, temporary),
    )
    if private:
        assert Path(env["SHM_LEFT"]).read_text().split() == []
    else:
        assert set(os.listdir("/dev/shm")) - shm_before == set()
