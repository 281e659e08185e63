"""A recording file and a page's fields full of markup, shown in a real headless Chromium.

Every text field of a recording's metadata, a camera's name, an unreadable file's error (which
quotes the file) and what an operator types into the Library's fields hold script and markdown
payloads. With the recording selected and every panel shown (the Recordings folder, Library
with its list and lineage, Compare and its lane, Cameras, Segment edit, the notifications), the
page must hold no element made from them (no iframe, no ``<img src=x>``, no script, no link,
no bold text), no payload's script may have run, and each payload must read as the literal text
it is. Then the page's own markdown renderer shows a batch of generated strings, escaped, as
exactly those strings.

Every wait polls with a deadline (a hang guard on a loaded machine, never a timing assertion).
"""

from __future__ import annotations

import random

import h5py
import numpy as np
import pytest

from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.camera_file import CameraFileWriter, attach_cameras
from retouch_console.tools.synthetic import synthetic_recording
from retouch_console.ui.text import as_markdown_code, as_markdown_text, plain_text
from tests.ui.chromium import HIDE_CANVAS
from tests.ui.conftest import running_console
from tests.ui.test_browser import CONSOLE, TIMEOUT_S, client_of, until
from tests.ui.test_text import SYNTAX

pytestmark = pytest.mark.browser

IFRAME = '<iframe srcdoc="<script>parent.__pwned=1</script>"></iframe>'
IMG = '<img src=x onerror="window.__pwned=1">'
BOLD = "**bold**"
LINK = "[x](javascript:window.__pwned=1)"
SCRIPT = "<script>window.__pwned=1</script>"
#: A camera's name is an HDF5 group's: no "/" in it.
CAMERA = "<img src=x onerror=window.__pwned=1>"
#: A policy's folder name (no "/" in it) and what its config says it was made of.
POLICY = '<img src=x onerror="window.__pwned=2">'
#: A typed tag longer than the store takes (40 characters): its refusal quotes it.
LONG_TAG = IFRAME

#: What the page holds that a payload could have made, and whether a payload's script ran.
INJECTED = """() => ({
  iframes: document.querySelectorAll('iframe').length,
  images: document.querySelectorAll('img[src="x"]').length,
  scripts: [...document.querySelectorAll('script')].filter((s) => s.textContent.includes('__pwned')).length,
  links: [...document.querySelectorAll('a')].filter(
    (a) => a.textContent === 'x' || (a.getAttribute('href') || '').startsWith('javascript')).length,
  bold: [...document.querySelectorAll('strong, b')].filter((e) => e.textContent.trim() === 'bold').length,
  handlers: document.querySelectorAll('[onerror], [onload]').length,
  pwned: typeof window.__pwned,
})"""
CLEAN = {"iframes": 0, "images": 0, "scripts": 0, "links": 0, "bold": 0, "handlers": 0, "pwned": "undefined"}


@pytest.fixture(scope="module")
def store_root(tmp_path_factory):
    """A store with a plain recording, one whose every text field holds a payload (and a camera
    named by one), its child made by a payload "operation", and an unreadable file whose error
    quotes a payload."""
    root = tmp_path_factory.mktemp("markup-recordings")
    store = RecordingStore(root)
    store.save(synthetic_recording(500, seed=1), "base")
    evil = synthetic_recording(500, seed=2).with_meta(
        parent=IFRAME,
        backend=IMG,
        controller=SCRIPT,
        created=f"{BOLD} {IMG}",
        outcome=LINK,
        notes=SCRIPT,
        tags=(IMG, BOLD, LINK),
        speed_profile=IFRAME,
        alpha_schedule=IFRAME,
    )
    store.save(evil, "evil")
    stamps = store.load("evil").time[0] + np.arange(5) / 30.0
    side = tmp_path_factory.mktemp("markup-side") / "evil.cameras.h5"
    writer = CameraFileWriter(side, (CAMERA,), (8, 8, 3), 30.0)
    for stamp in stamps:
        writer.append(float(stamp), {CAMERA: np.zeros((8, 8, 3), np.uint8)})
    writer.close()
    attach_cameras(store.path("evil"), side)
    store.save(synthetic_recording(500, seed=3).with_meta(parent="evil", operation="retouched"), "child")
    store.save(synthetic_recording(500, seed=4), "broken")
    # What no save writes, a file may still hold: a payload as its operation, as its version.
    with h5py.File(store.path("child"), "r+") as f:
        f.attrs["operation"] = np.bytes_(IMG.encode())
    with h5py.File(store.path("broken"), "r+") as f:
        f.attrs["format_version"] = np.bytes_(IFRAME.encode())
    # a policy folder named by a payload whose config's texts are payloads too
    import json

    from retouch_console.tools.synthetic import synthetic_policy

    folder = synthetic_policy(root / "policies" / POLICY, duration=0.5)
    spec = json.loads((folder / "config.json").read_text(encoding="utf-8"))
    spec.update(
        created=SCRIPT,
        lineage=[{"name": IFRAME, "operation": LINK, "duration": 1.0}],
        training={"seed": BOLD, "epochs": IMG},
    )
    (folder / "config.json").write_text(json.dumps(spec), encoding="utf-8")
    return root


@pytest.fixture(scope="module")
def live(store_root):
    """A console whose page gets what its actions show. No update thread: no motion runs here,
    and a page without a stream of poses to draw answers sooner on a loaded machine. Paced: an
    idle unpaced loop still ticks as fast as it can, on a core the page could use."""
    with running_console(store_root, paced=True) as app:
        assert app.select("base").ok
        CONSOLE[:] = [app]
        yield app


@pytest.fixture(scope="module")
def operator(browser, live):
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.set_default_timeout(TIMEOUT_S * 1000)
    # Nothing here is in the 3D view: without its canvas a software-rendered page spends its
    # two cores on the panels under test instead of redrawing the scene every frame.
    page.add_init_script(HIDE_CANVAS)
    page.goto(f"http://127.0.0.1:{live.server.get_port()}")
    page.get_by_role("button", name="EMERGENCY STOP").wait_for()
    cid = client_of(live, set())
    live.arbiter.take(cid)
    yield page, cid
    page.close()


def field(page, handle):
    """The input or text area of a viser text field (its label names the handle's uuid)."""
    label = page.locator(f'label[for="{handle._impl.uuid}"]')
    row = label.locator("xpath=ancestor::div[contains(@class, 'mantine-Flex-root')][1]")
    return row.locator("input, textarea").first


def shows(page, text: str) -> None:
    """Wait until ``text`` is visible, literally, somewhere on the page."""
    page.get_by_text(text).first.wait_for()


def notice(page, *texts: str) -> None:
    """Wait until a notification shows each of ``texts`` literally."""
    box = page.locator(".mantine-Notification-root")
    for text in texts:
        box = box.filter(has_text=text)
    box.first.wait_for()


def assert_clean(page) -> None:
    assert page.evaluate(INJECTED) == CLEAN


def test_file_and_typed_markup_shows_as_text_and_runs_nothing(operator, live):
    page, cid = operator
    assert not live.select("child", cid).ok  # its operation is no operation: refused, quoting it
    notice(page, "child", IMG)
    assert live.select("evil").ok
    shows(page, "· outcome")  # the console's own words: the selected one's metadata is in
    assert_clean(page)
    # the Recordings folder: the selected one's metadata, the unreadable file's error
    shows(page, f"parent {IFRAME} · {IMG} · {BOLD} {IMG} · outcome {LINK}")
    shows(page, "not '" + IFRAME + "'")
    shows(page, f"re-timed by {IFRAME}")  # Segment edit: the file's re-timing profile
    assert_clean(page)

    page.get_by_role("tab", name="Library").click()
    page.get_by_text("Lineage", exact=True).click()
    shows(page, f"{IMG} → child")  # the lineage: how the child was made
    shows(page, f"of {IFRAME}")  # the list: evil's parent
    for tag in (IMG, BOLD, LINK):
        page.locator("code", has_text=tag).first.wait_for()  # the list's tags, each as written
    shows(page, "not '" + IFRAME + "'")  # the list: the unreadable file's error

    # what an operator types: tags and notes saved, a name and an over-long tag refused
    field(page, live.library.tags).fill(f"{SCRIPT}, {BOLD}")
    field(page, live.library.notes).fill(f"{IFRAME}\n{LINK}")
    page.get_by_role("button", name="Save labels", exact=True).click()
    until(lambda: live.store.info("evil").meta.tags == (SCRIPT, BOLD), what="the typed tags")
    page.locator("code", has_text=SCRIPT).first.wait_for()
    field(page, live.library.name).fill(IMG)
    page.get_by_role("button", name="Rename", exact=True).click()
    notice(page, "rename", IMG)  # the refusal names it
    field(page, live.library.tags).fill(LONG_TAG)
    page.get_by_role("button", name="Save labels", exact=True).click()
    notice(page, "labels", LONG_TAG[:40])  # so does this one
    assert live.store.info("evil").meta.tags == (SCRIPT, BOLD)  # both refused: nothing changed
    assert_clean(page)

    assert live.set_compare("base").ok  # Compare: its line, and its lane under the plots
    shows(page, "green ghost: base")
    page.locator('[data-compare="base"] img[data-lane="angle"]').wait_for()
    page.get_by_role("tab", name="Cameras").click()
    shows(page, f"{CAMERA} frame 1 / 5")
    assert_clean(page)


def test_a_policy_of_markup_shows_as_text_leads_and_runs_nothing(operator, live):
    """A policy folder named by a payload, its config's texts payloads: the Policies panel shows
    them literally; leading by that name is refused in one notice that quotes it (the door takes
    only the names a recording may have); the page holds nothing they could have made."""
    page, cid = operator
    page.get_by_role("tab", name="Library").click()
    page.get_by_text("Policies", exact=True).click()
    assert live.policies.names == [POLICY]
    shown = "(name) => [...document.querySelectorAll('input')].some((i) => i.value === name)"
    until(lambda: page.evaluate(shown, POLICY), what="the dropdown showing the policy's name as text")
    shows(page, f"{POLICY} ({SCRIPT})")  # the summary: its name and when it was made
    shows(page, f"{IFRAME} {LINK}, 1.00 s")  # what it was trained on
    shows(page, f"{IMG} epochs, seed {BOLD}")
    assert_clean(page)
    page.get_by_role("button", name="Lead with this policy", exact=True).click()
    notice(page, POLICY, "not a valid recording name")
    assert live.leading_policy is None
    assert_clean(page)


def probe_strings(n: int, seed: int = 7) -> list[str]:
    """``n`` strings of markdown's, GFM's and HTML's syntax characters mixed with letters and
    other Unicode (a fixed seed: the same strings every run)."""
    rng = random.Random(seed)
    alphabet = SYNTAX + "abcxyz wwwhttps" + "é–…✔𝔸" + "<>[]()*_`"
    return ["".join(rng.choice(alphabet) for _ in range(rng.randint(0, 40))) for _ in range(n)]


#: The text of the page's paragraphs that start with a probe's mark, by probe number.
PROBED = """() => Object.fromEntries([...document.querySelectorAll('p')]
  .map((p) => p.textContent)
  .filter((t) => t.startsWith('⟦'))
  .map((t) => [t.slice(1, t.indexOf('⟧')), t.slice(t.indexOf('⟧') + 1)]))"""


def test_the_pages_markdown_shows_escaped_text_as_it_is(operator, live):
    """Generated strings through the page's own renderer (GFM with raw HTML): each escaped
    string, alone in a paragraph or after raw HTML, reads back as exactly that string."""
    page, _ = operator
    strings = probe_strings(60)
    strings += ["`a``b`", "``", " `x` ", "www.example.com", "a@b.co https://x.y", "1) x", "=== ---"]
    markdown = []
    for k, text in enumerate(strings):
        body = as_markdown_code(text) if k % 5 == 4 else as_markdown_text(text)
        # every other one after raw HTML: the page then re-parses the whole element as HTML
        markdown.append(f"<span>⟦{k}⟧</span>{body}⟦end⟧" if k % 2 else f"⟦{k}⟧{body}⟦end⟧")
    with live.server.atomic():
        folder = live.server.gui.add_folder("Probe")
        with folder:
            for content in markdown:
                live.server.gui.add_markdown(content)
    try:
        shown = until(
            lambda: (seen := page.evaluate(PROBED)) and len(seen) == len(strings) and seen,
            what="every probe in the page",
        )
        wrong = {
            k: (text, shown[str(k)])
            for k, text in enumerate(strings)
            if shown[str(k)] != (plain_text(text) or (" " if k % 5 == 4 else "")) + "⟦end⟧"
        }
        assert not wrong
        assert_clean(page)
    finally:
        folder.remove()
