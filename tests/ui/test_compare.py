"""Compare: the alignment of two recordings, the difference lane, and the console's comparison."""

from __future__ import annotations

import base64
import io
import re

import numpy as np
import pytest
from PIL import Image

from retouch_console.ui.compare import (
    NONE,
    Difference,
    Track,
    alignment,
    binned_max,
    heat_rgb,
    lane_html,
    png_bytes,
    sample,
)
from retouch_console.ui.theme import COMPARE_RGB
from tests.ui.conftest import record_take


def track(name, time, angle, *, parent=None, source=None, speed=1.0, start=0.0):
    angle = np.asarray(angle, dtype=float).reshape(len(time), -1)
    return Track(name, start, np.asarray(time, float), angle, -angle, source, parent, speed)


def test_a_speed_up_is_compared_on_its_source_time():
    t = np.arange(200) * 0.01
    parent = track("p", t, np.sin(t), start=5.0)  # the parent's clock starts at 5 s
    rows = np.arange(0, 200, 2)
    child = track("c", t[:100], np.sin(t[rows]), parent="p", source=5.0 + t[rows], speed=2.0)
    at, how = alignment(child, parent)
    assert "source time" in how
    np.testing.assert_allclose(at, t[rows])
    aligned = sample(parent.time, parent.angle, at)
    np.testing.assert_allclose(aligned, child.angle, atol=1e-12)  # the same motion: no difference
    # and from the parent's side, through the child's source time (rows past its end: none)
    back, how = alignment(parent, child)
    assert "child's source time" in how
    np.testing.assert_allclose(back[:197:2], t[:99], atol=1e-9)
    assert np.isnan(back[-1])


def test_without_source_time_the_speed_factors_align_parent_and_child():
    t = np.arange(100) * 0.01
    parent = track("p", t, t)
    child = track("c", t[:50], 2 * t[:50], parent="p", speed=2.0)
    at, how = alignment(child, parent)
    assert "× 2" in how
    np.testing.assert_allclose(at, 2 * t[:50])


def test_unrelated_recordings_compare_at_equal_times_and_not_past_the_shorter():
    t = np.arange(100) * 0.01
    a, b = track("a", t, t), track("b", t[:40], t[:40] + 0.1)
    at, how = alignment(a, b)
    assert "on time" in how
    assert np.isnan(at[40:]).all() and np.allclose(at[:40], t[:40])
    aligned = {"angle": sample(b.time, b.angle, at), "torque": sample(b.time, b.torque, at)}
    diff = Difference.between(a, b, aligned, how)
    assert diff.peak("angle")[0] == pytest.approx(0.1)
    assert np.isnan(diff.absolute["angle"][40:]).all()


def test_binned_max_and_the_heat_strip():
    t = np.linspace(0.0, 1.0, 101)
    values = np.zeros((101, 2))
    values[50, 1] = 3.0
    values[90:] = np.nan
    per_bin = binned_max(t, values, 1.0, 10)
    assert per_bin.shape == (2, 10) and per_bin[1, 5] == 3.0 and per_bin[0, 5] == 0.0
    assert np.isnan(per_bin[:, 9]).all()
    image = heat_rgb(per_bin, 3.0, COMPARE_RGB)
    assert tuple(image[1, 5]) == COMPARE_RGB and tuple(image[0, 0]) == (255, 255, 255)
    decoded = np.asarray(Image.open(io.BytesIO(png_bytes(image))).convert("RGB"))
    np.testing.assert_array_equal(decoded, image)


def test_the_lane_shows_each_signal_per_joint_with_its_scale_and_cursor():
    t = np.arange(100) * 0.01
    a, b = track("a", t, np.zeros((100, 2))), track("b", t, np.zeros((100, 2)))
    b.angle[60, 0] = 0.25
    at, how = alignment(a, b)
    aligned = {"angle": sample(b.time, b.angle, at), "torque": sample(b.time, b.torque, at)}
    html = lane_html(Difference.between(a, b, aligned, how), ["J1", "J2"], cursor=0.5)
    assert 'data-compare="b"' in html and html.count("<img") == 2
    assert "full colour 0.25 rad (J1 at 0.60 s)" in html
    assert "left:50.5%" in html  # the cursor at 0.5 s of 0.99 s
    uri = re.search(r'data-lane="angle" src="data:image/png;base64,([^"]+)"', html).group(1)
    strip = np.asarray(Image.open(io.BytesIO(base64.b64decode(uri))).convert("RGB"))
    assert strip.shape[0] == 2 and tuple(strip[0].min(axis=0)) != (255, 255, 255)  # J1 changed
    assert (strip[1] == 255).all()  # J2 did not


# --------------------------------------------------------------------- in the console


@pytest.fixture(scope="module")
def family(console):
    """A take, its ×2 speed-up (selected), and a second, unrelated take: (take, child, other)."""
    first = record_take(console, seconds=0.6)
    other = record_take(console, seconds=0.6, push=(0.0, 0.03, 0.0))
    console.select(first)
    assert console.set_speed(2.0).ok
    assert console.speed_up().ok
    return first, console.loaded.name, other


def test_a_selected_edit_is_compared_with_its_parent_by_default(console, family):
    first, child, _ = family
    console.select(child)
    compare = console.compare
    assert compare.dropdown.value == first and compare.other.name == first
    assert console.scene.arms["compare"].visible
    assert "source time" in compare.difference.how
    # a ×2 speed-up keeps every other row: on its source time it is the parent's motion exactly
    assert compare.difference.peak("angle")[0] < 1e-9
    x, recorded, compared, *_ = console.plots.arrays("angle")
    assert np.isfinite(compared).sum() > 0.9 * len(x)
    np.testing.assert_allclose(compared[np.isfinite(compared)], recorded[np.isfinite(compared)], atol=1e-6)
    assert 'data-compare="' + first in compare.lane.content


def test_the_ghost_follows_the_scrub_on_the_other_recordings_clock(console, family):
    first, child, _ = family
    console.select(child)
    assert console.scrub(0.25).ok
    console.frame()
    parent = console.store.load(first)
    k = int(np.searchsorted(parent.time - parent.time[0], 0.5))  # 0.25 s of a ×2 child
    np.testing.assert_allclose(console.scene.arms["compare"].angles, parent.command.angle[k], atol=1e-3)


def test_another_recording_differs_and_none_hides_the_ghost(console, family):
    first, child, other = family
    console.select(first)
    assert console.compare.other is None and not console.scene.arms["compare"].visible  # no parent
    assert console.set_compare(other, client=None).ok
    assert console.compare.difference.peak("angle")[0] > 1e-3
    assert console.scene.arms["compare"].visible
    assert console.set_compare(NONE).ok
    assert console.compare.other is None and not console.scene.arms["compare"].visible
    assert console.compare.lane.content == ""
    x, recorded, compared, *_ = console.plots.arrays("angle")
    assert np.isnan(compared).all()


def test_a_comparison_with_an_unknown_or_the_same_recording_is_refused(console, family):
    first, child, _ = family
    console.select(child)
    for name in ("no-such-take", child, 3.5):
        outcome = console.set_compare(name, client=None)
        assert not outcome.ok and "comparison" in outcome.message
        assert console.compare.other.name == first and console.compare.dropdown.value == first


def test_the_edited_rows_are_marked_on_the_timeline(console, family):
    import dataclasses

    first, _, _ = family
    recording = console.store.load(first)
    edited = np.zeros(recording.n_samples, dtype=bool)
    edited[100:200] = True
    marked = dataclasses.replace(recording, edited=edited).with_meta(parent=first, operation="retouched")
    name = console.store.save(marked, f"{first}-marked")
    console.refresh_recordings()
    assert console.select(name).ok
    t = recording.time - recording.time[0]
    marks = console.controls.timeline_marks
    assert (round(t[100], 2), "[") in marks and (round(t[199], 2), "]") in marks
    assert console.controls.timeline.max == pytest.approx(console.loaded.duration)
    slider = console.controls.timeline
    assert console.scrub(0.3).ok and slider.value == pytest.approx(0.3)  # the new slider scrubs
    assert console.select(first).ok and console.controls.timeline_marks is None  # no edits: no marks
