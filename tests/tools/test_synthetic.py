"""Synthetic recordings: seeded, encoder-quantized, with the units asked for."""

import numpy as np

from retouch_console.tools.synthetic import synthetic_recording


def test_the_same_seed_gives_the_same_recording_and_another_seed_another():
    a, b, c = (synthetic_recording(100, units=("leader", "follower"), seed=s) for s in (4, 4, 5))
    assert np.array_equal(a.units["leader"].angle, b.units["leader"].angle)
    assert not np.array_equal(a.units["leader"].angle, c.units["leader"].angle)


def test_angles_are_on_the_encoder_grid_and_the_units_are_those_asked_for():
    rec = synthetic_recording(50, rate=250.0, units=("follower", "editor"), seed=2)
    assert set(rec.units) == {"follower", "editor"}
    assert rec.time[1] - rec.time[0] == 1 / 250.0
    ticks = rec.units["editor"].angle / (2 * np.pi / 4096)
    assert np.allclose(ticks, np.round(ticks))
