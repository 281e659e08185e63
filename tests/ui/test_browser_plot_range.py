"""The charts' y range in a real headless Chromium (Debian's): a live trace that runs beyond the
recording's range stays inside the axis uPlot draws, and a chart that starts empty (Record)
takes its take's range. The charts alone on a viser server, fed as the console feeds them.

Every wait polls with a deadline (a hang guard on a loaded machine, never a timing assertion).
"""

from __future__ import annotations

import numpy as np
import pytest
import viser

from retouch_console.ui.plots import PlotPanel
from tests.ui.conftest import free_port
from tests.ui.test_browser import TIMEOUT_S, until

pytestmark = pytest.mark.browser

#: Per chart (by its element's uuid): uPlot's y scale in the page and the finite extremes of each
#: live series (leader, follower, editor), from viser's test hook of its uPlot component.
CHART = """(uuid) => {
  const found = window.__viserTestpoints?.uplots?.[uuid];
  if (!found) return null;
  const { chart } = found;
  const extremes = (s) => {
    const f = Array.from(s).filter(Number.isFinite);
    return f.length ? [Math.min(...f), Math.max(...f)] : null;
  };
  return { y: [chart.scales.y.min, chart.scales.y.max], live: chart.data.slice(3, 6).map(extremes) };
}"""


@pytest.fixture(scope="module")
def charts():
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    panel = PlotPanel(server.gui, ["a", "b"])
    yield server, panel
    server.stop()


@pytest.fixture(scope="module")
def page(browser, charts):
    server, _ = charts
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.set_default_timeout(TIMEOUT_S * 1000)
    page.goto(f"http://127.0.0.1:{server.get_port()}")
    page.wait_for_function("() => !document.body.innerText.includes('Connecting')")
    yield page
    page.close()


def shown(page, panel: PlotPanel, unit: int) -> dict:
    """The angle chart in the page once it draws what the panel sent last, by the peak of live
    series ``unit`` (0 leader, 1 follower) on the chart's grid."""
    uuid = panel.handles["angle"]._impl.uuid
    peak = float(np.nanmax(panel.arrays("angle")[3 + unit]))

    def drawn():
        chart = page.evaluate(CHART, uuid)
        live = chart and chart["live"][unit]
        return chart if live and abs(live[1] - peak) < 1e-9 else None

    return until(drawn, timeout=90.0, what=f"the page's chart with the live trace up to {peak}")


def test_a_live_trace_beyond_the_recording_stays_inside_the_axis(page, charts):
    _, panel = charts
    t = np.linspace(0.0, 2.0, 200)
    panel.set_recording(t, np.column_stack([0.2 * np.sin(3 * t), t]), np.column_stack([t, -t]))
    panel.clear_live()
    panel.refresh()
    for k in range(12):  # the follower pushed far beyond the recording's ±0.2 rad
        follower = 0.2 * np.sin(0.3 * k) + 0.15 * k
        panel.add_live(0.1 * k, {"follower": np.array([follower, 0.0])}, {"follower": np.zeros(2)})
        panel.refresh()
    chart = shown(page, panel, 1)
    low, high = chart["y"]
    live_low, live_high = chart["live"][1]
    assert low < live_low and live_high < high, chart  # inside the axis the page draws
    assert high > 0.2 * 1.3  # the recording's range was widened


def test_a_take_that_starts_empty_gets_its_own_range_in_the_page(page, charts):
    _, panel = charts
    panel.set_recording(None, None, None)  # Record: the selected recording is not drawn
    panel.clear_live()
    panel.refresh()  # before the take begins: nothing to show
    for k in range(6):
        leader = 0.30 + 0.01 * k
        panel.add_live(0.1 * k, {"leader": np.array([leader, 0.0])}, {"leader": np.zeros(2)})
        panel.refresh()
    chart = shown(page, panel, 0)
    low, high = chart["y"]
    assert low < 0.30 and leader < high, chart
    assert high - low < 0.5, chart  # the take's range, not the empty chart's ±1
