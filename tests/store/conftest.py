"""Fixtures of the store tests: a fresh data folder, and small synthetic recordings."""

from __future__ import annotations

import numpy as np
import pytest

from retouch_console.backend.store import Recording, RecordingMeta, RecordingStore
from retouch_console.tools.synthetic import synthetic_recording


@pytest.fixture
def store(tmp_path) -> RecordingStore:
    return RecordingStore(tmp_path / "data")


@pytest.fixture
def rec() -> Recording:
    """Three units, 200 ticks at 500 Hz, with lineage and parameters set."""
    meta = RecordingMeta(
        robot="crane_x7",
        backend="hardware",
        controller="retouch",
        params={"kp": 256.0, "kd": 32.0, "kf": 0.7, "cutoff": [10.0, 15.0], "profile": "paper", "n": 3},
        alpha=0.5,
        speed_factor=3.0,
        parent="take-x3",
        operation="retouched",
        outcome="success",
    )
    return synthetic_recording(200, units=("leader", "follower", "editor"), seed=1, meta=meta)


def _assert_same_data(a: Recording, b: Recording) -> None:
    """Every array bit-identical, rate and joint names equal."""
    assert a.rate == b.rate
    assert a.joint_names == b.joint_names
    assert set(a.units) == set(b.units)
    arrays_a, arrays_b = a.arrays(), b.arrays()
    assert arrays_a.keys() == arrays_b.keys()
    for key, values in arrays_a.items():
        assert arrays_b[key].dtype == (np.bool_ if key == "edited" else np.float64)
        np.testing.assert_array_equal(arrays_b[key], values, err_msg=key)


@pytest.fixture
def same_data():
    """``same_data(a, b)`` asserts two recordings hold bit-identical data."""
    return _assert_same_data
