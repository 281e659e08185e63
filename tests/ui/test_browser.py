"""The console in a real headless Chromium (Debian's), driven with playwright.

One console (the session's, unpaced simulation) with its update thread running, one page for
the operator and a second for a watcher. What the page cannot script (dragging the 3D handle)
goes through the scene's own handle API, which runs the same callbacks a drag runs.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from retouch_console.backend.runtime.commands import Mode
from retouch_console.ui.loop_events import is_loop_safe
from tests.ui.chromium import HIDE_CANVAS
from tests.ui.conftest import record_take, running_console, settle

pytestmark = pytest.mark.browser

#: Generous limits: on a loaded 2-core machine a software-rendered page answers slowly (hang guards only).
TIMEOUT_S = 240.0


#: The console under test, so a timeout can say what it last told its users.
CONSOLE = []


def until(predicate, timeout: float = TIMEOUT_S, what: str = "condition"):
    """Poll ``predicate()`` until true (a hang guard, not a timing assertion)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    said = CONSOLE[0].events.items[-4:] if CONSOLE else []
    raise AssertionError(f"timed out waiting for {what}; the console last said {said}")


@pytest.fixture(scope="module")
def recorded(tmp_path_factory) -> tuple:
    """A store holding a take, recorded as fast as possible (in real time it would cost the
    suite its 30 s): (folder, name)."""
    root = tmp_path_factory.mktemp("browser-recordings")
    with running_console(root, paced=False) as fast:
        # Long enough that a ReTouch of it outlasts a few slow clicks in a software-rendered page.
        name = record_take(fast, seconds=30.0)
    return root, name


@pytest.fixture(scope="module")
def paced(recorded):
    """A console in real time: a browser with software rendering shares the two cores with it."""
    with running_console(recorded[0], paced=True) as app:
        yield app


@pytest.fixture(scope="module")
def take(paced, recorded) -> str:
    assert paced.refresh_recordings(None).ok
    return recorded[1]


@pytest.fixture(scope="module")
def live(paced, take):
    """The console with its update thread streaming to the pages."""
    settle(paced)
    paced.select(take)
    paced.start()
    CONSOLE[:] = [paced]
    yield paced
    paced.close()


def open_page(browser, app, *, canvas: bool = True):
    """The console's page, loaded and connected; ``canvas=False`` for a page whose test looks at
    neither the 3D view nor the plots (see HIDE_CANVAS)."""
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.set_default_timeout(TIMEOUT_S * 1000)
    if not canvas:
        page.add_init_script(HIDE_CANVAS)
    page.goto(f"http://127.0.0.1:{app.server.get_port()}")
    page.wait_for_function("() => !document.body.innerText.includes('Connecting')")
    page.get_by_role("button", name="EMERGENCY STOP").wait_for()
    return page


def client_of(app, known: set[int]) -> int:
    """The id of the client that connected after ``known``."""
    new = until(lambda: set(app.server.get_clients()) - known, what="the client")
    return next(iter(new))


@pytest.fixture(scope="module")
def operator(browser, live):
    page = open_page(browser, live)
    cid = client_of(live, set())
    until(lambda: live.arbiter.holder is not None, what="a holder")
    live.arbiter.take(cid)
    yield page, cid
    page.close()


def slider_input(page, handle):
    """The number box beside a viser slider (the slider's root has the handle's uuid as id)."""
    row = page.locator(f'[id="{handle._impl.uuid}"]').locator("xpath=..")
    return row.locator("input.mantine-NumberInput-input")


def test_page_has_estop_status_and_no_share_button(operator, live):
    page, _ = operator
    assert page.get_by_role("button", name="EMERGENCY STOP").is_visible()
    assert page.get_by_text("Period error").first.is_visible()
    assert page.get_by_text("Share").count() == 0


#: Each joint's bar row, and the visible part of the panel that scrolls it, in page pixels.
BAR_BOXES = """() => {
  const rows = [...document.querySelectorAll('[data-joint]')];
  if (rows.length === 0) return null;
  let box = rows[0].parentElement;
  while (box && !['auto', 'scroll'].includes(getComputedStyle(box).overflowY)) box = box.parentElement;
  const view = box.getBoundingClientRect();
  return {
    rows: rows.map((r) => [r.dataset.joint, r.getBoundingClientRect().top, r.getBoundingClientRect().bottom]),
    view: [view.top, view.top + box.clientHeight, box.scrollTop],
    window: window.innerHeight,
  };
}"""


def test_every_joints_force_bar_is_in_view_without_scrolling(operator, live):
    page, _ = operator
    n = live.config.n_joints
    page.locator(f'[data-joint="J{n}"]').wait_for()
    page.get_by_text("Safety").first.wait_for()  # the status above the bars is in
    boxes = page.evaluate(BAR_BOXES)
    top, bottom, scrolled = boxes["view"]
    assert [r[0] for r in boxes["rows"]] == [f"J{j + 1}" for j in range(n)]
    assert scrolled == 0
    for joint, row_top, row_bottom in boxes["rows"]:
        assert top <= row_top and row_bottom <= min(bottom, boxes["window"]), (joint, boxes)


def test_select_and_scrub_pose_the_ghost(operator, live, take):
    page, _ = operator
    box = page.get_by_label("Recording")
    box.click()
    page.get_by_role("option", name=take, exact=True).click()
    until(lambda: live.loaded is not None and live.loaded.name == take, what="the selection")
    before = live.scene.arms["leader"].angles.copy()
    t = round(0.8 * live.loaded.duration, 2)
    field = slider_input(page, live.controls.timeline)
    field.fill(str(t))
    field.press("Enter")
    until(lambda: abs(live.scrub_time - t) < 0.02, what="the scrub")
    until(lambda: not np.array_equal(live.scene.arms["leader"].angles, before), what="the ghost to move")
    assert live.plots.cursor == pytest.approx(t, abs=0.02)


def test_play_moves_the_follower(operator, live):
    page, _ = operator
    before = live.runtime.state().units["follower"].angle.copy()
    page.get_by_role("button", name="Play", exact=True).click()
    until(lambda: live.runtime.state().mode == Mode.PLAY, what="play")
    until(
        lambda: np.max(np.abs(live.runtime.state().units["follower"].angle - before)) > 1e-3,
        what="the follower to move",
    )
    page.get_by_role("button", name="Stop", exact=True).click()
    until(lambda: live.runtime.state().mode == Mode.IDLE, what="idle")


#: ReTouch at the slowest speed in the save test: the take's 30 s last 120 s of real time, so
#: Save from a slow software-rendered page on a busy machine still comes before the take's end.
SLOWEST = 0.25


def test_retouch_alpha_handle_and_save(operator, live, take):
    page, cid = operator
    settle_live(live)
    live.select(take)
    assert live.set_speed(SLOWEST).ok
    try:
        retouch_and_save(page, cid, live, take)
    finally:
        live.set_speed(1.0)


def retouch_and_save(page, cid, live, take):
    page.get_by_role("button", name="ReTouch", exact=True).click()
    until(lambda: live.runtime.state().mode == Mode.RETOUCH, what="retouch")
    until(lambda: live.runtime.state().phase == "run", what="retouch to run")
    # The 3D drag cannot be scripted in a headless canvas: move the handle as a drag does.
    target = live.scene.handle.position + np.array([0.0, 0.0, 0.015])
    live.scene.move_handle(target, live.scene.handle.wxyz, cid)
    until(lambda: live.runtime.state().hand_targets["editor"] is not None, what="the editor's target")
    field = slider_input(page, live.controls.alpha)
    field.fill("0.8")
    field.press("Enter")
    until(lambda: abs(live.runtime.state().alpha - 0.8) < 1e-9, what="the backend to take α")
    page.get_by_role("button", name="Save", exact=True).click()
    until(lambda: live.loaded is not None and live.loaded.name != take, what="the new recording")
    edited = live.store.load(live.loaded.name)
    assert edited.meta.parent == take and edited.meta.operation == "retouched"
    assert edited.meta.speed_factor == pytest.approx(SLOWEST)  # recorded in real time at ×0.25
    natural_end = live.store.load(take).duration / SLOWEST  # where the take would have ended itself
    assert edited.duration < natural_end  # Save ended it, not the recording's end
    page.get_by_text(f"'{live.loaded.name}'").first.wait_for(timeout=TIMEOUT_S * 1000)


def test_emergency_stop(operator, live):
    page, _ = operator
    page.get_by_role("button", name="EMERGENCY STOP").click()
    until(lambda: live.runtime.state().safety.state != "ok", what="the safe stop")
    page.get_by_text("emergency stop").first.wait_for(timeout=TIMEOUT_S * 1000)
    settle_live(live)


def test_a_second_client_acts_only_after_taking_control(browser, operator, live, take):
    page, cid = operator
    settle_live(live)
    watcher = open_page(browser, live, canvas=False)  # the operator's page draws the scene
    try:
        other = client_of(live, {cid})
        assert live.arbiter.holder == cid
        mode_before = live.runtime.state().mode
        watcher.get_by_role("button", name="Play", exact=True).click()
        watcher.get_by_text("holds control").first.wait_for(timeout=TIMEOUT_S * 1000)
        assert live.runtime.state().mode == mode_before
        watcher.get_by_role("button", name="Take control").click()
        until(lambda: live.arbiter.holder == other, what="the hand-over")
        watcher.get_by_role("button", name="Play", exact=True).click()
        until(lambda: live.runtime.state().mode == Mode.PLAY, what="the watcher's play")
        watcher.get_by_role("button", name="Stop", exact=True).click()
        until(lambda: live.runtime.state().mode == Mode.IDLE, what="idle")
    finally:
        watcher.close()
        if cid in live.arbiter.clients:
            live.arbiter.take(cid)


def settle_live(app) -> None:
    """``settle`` for a console whose update thread runs."""
    until(lambda: app.runtime.state().safety.state in ("ok", "off"), what="the safe stop to end")
    if app.runtime.state().safety.state == "off":
        app.reset_safety()
    if app.runtime.state().mode != Mode.IDLE:
        app.stop()
    until(
        lambda: app.runtime.state().mode == Mode.IDLE and app.runtime.state().safety.state == "ok",
        what="idle",
    )


# ---- the morning in Chromium (issue 23): popups, keys, a stalled page, the timeline's instant.
# A plot's full view (a Mantine modal over the whole page) covered the E-STOP button, and Escape,
# pressed to close it, was the e-stop's key. Now Escape only closes popups, the e-stop's key is
# Shift+Space, and the button's dock stays above every popup. A page whose console stopped sending
# says so by itself; J / L move the timeline's box with the instant.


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


PALETTE = """() => {
  const found = [...document.querySelectorAll('input')].find(
    (i) => i.closest('[class*="Spotlight"], [class*="spotlight"]'));
  return found ? getComputedStyle(found.closest('[class*="Spotlight-root"], [class*="Modal-root"],'
    + ' [class*="Spotlight"]')).zIndex || 'auto' : null;
}"""


#: The z-index of the dock region (or floating window) that holds the e-stop button.
DOCK_Z = """(uid) => getComputedStyle(document.getElementById(uid)
  .closest('[data-dock-region], [data-floating-window]')).zIndex"""


def test_the_command_palette_leaves_the_estop_on_top_and_clickable(operator, live):
    """Ctrl+K opens viser's command palette over the page; the E-STOP button stays above it,
    and a click on it stops the loop with the palette open. Closed, the dock is back under the
    page's lists (a dropdown opened over it stays clickable)."""
    page, _ = operator
    settle_live(live)
    uid = live.estop._impl.uuid
    page.locator("body").click(position={"x": 640, "y": 400})  # the page has the keyboard
    assert page.evaluate(DOCK_Z, uid) == "250"  # below the lists and tooltips (300 and up)
    page.keyboard.press("Control+k")
    until(lambda: page.evaluate(PALETTE) is not None, what="the command palette to open")
    assert page.evaluate(ESTOP_ON_TOP, uid)
    page.locator(f'[id="{uid}"]').click(timeout=10_000)  # the button (the palette lists one too)
    until(lambda: live.runtime.state().safety.state != "ok", what="the button's stop")
    page.keyboard.press("Escape")
    until(lambda: page.evaluate(DOCK_Z, uid) == "250", what="the dock back below the lists once closed")
    settle_live(live)


def test_the_keys_line_and_the_hint_name_the_estop_key(operator, live):
    page, _ = operator
    page.get_by_text("Shift+Space emergency stop").first.wait_for()
    assert "Esc" not in live.push_pad.keys_line.content
    assert "Shift+Space" in live.estop.hint


def test_every_buffer_wakes_its_sender_on_the_loop(operator, live):
    assert is_loop_safe(live.server)  # the broadcast buffer and the page's own


def test_j_and_l_move_the_timelines_box_with_the_instant(operator, live, take):
    page, _ = operator
    settle_live(live)
    live.select(take)
    box = slider_input(page, live.controls.timeline)
    until(lambda: box.input_value() in ("0", "0.00", "0.0"), what="the box at 0")
    focus_the_page(page)
    for _ in range(3):
        page.keyboard.press("l")
    until(lambda: abs(live.scrub_time - 0.3) < 1e-6, what="three steps")
    until(lambda: abs(float(box.input_value() or 0) - 0.3) < 1e-6, what="the box to follow J / L")


def test_a_page_that_gets_no_new_state_says_so(operator, live):
    page, _ = operator
    stale = page.locator("[data-stale]")
    stale.wait_for(state="attached")
    try:
        live.close()  # the update thread stops: the page gets nothing new
        stale.wait_for(state="visible", timeout=TIMEOUT_S * 1000)
        assert "no new state" in stale.inner_text()
    finally:
        live.start()
    stale.wait_for(state="hidden", timeout=TIMEOUT_S * 1000)  # states arrive again
