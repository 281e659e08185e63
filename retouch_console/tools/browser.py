"""A headless Chromium on the console's page (Debian's browser, driven by playwright).

For the benchmark and the documentation's screenshots. Never downloads a browser: it uses the
system's ``/usr/bin/chromium`` (or ``RETOUCH_CHROMIUM``) and says so when it is missing.
"""

from __future__ import annotations

import os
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


@contextmanager
def headless_browser():
    """A launched headless Chromium (playwright ``Browser``), closed on exit."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        raise RetouchError("playwright is not installed (pip install playwright)") from None
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium_path(), args=list(CHROMIUM_ARGS), headless=True)
        try:
            yield browser
        finally:
            browser.close()


def open_page(
    browser, url: str, *, width: int = 1600, height: int = 1000, timeout_s: float = 60.0, before_load=None
):
    """A page on ``url``, returned once it stopped saying "Connecting..." and shows the e-stop.

    ``before_load(page)`` runs before the page loads (e.g. to watch its websocket from the start).
    """
    page = browser.new_page(viewport={"width": width, "height": height})
    if before_load is not None:
        before_load(page)
    page.goto(url)
    page.wait_for_function(
        "() => !document.body.innerText.includes('Connecting')", timeout=int(timeout_s * 1000)
    )
    page.get_by_role("button", name="EMERGENCY STOP").wait_for(timeout=int(timeout_s * 1000))
    return page


def dismiss_notifications(page) -> None:
    """Close the page's notifications (e.g. the software-WebGL warning) before a screenshot."""
    page.evaluate(
        """() => document.querySelectorAll('[class*="Notification-root"] button')
                   .forEach((b) => b.click())"""
    )
