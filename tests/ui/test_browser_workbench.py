"""The console's workbench views in a real headless Chromium (Debian's), driven with playwright:
the Library tab, the push pad in a ReTouch, Compare (the second ghost, the difference lane) and
the timeline in recording time at speed ×2.

Every wait polls with a deadline (a hang guard on a loaded machine, never a timing assertion).
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.store import RecordingStore
from retouch_console.ui.compare import NONE
from tests.ui.conftest import record_take, running_console
from tests.ui.test_browser import (
    CONSOLE,
    TIMEOUT_S,
    client_of,
    open_page,
    settle_live,
    slider_input,
    until,
)

pytestmark = pytest.mark.browser


@pytest.fixture(scope="module")
def family(tmp_path_factory) -> tuple:
    """A store with a short take, its ×0.25 slow-down (the child: long enough for a ReTouch to
    outlast slow clicks, recorded in a few seconds on a loaded machine) and a ×2 speed-up to
    curate: (folder, take, child, spare)."""
    root = tmp_path_factory.mktemp("workbench-recordings")
    with running_console(root, paced=False) as fast:
        take = record_take(fast, seconds=5.0)
    store = RecordingStore(root)
    return root, take, store.speed_up(take, 0.25), store.speed_up(take, 2.0)


@pytest.fixture(scope="module")
def live(family):
    """A paced console with its update thread streaming to the pages."""
    with running_console(family[0], paced=True) as app:
        assert app.refresh_recordings(None).ok
        app.select(family[1])
        app.start()
        CONSOLE[:] = [app]
        yield app
        app.close()


@pytest.fixture(scope="module")
def operator(browser, live):
    page = open_page(browser, live)
    cid = client_of(live, set())
    until(lambda: live.arbiter.holder is not None, what="a holder")
    live.arbiter.take(cid)
    yield page, cid
    page.close()


def choose(page, label: str, option: str) -> None:
    """Pick ``option`` in the page's dropdown ``label``."""
    page.get_by_label(label, exact=True).click()
    page.get_by_role("option", name=option, exact=True).click()


def text_input(page, handle):
    """The input of a viser text field (its label names the handle's uuid; the input does not)."""
    label = page.locator(f'label[for="{handle._impl.uuid}"]')
    return label.locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]").locator("input")


def wait_text(page, text: str) -> None:
    page.get_by_text(text).first.wait_for(timeout=TIMEOUT_S * 1000)


def selected(live, name: str) -> bool:
    """The console has finished selecting ``name``: an action holds the console's lock while it
    runs, and ``loaded`` is set at its start (the timeline, marks and comparison come after)."""
    with live._lock:
        return live.loaded is not None and live.loaded.name == name


def select_in_page(page, live, name: str) -> None:
    """Pick recording ``name`` in the page; return once the console has shown it.

    The page must first show the console's own selection: a take saved by the previous test
    selects itself once its file is written, after the runtime is idle, and until the page shows
    it, picking the option the page still shows as selected sends nothing.
    """
    box = page.get_by_label("Recording", exact=True)
    with live._lock:  # the console's actions are done: its selection is final
        current = live.controls.recording.value
    until(lambda: box.input_value() == current, what=f"the page to show the selection {current}")
    choose(page, "Recording", name)
    until(lambda: selected(live, name), what=f"the selection of {name}")


def test_library_labels_renames_deletes_and_undoes(operator, live, family):
    page, _ = operator
    _, _, _, spare = family
    settle_live(live)
    select_in_page(page, live, spare)
    page.get_by_role("tab", name="Library").click()
    page.get_by_role("button", name="Accept", exact=True).click()
    until(lambda: live.store.info(spare).meta.quality == "accepted", what="the label")
    wait_text(page, f"'{spare}' is accepted")
    renamed = f"{spare}-curated"
    text_input(page, live.library.name).fill(renamed)
    page.get_by_role("button", name="Rename", exact=True).click()
    until(lambda: live.store.exists(renamed) and not live.store.exists(spare), what="the rename")
    wait_text(page, f"renamed '{spare}' to '{renamed}'")
    page.get_by_role("button", name="Delete", exact=True).click()
    until(lambda: not live.store.exists(renamed), what="the delete")
    wait_text(page, f"'{renamed}' moved to the trash")
    page.get_by_role("button", name="Undo delete", exact=True).click()
    until(lambda: live.store.exists(renamed), what="the undo")
    wait_text(page, f"'{renamed}' is back")
    assert live.store.info(renamed).meta.quality == "accepted"  # nothing lost by the round trip
    page.get_by_role("tab", name="Console").click()


def test_the_push_pad_pushes_the_editor_during_a_retouch(operator, live, family):
    page, _ = operator
    _, _, take, _ = family
    settle_live(live)
    select_in_page(page, live, take)
    for handle, value in ((live.push_pad.force, "8"), (live.push_pad.hold, "3")):
        field = slider_input(page, handle)
        field.fill(value)
        field.press("Enter")
    pad = live.push_pad
    until(lambda: pad.force.value == 8.0 and pad.hold.value == 3.0, what="the pad's values")
    page.get_by_role("button", name="ReTouch", exact=True).click()
    until(lambda: (s := live.runtime.state()).mode == Mode.RETOUCH and s.phase == "run", what="retouch")
    kinematics = live.push_pad.kinematics

    def apart() -> np.ndarray:  # the editor's hand from the recorded leader's [m]
        units = live.runtime.state().units
        return kinematics.hand_pose(units["editor"].angle)[0] - kinematics.hand_pose(units["leader"].angle)[0]

    before = apart()
    page.get_by_role("button", name="+y", exact=True).click()
    moved = until(
        lambda: (d := apart() - before)[1] > 0.02 and d[1] > 2 * max(abs(d[0]), abs(d[2])) and tuple(d),
        what="the editor to move along +y",
    )
    assert moved[1] > 0.02
    page.get_by_role("button", name="Stop", exact=True).click()
    until(lambda: live.runtime.state().mode == Mode.IDLE, what="idle")
    settle_live(live)


#: Green pixels in the 3D view when the comparison's ghost shows, and when it is gone: the ghost
#: of the arm covers 3600-6600 px of this page's view (measured), the green arm of viser's axes
#: gizmo in the corner about 120 px, whatever the ghost does.
GHOST_PX, NO_GHOST_PX = 1000, 250


def green_pixels(page) -> int:
    """Pixels of the 3D view that are green: the comparison ghost's, and the axes gizmo's y arm."""
    shot = Image.open(io.BytesIO(page.locator("canvas").first.screenshot())).convert("RGB")
    rgb = np.asarray(shot).astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    return int(np.count_nonzero((g > r + 25) & (g > b + 20)))


def test_compare_shows_a_second_ghost_and_the_difference_lane(operator, live, family):
    page, _ = operator
    _, take, child, _ = family
    settle_live(live)
    for unit in ("follower", "leader", "editor"):  # only the comparison's ghost left to see
        live.set_visible(unit, False)
    try:
        select_in_page(page, live, child)
        assert live.compare.other is not None and live.compare.other.name == take  # the parent
        page.locator(f'[data-compare="{take}"] img[data-lane="angle"]').wait_for(timeout=TIMEOUT_S * 1000)
        assert page.locator(f'[data-compare="{take}"] img[data-lane="torque"]').is_visible()  # same element
        wait_text(page, f"green ghost: {take}")
        until(lambda: green_pixels(page) > GHOST_PX, what="the green ghost")
        choose(page, "Compare with", NONE)
        until(lambda: live.compare.other is None, what="no comparison")
        until(lambda: green_pixels(page) < NO_GHOST_PX, what="the green ghost to go")
        # the lane goes in a message of its own: the canvas may be drawn before the page takes it
        until(lambda: page.locator("[data-compare]").count() == 0, what="the lane to go")
    finally:
        for unit in ("follower", "leader", "editor"):
            live.set_visible(unit, True)


def test_the_timeline_is_in_recording_time_at_speed_two(operator, live, family):
    page, _ = operator
    _, _, child, _ = family
    settle_live(live)
    select_in_page(page, live, child)
    duration = live.loaded.duration
    field = slider_input(page, live.controls.speed)
    field.fill("2")
    field.press("Enter")
    until(lambda: live.speed_factor == 2.0, what="the speed factor")
    page.get_by_role("button", name="Play", exact=True).click()
    until(lambda: live.runtime.state().mode == Mode.PLAY, what="play")
    timeline = slider_input(page, live.controls.timeline)
    # In wall time the slider stopped at half the recording: in recording time it reaches its end.
    seen = []

    def shown() -> float:
        seen.append((timeline.input_value(), live.controls.timeline.value, live.runtime.state().mode))
        return float(seen[-1][0] or 0)

    try:
        until(lambda: shown() > 0.8 * duration, what=f"the timeline past 80 % of {duration:.2f} s")
    except AssertionError as exc:
        raise AssertionError(f"{exc}: {seen[::20]} {seen[-3:]}") from None
    until(lambda: live.runtime.state().mode == Mode.IDLE, what="the end of the play")
    field.fill("1")
    field.press("Enter")
    until(lambda: live.speed_factor == 1.0, what="speed ×1 again")
