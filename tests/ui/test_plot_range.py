"""The charts' y range follows what they show: the recording's traces and the live ones together.

Live values beyond the recording widen it at the next send; a chart that had nothing to show yet
(Record, before the take begins) takes the first data's range, not the empty chart's; it narrows
only when what it shows would fill less than half of it, and not sooner than a few seconds after
its last change (no jitter).
"""

from __future__ import annotations

import numpy as np
import pytest
import viser

from retouch_console.ui.plots import (
    EMPTY_RANGE,
    MIN_SPAN,
    NARROW_AFTER_S,
    FollowedRange,
    PlotPanel,
)
from tests.ui.conftest import free_port


def inside(values: np.ndarray, shown: tuple[float, float]) -> bool:
    finite = values[np.isfinite(values)]
    return bool(finite.size) and shown[0] < finite.min() and finite.max() < shown[1]


def test_live_values_beyond_the_recording_widen_the_range_at_once():
    recorded = np.linspace(-0.2, 0.3, 50)
    live = np.full(50, np.nan)
    followed = FollowedRange()
    first = followed.follow([recorded, live], now=0.0)
    assert inside(recorded, first)
    live[:10] = np.linspace(0.0, 1.5, 10)  # the live trace leaves the recording's range
    widened = followed.follow([recorded, live], now=0.1)  # at once, not after a wait
    assert inside(live, widened) and inside(recorded, widened)
    assert widened[0] <= first[0] and widened[1] > first[1]
    live[10:20] = np.linspace(1.5, -2.0, 10)  # and below
    lower = followed.follow([recorded, live], now=0.2)
    assert inside(live, lower) and lower[0] < widened[0]


def test_the_range_never_shrinks_below_the_recording_and_does_not_jitter():
    recorded = np.linspace(-0.2, 0.3, 50)
    live = np.full(50, np.nan)
    followed = FollowedRange()
    followed.follow([recorded, live], now=0.0)
    live[:5] = 4.0
    wide = followed.follow([recorded, live], now=1.0)
    live[:5] = 0.1  # the spike left the window (decimated away, say)
    for now in np.arange(1.2, 1.0 + NARROW_AFTER_S, 0.2):  # every send for a while: unchanged
        assert followed.follow([recorded, live], now=now) == wide
    narrowed = followed.follow([recorded, live], now=1.0 + NARROW_AFTER_S)
    assert narrowed[1] - narrowed[0] < 0.5 * (wide[1] - wide[0])
    assert inside(recorded, narrowed)  # the union: the recording stays in view
    # what it shows fills it well now: it stays so
    assert followed.follow([recorded, live], now=10.0 + NARROW_AFTER_S) == narrowed


def test_a_chart_with_nothing_yet_takes_the_first_datas_range_not_the_empty_ones():
    followed = FollowedRange()
    nothing = np.full(4, np.nan)
    assert followed.follow([nothing], now=0.0) == EMPTY_RANGE and followed.shown is None
    take = np.array([0.10, 0.12, np.nan, np.nan])  # Record's first samples, well inside ±1
    shown = followed.follow([take], now=0.2)
    assert inside(take, shown)
    assert shown[1] - shown[0] < 0.5 * (EMPTY_RANGE[1] - EMPTY_RANGE[0])
    assert shown[1] - shown[0] >= MIN_SPAN - 1e-12  # a joint at rest: no magnified ticks


@pytest.fixture(scope="module")
def gui():
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    yield server.gui
    server.stop()


def test_the_panel_sends_the_followed_range_with_the_live_traces(gui):
    panel = PlotPanel(gui, ["a", "b"])
    t = np.linspace(0, 1, 50)
    panel.set_recording(t, np.column_stack([0.1 * t, t]), np.column_stack([t, -t]))
    assert panel.refresh(now=0.0)
    recording_range = panel._ranges["angle"][0]
    for k in range(20):  # a live follower that runs far beyond the recording's angle
        panel.add_live(0.05 * k, {"follower": np.array([0.3 * k, 0.0])}, {"follower": np.zeros(2)})
        panel.refresh(now=0.2 * (k + 1))
        x, recorded, compared, leader, follower, editor, cursor = panel.arrays("angle")
        assert inside(follower, panel._ranges["angle"][0]), k
    shown = panel._ranges["angle"][0]
    assert shown[1] > recording_range[1] and inside(recorded, shown)
    assert tuple(panel.handles["angle"].scales["y"]["range"]) == shown  # what the page got
    # Record: a new motion without the recording starts afresh, from the take's own values
    panel.set_recording(None, None, None)
    panel.clear_live()
    panel.refresh(now=10.0)
    for k in range(5):
        panel.add_live(0.1 * k, {"leader": np.array([0.2 + 0.01 * k, 0.0])}, {"leader": np.zeros(2)})
    panel.refresh(now=10.2)
    shown = panel._ranges["angle"][0]
    assert shown[0] > 0.0 and shown[1] < 0.5  # not the empty chart's ±1, nor the last motion's
