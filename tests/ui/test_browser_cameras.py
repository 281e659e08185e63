"""The *Cameras* tab in a real headless Chromium (Debian's), driven with playwright: a recording
with two cameras is selected and scrubbed in the page, and the page's image shows that frame's
pixels (each test frame has its own flat colour); a recording without cameras says so.

Every wait polls with a deadline (a hang guard on a loaded machine, never a timing assertion).
"""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from retouch_console.backend.store import RecordingStore
from retouch_console.tools.synthetic import synthetic_recording
from retouch_console.ui.camera_panel import NO_CAMERAS
from tests.ui.conftest import add_cameras, frame_colour, held, running_console
from tests.ui.test_browser import CONSOLE, client_of, open_page, slider_input, until
from tests.ui.test_browser_workbench import choose, select_in_page

pytestmark = pytest.mark.browser

#: The label of the recorded frame's image (the panel's).
RECORDED = "recorded, at the timeline's instant"


@pytest.fixture(scope="module")
def filmed(tmp_path_factory) -> tuple:
    """A store with a 3 s recording filmed by two cameras and one without cameras:
    (folder, filmed, its frames' time stamps [s], plain)."""
    root = tmp_path_factory.mktemp("camera-recordings")
    store = RecordingStore(root)
    filmed = store.save(synthetic_recording(1500, seed=3), "filmed")
    plain = store.save(synthetic_recording(500, seed=4), "plain")
    stamps = add_cameras(store, filmed, tmp_path_factory.mktemp("camera-side"))
    return root, filmed, stamps, plain


@pytest.fixture(scope="module")
def live(filmed):
    """A paced console with its update thread streaming to the page."""
    with running_console(filmed[0], paced=True) as app:
        assert app.select(filmed[3]).ok
        app.start()
        CONSOLE[:] = [app]
        yield app
        app.close()


@pytest.fixture(scope="module")
def page(browser, live):
    # The test looks at the Cameras tab's image alone: the scene is not redrawn on every scrub.
    page = open_page(browser, live, canvas=False)
    live.arbiter.take(client_of(live, set()))
    yield page
    page.close()


def shown_colour(page) -> tuple[float, float, float] | None:
    """The mean colour of the recorded frame's image in the page, or None while it has none."""
    image = page.get_by_text(RECORDED, exact=True).locator("xpath=following-sibling::div[1]//img")
    if image.count() == 0 or not image.evaluate("(img) => img.complete && img.naturalWidth > 0"):
        return None
    rgb = np.asarray(Image.open(io.BytesIO(image.screenshot())).convert("RGB"), dtype=float)
    return tuple(rgb.reshape(-1, 3).mean(axis=0))


def shows(page, colour: tuple[int, int, int]):
    """The page's image has ``colour`` (within JPEG's error on a flat frame); its colour or False."""
    seen = shown_colour(page)
    return seen is not None and max(abs(a - b) for a, b in zip(seen, colour)) < 10 and seen


def test_the_page_shows_the_frame_at_the_scrubbed_instant(page, live, filmed):
    _, name, stamps, plain = filmed
    select_in_page(page, live, name)
    page.get_by_role("tab", name="Cameras").click()
    start = live.loaded.time[0]
    # at 0 no frame is shown yet (the first is 4 ms in); from it on, the frame in effect
    for t in (0.01, round(stamps[41] - start, 2), round(stamps[17] - start + 0.01, 2)):
        field = slider_input(page, live.controls.timeline)
        field.fill(str(t))
        field.press("Enter")
        until(lambda t=t: abs(live.scrub_time - t) < 1e-6, what=f"the scrub to {t} s")
        k = held(stamps, start + live.scrub_time)
        until(lambda k=k: shows(page, frame_colour(0, k)), what=f"frame {k} in the page")
    choose(page, "Camera", "wrist")
    until(lambda: shows(page, frame_colour(1, k)), what=f"the wrist's frame {k} in the page")
    select_in_page(page, live, plain)
    page.get_by_text(f"'{plain}' has {NO_CAMERAS}").first.wait_for()
    until(lambda: page.get_by_text(RECORDED, exact=True).count() == 0, what="the image to go")
