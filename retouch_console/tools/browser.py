"""A headless Chromium on the console's page (Debian's browser, driven by playwright).

For the benchmark and the documentation's screenshots. Never downloads a browser: it uses the
system's ``/usr/bin/chromium`` (or ``RETOUCH_CHROMIUM``) and says so when it is missing.
"""

from __future__ import annotations

import os
import signal
import time
from contextlib import contextmanager

from retouch_console.errors import RetouchError

CHROMIUM_ARGS = (
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
)


def chromium_path() -> str:
    path = os.environ.get("RETOUCH_CHROMIUM", "/usr/bin/chromium")
    if not os.path.exists(path):
        raise RetouchError(f"{path}: no Chromium here (install Debian's 'chromium' or set RETOUCH_CHROMIUM)")
    return path


#: Seconds the browser's processes get to end after it was closed, before they are killed.
CLOSE_WAIT_S = 5.0
#: Seconds a console's page may take to open (to load and connect) before it counts as failed.
PAGE_TIMEOUT_S = 60.0


@contextmanager
def headless_browser():
    """A launched headless Chromium (playwright ``Browser``), closed on exit, whatever ends the
    block (an error, Ctrl-C): the browser is closed, then playwright's driver, then any process
    of theirs still there (a driver gone without closing its browser leaves it running) is
    killed."""
    try:
        from playwright.sync_api import Error as PlaywrightError
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise RetouchError("playwright is not installed (pip install playwright)") from None
    before = set(_children(os.getpid()))
    started: dict[int, str | None] = {}
    try:
        with sync_playwright() as p:
            started = _tree(dict.fromkeys(set(_children(os.getpid())) - before))  # the driver
            try:
                browser = p.chromium.launch(
                    executable_path=chromium_path(), args=list(CHROMIUM_ARGS), headless=True
                )
            except PlaywrightError as exc:  # its log follows on many lines: the first says it
                raise RetouchError(f"Chromium did not start: {str(exc).splitlines()[0]}") from None
            started = _tree(started)
            try:
                yield browser
            finally:
                started = _tree(started)  # the browser's own processes, started since
                try:
                    browser.close()
                except Exception:  # its driver is gone (Ctrl-C reaches it too): killed below
                    pass
    finally:
        _end(started)


def open_page(
    browser,
    url: str,
    *,
    width: int = 1600,
    height: int = 1000,
    timeout_s: float = PAGE_TIMEOUT_S,
    before_load=None,
):
    """A page on ``url``, returned once it stopped saying "Connecting..." and shows the e-stop.

    ``before_load(page)`` runs before the page loads (e.g. to watch its websocket from the start).
    A page that does not get there within ``timeout_s`` [s] (from the start of its load) is
    closed and a RetouchError says so.
    """
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    page = browser.new_page(viewport={"width": width, "height": height})
    if before_load is not None:
        before_load(page)
    deadline = time.monotonic() + timeout_s

    def left_ms() -> float:
        return max(1.0, 1000.0 * (deadline - time.monotonic()))

    try:
        page.goto(url, timeout=left_ms())
        page.wait_for_function("() => !document.body.innerText.includes('Connecting')", timeout=left_ms())
        page.get_by_role("button", name="EMERGENCY STOP").wait_for(timeout=left_ms())
    except PlaywrightTimeout:
        page.close()
        raise RetouchError(f"the console's page {url} did not open within {timeout_s:g} s") from None
    return page


def _parents() -> dict[int, list[int]]:
    """Every process's children, by parent pid (Linux /proc)."""
    children: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                with open(f"/proc/{entry}/stat") as f:
                    parent = int(f.read().rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                continue
            children.setdefault(parent, []).append(int(entry))
    return children


def _children(pid: int) -> list[int]:
    """The processes whose parent is ``pid``."""
    return _parents().get(pid, [])


def _tree(pids: dict[int, str | None]) -> dict[int, str | None]:
    """``pids`` and every process below them now, each with its start time (None in ``pids``:
    read now), so that a pid reused by another process after one of them ended is never taken
    for it."""
    from retouch_console.backend.runtime.leftovers import start_time

    children = _parents()
    out = {pid: born or start_time(pid) for pid, born in pids.items()}
    todo = list(out)
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in out:
                out[child] = start_time(child)
                todo.append(child)
    return out


def _end(pids: dict[int, str | None]) -> None:
    """Wait up to :data:`CLOSE_WAIT_S` for ``pids`` to end, then kill those still running."""
    deadline = time.monotonic() + CLOSE_WAIT_S
    while (
        alive := [pid for pid, born in pids.items() if _running(pid, born)]
    ) and time.monotonic() < deadline:
        time.sleep(0.05)
    for pid in alive:
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def _running(pid: int, born: str | None) -> bool:
    """Whether ``pid`` still runs as the process that started at ``born`` (a zombie, ended but
    not yet reaped, does not)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return False
    return fields[0] != "Z" and born is not None and fields[19] == born
