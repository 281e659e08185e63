"""The morning in Chromium (issue 23): popups, keys, a stalled page, the timeline's instant.

A plot's full view (a Mantine modal over the whole page) covered the E-STOP button, and Escape,
pressed to close it, was the e-stop's key. Now Escape only closes popups, the e-stop's key is
Shift+Space, and the button's dock stays above every popup. A page whose console stopped sending
says so by itself; J / L move the timeline's box with the instant.
"""

from __future__ import annotations

import pytest

from retouch_console.ui.loop_events import is_loop_safe
from tests.ui.conftest import record_take, running_console, settle
from tests.ui.test_browser import CONSOLE, TIMEOUT_S, client_of, open_page, settle_live, slider_input, until
from tests.ui.test_browser import browser as browser  # noqa: F401  (the module's Chromium)

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def live(tmp_path_factory):
    """A console in real time with a short take, its update thread streaming to the pages."""
    root = tmp_path_factory.mktemp("popup-recordings")
    with running_console(root, paced=False) as fast:
        name = record_take(fast, seconds=1.0)
    with running_console(root, paced=True) as app:
        assert app.refresh_recordings(None).ok
        settle(app)
        app.select(name)
        app.take_name = name
        app.start()
        CONSOLE[:] = [app]
        yield app
        app.close()


@pytest.fixture(scope="module")
def operator(browser, live):  # noqa: F811
    page = open_page(browser, live)
    cid = client_of(live, set())
    until(lambda: live.arbiter.holder is not None, what="a holder")
    live.arbiter.take(cid)
    yield page, cid
    page.close()


def focus_the_page(page) -> None:
    """Focus on the page's text (never a field: viser's hotkeys ignore keys typed into one)."""
    page.get_by_text("Period error").first.click()


#: Whether the e-stop button's centre is the button itself (nothing over it) in the page.
ESTOP_ON_TOP = """(uid) => {
  const b = document.getElementById(uid);
  const r = b.getBoundingClientRect();
  const top = document.elementFromPoint(r.x + r.width / 2, r.y + r.height / 2);
  return b.contains(top);
}"""


def open_plot_full_view(page):
    plot = page.locator(".uplot-container").first
    plot.hover()
    plot.locator("button").first.click()
    page.locator(".mantine-Modal-content").wait_for()


def test_escape_closes_a_plots_full_view_without_stopping_and_the_estop_stays_on_top(operator, live):
    page, _ = operator
    settle_live(live)
    uid = live.estop._impl.uuid
    open_plot_full_view(page)
    assert page.evaluate(ESTOP_ON_TOP, uid)  # the full view does not cover the button
    page.keyboard.press("Escape")
    page.locator(".mantine-Modal-content").wait_for(state="detached")
    # Escape reached the page (the view closed) and the loop is still running, unstopped
    assert live.runtime.state().safety.state == "ok"
    # the e-stop key, pressed with the full view open, stops
    open_plot_full_view(page)
    page.keyboard.press("Shift+Space")
    until(lambda: live.runtime.state().safety.state != "ok", what="the e-stop key's stop")
    page.keyboard.press("Escape")
    settle_live(live)
    # the button itself, clicked through where the full view would be
    open_plot_full_view(page)
    page.get_by_role("button", name="EMERGENCY STOP").click(timeout=10_000)
    until(lambda: live.runtime.state().safety.state != "ok", what="the button's stop")
    page.keyboard.press("Escape")
    settle_live(live)


def test_the_keys_line_and_the_hint_name_the_estop_key(operator, live):
    page, _ = operator
    page.get_by_text("Shift+Space emergency stop").first.wait_for()
    assert "Esc" not in live.push_pad.keys_line.content
    assert "Shift+Space" in live.estop.hint


def test_every_buffer_wakes_its_sender_on_the_loop(operator, live):
    assert is_loop_safe(live.server)  # the broadcast buffer and the page's own


def test_j_and_l_move_the_timelines_box_with_the_instant(operator, live):
    page, _ = operator
    settle_live(live)
    live.select(live.take_name)
    box = slider_input(page, live.controls.timeline)
    until(lambda: box.input_value() in ("0", "0.00", "0.0"), what="the box at 0")
    focus_the_page(page)
    for _ in range(3):
        page.keyboard.press("l")
    until(lambda: abs(live.scrub_time - 0.3) < 1e-6, what="three steps")
    until(lambda: abs(float(box.input_value() or 0) - 0.3) < 1e-6, what="the box to follow J / L")


def test_a_page_that_gets_no_new_state_says_so(browser, live):  # noqa: F811
    page = open_page(browser, live)
    try:
        stale = page.locator("[data-stale]")
        stale.wait_for(state="attached")
        assert not stale.is_visible()  # states arrive 30 times a second
        live.close()  # the update thread stops: the page gets nothing new
        stale.wait_for(state="visible", timeout=TIMEOUT_S * 1000)
        assert "no new state" in stale.inner_text()
    finally:
        live.start()
        page.close()
