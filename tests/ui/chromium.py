"""One headless Chromium (Debian's, driven with playwright) for the browser test modules that run
one after another, instead of a launch (and a driver) per module. Every page is still a browser
context of its own (no cookies, storage or cache in common), and each module opens and closes
its own pages.

The browser is launched by the first module that asks for it (the ``browser`` fixture of
``tests/ui/conftest.py``) and closed once the next test is in another module and does not use it:
while playwright's sync API runs, the test process's main thread holds its asyncio loop, so no
other test may start a playwright or an ``asyncio.run`` of its own in the meantime.
"""

from __future__ import annotations

import os
import threading

import pytest

from retouch_console.errors import RetouchError
from retouch_console.tools.browser import CHROMIUM_ARGS, chromium_path
from tests.waiting import wait_until

#: A site's name that an attacker's DNS points at 127.0.0.1 (test_browser_origin's DNS rebinding);
#: the browser resolves it so for every module, which none but that one uses.
REBOUND = "rebind.example"
ARGS = (*CHROMIUM_ARGS, f"--host-resolver-rules=MAP {REBOUND} 127.0.0.1")

#: A style sheet, from the document's start, that takes every canvas (the 3D view's, the plots')
#: out of the layout: for a page whose test looks at neither, so that a software-rendered page
#: spends the machine's two cores on what the test looks at instead of redrawing the scene.
HIDE_CANVAS = """document.addEventListener('DOMContentLoaded', () => {
  const style = document.createElement('style');
  style.textContent = 'canvas { display: none !important; }';
  document.head.appendChild(style);
});"""

#: The mark of a page's renderer among the browser's processes.
RENDERER = ("--type=renderer",)
#: How long [s] the browser's processes and playwright's thread get to end once it is closed.
CLOSE_S = 20.0


def _stat(pid: int) -> list[str] | None:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().rsplit(")", 1)[1].split()
    except OSError:
        return None


def _tree(roots: set[int]) -> set[int]:
    """``roots`` and their live descendants (Linux /proc; zombies, already dead, left out)."""
    parents: dict[int, list[int]] = {}
    for entry in os.listdir("/proc"):
        fields = _stat(int(entry)) if entry.isdigit() else None
        if fields is not None and fields[0] != "Z":
            parents.setdefault(int(fields[1]), []).append(int(entry))
    found, todo = set(), list(roots)
    while todo:
        pid = todo.pop()
        if pid not in found:
            found.add(pid)
            todo += parents.get(pid, [])
    return {pid for pid in found if (fields := _stat(pid)) is not None and fields[0] != "Z"}


def _direct_children() -> set[int]:
    me = str(os.getpid())
    return {int(e) for e in os.listdir("/proc") if e.isdigit() and (_stat(int(e)) or [None, None])[1] == me}


def _is_playwright(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return b"playwright" in f.read()
    except OSError:
        return False


class SharedChromium:
    """The launched browser, its playwright, and what the leftover checks are to leave alone
    while it runs (``kept``: the session's registry of tests/conftest.py)."""

    def __init__(self) -> None:
        self.browser = None
        self._manager = None
        self._kept = None
        self._drivers: set[int] = set()
        self._threads: set[int] = set()

    def open(self, kept):
        """The browser, launched now unless it runs already (skips where there is no Chromium)."""
        if self.browser is not None:
            return self.browser
        try:
            path = chromium_path()
        except RetouchError as exc:
            pytest.skip(str(exc))
        from playwright.sync_api import sync_playwright

        children, threads = _direct_children(), {t.ident for t in threading.enumerate()}
        manager = sync_playwright()
        playwright = manager.start()
        try:
            browser = playwright.chromium.launch(executable_path=path, args=list(ARGS), headless=True)
        except BaseException:
            manager.__exit__(None, None, None)
            raise
        self.browser, self._manager, self._kept = browser, manager, kept
        # playwright's driver and all below it but the pages' renderers (a page left open is a
        # leftover as before), and the thread that waits for the driver
        self._drivers = {pid for pid in _direct_children() - children if _is_playwright(pid)}
        self._threads = {t.ident for t in threading.enumerate()} - threads
        kept.trees.update(dict.fromkeys(self._drivers, RENDERER))
        kept.threads |= self._threads
        return browser

    def close(self) -> None:
        """Close the browser and its playwright; fail unless their processes and thread end."""
        if self.browser is None:
            return
        browser, manager, self.browser, self._manager = self.browser, self._manager, None, None
        pids = _tree(self._drivers)  # the driver and everything the browser still runs
        try:
            browser.close()
        finally:
            manager.__exit__(None, None, None)
            try:
                wait_until(
                    lambda: not _tree(pids) and not self._live_threads(),
                    CLOSE_S,
                    "the shared browser's processes and thread to end",
                    interval=0.05,
                    describe=lambda: f"still running: {sorted(_tree(pids))}, threads {self._live_threads()}",
                )
            finally:
                for pid in self._drivers:
                    self._kept.trees.pop(pid, None)
                self._kept.threads -= self._threads
                self._drivers, self._threads = set(), set()

    def _live_threads(self) -> list[str]:
        return [t.name for t in threading.enumerate() if t.ident in self._threads and t.is_alive()]


CHROMIUM = SharedChromium()
