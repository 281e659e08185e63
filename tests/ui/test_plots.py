import numpy as np

from retouch_console.ui.plots import LiveTrace, on_grid, stride_indices, with_cursor, y_range


def test_stride_keeps_ends_and_bounds_the_count():
    idx = stride_indices(10_000, 400)
    assert idx[0] == 0 and idx[-1] == 9_999 and len(idx) <= 400
    assert np.array_equal(stride_indices(5, 400), np.arange(5))


def test_on_grid_is_nan_outside_the_data():
    grid = np.linspace(0, 10, 11)
    out = on_grid(grid, np.array([2.0, 4.0]), np.array([1.0, 3.0]))
    assert np.isnan(out[:2]).all() and np.isnan(out[5:]).all()
    assert out[3] == 2.0


def test_cursor_is_a_vertical_segment_at_its_time():
    grid = np.linspace(0, 1, 5)
    x, a, line = with_cursor(grid, [grid * 2], 0.6)
    assert np.all(np.diff(x) >= 0) and len(x) == 7
    at = np.flatnonzero(np.isfinite(line))
    assert len(at) == 2 and np.all(x[at] == 0.6)
    low, high = y_range([grid * 2])
    assert line[at[0]] == low and line[at[1]] == high
    assert a[at[0]] == a[at[1]] == 1.2  # the series is interpolated there


def test_y_range_covers_the_data_and_ignores_nan():
    low, high = y_range([np.array([np.nan, -0.3, 0.7])])
    assert low < -0.3 and high > 0.7
    assert y_range([np.full(3, np.nan)]) == (-1.0, 1.0)


def test_live_trace_keeps_each_unit_on_its_own_clock():
    live = LiveTrace()
    live.append(0.0, {"follower": np.zeros(2)}, {"follower": np.ones(2)})
    live.append(
        0.1, {"follower": np.ones(2), "editor": np.ones(2)}, {"follower": np.ones(2), "editor": np.zeros(2)}
    )
    live.append(0.1, {"follower": np.ones(2)}, {"follower": np.ones(2)})  # same time: ignored
    t, v = live.column("angle", "follower", 1)
    assert list(t) == [0.0, 0.1] and list(v) == [0.0, 1.0]
    t, v = live.column("torque", "editor", 0)
    assert list(t) == [0.1] and list(v) == [0.0]
    assert live.column("angle", "leader", 0)[0].size == 0


def test_panel_widens_its_range_but_does_not_rebuild_for_every_sample():
    import viser

    from retouch_console.ui.plots import PlotPanel
    from tests.ui.conftest import free_port

    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    try:
        panel = PlotPanel(server.gui, ["a", "b"])
        t = np.linspace(0, 1, 50)
        panel.set_recording(t, np.column_stack([t, t]), np.column_stack([t, -t]))
        assert panel.refresh() and not panel.refresh()  # nothing changed: nothing sent
        first = panel._ranges["angle"][0]
        panel.add_live(0.5, {"follower": np.array([0.5, 0.0])}, {"follower": np.zeros(2)})
        panel.refresh()
        assert panel._ranges["angle"][0] == first  # inside the range: the chart is not rebuilt
        panel.add_live(0.6, {"follower": np.array([5.0, 0.0])}, {"follower": np.zeros(2)})
        panel.refresh()
        assert panel._ranges["angle"][0][1] >= 5.0
        assert panel._ranges["angle"][1] == (0.0, 1.0)  # the x range is the recording's
        x, recorded, compared, leader, follower, editor, cursor = panel.arrays("angle")
        assert np.nanmax(follower) > 4.0 and np.isnan(editor).all()  # on the grid, interpolated
    finally:
        server.stop()
