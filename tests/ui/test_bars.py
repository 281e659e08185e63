import numpy as np

from retouch_console.ui import bars


def test_preview_covers_the_next_horizon():
    time = np.arange(0, 2.0, 0.002)
    torque = np.column_stack([time, -time])
    p = bars.preview(time, torque, 1.0, 0.5)
    assert p.low[0] == np.float64(time[np.searchsorted(time, 1.0)])
    assert abs(p.high[0] - 1.5) < 0.003 and abs(p.end[0] - 1.5) < 0.003
    assert abs(p.low[1] + 1.5) < 0.003
    assert bars.preview(time, torque, 5.0, 0.5) is None


def test_preview_near_the_end_uses_what_is_left():
    time = np.arange(0, 1.0, 0.01)
    torque = np.column_stack([time])
    p = bars.preview(time, torque, 0.98, 0.5)
    assert p.end[0] == torque[-1, 0]


def test_joint_scales_share_the_recording_peak_with_a_floor():
    recorded = np.array([[1.0, -0.001], [-2.0, 0.0]])
    s = bars.joint_scales(recorded, 2)
    assert s[0] == 2.5 and s[1] == bars.MIN_SCALE
    assert np.all(bars.joint_scales(None, 3) > 0)


def test_html_shows_each_joint_and_value_and_marks_clipping():
    names = ["a", "b"]
    html = bars.bars_html(
        names,
        np.array([1.0, 1.0]),
        {"leader": np.array([0.5, -3.0]), "follower": np.array([-0.25, 0.0]), "editor": None},
        bars.Preview(np.array([0.1, 0.1]), np.array([0.2, 0.2]), np.array([0.15, 0.15])),
    )
    assert "J1 a" in html and "J2 b" in html
    assert "τl +0.50" in html and "τf -0.25" in html and "τe –" in html
    assert "border-left:2px solid #d00" in html  # -3 on a ±1 scale is clipped at the left
    assert "<script" not in html
