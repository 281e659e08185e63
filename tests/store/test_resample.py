"""Anti-aliased resampling for the dataset exports: the pass band kept, the rest removed."""

from __future__ import annotations

import numpy as np
import pytest

from retouch_console.backend.store.resample import (
    filter_half_width,
    held_frame_index,
    hold_resample,
    lowpass_resample,
    output_count,
)
from retouch_console.errors import RecordingError

RATE = 500.0


def _sine(freq: float, n: int = 5000, phase: float = 0.3) -> np.ndarray:
    return np.sin(2 * np.pi * freq * np.arange(n) / RATE + phase)


def _inner(y: np.ndarray, rate_out: float) -> slice:
    """Outputs whose filter window lies wholly inside the input (the ends are held)."""
    margin = int(filter_half_width(RATE, rate_out) * rate_out / RATE) + 2
    return slice(margin, y.shape[0] - margin)


@pytest.mark.parametrize("rate_out", [30.0, 50.0, 100.0, 29.97])
def test_the_pass_band_passes_unchanged(rate_out):
    freq = 0.75 * rate_out / 2  # inside the pass band (80 % of the new Nyquist frequency)
    y = lowpass_resample(_sine(freq), RATE, rate_out)
    expected = np.sin(2 * np.pi * freq * np.arange(y.shape[0]) / rate_out + 0.3)
    inner = _inner(y, rate_out)
    assert np.abs(y[inner] - expected[inner]).max() < 2e-3


@pytest.mark.parametrize("rate_out", [30.0, 50.0, 100.0])
@pytest.mark.parametrize("multiple", [1.0, 1.3, 2.9])
def test_what_would_alias_is_removed(rate_out, multiple):
    freq = multiple * rate_out / 2  # at or above the new Nyquist frequency
    x = _sine(freq)
    y = lowpass_resample(x, RATE, rate_out)
    assert np.abs(y[_inner(y, rate_out)]).max() < 1e-3  # ≥ 60 dB down
    # Taking every n-th tick instead keeps most of it, folded into the pass band.
    every_nth = x[:: round(RATE / rate_out)]
    assert np.abs(every_nth).max() > 0.2


def test_shape_constant_and_identity():
    values = np.ones((1001, 3, 2))
    y = lowpass_resample(values, RATE, 100.0)
    assert y.shape == (output_count(1001, RATE, 100.0), 3, 2) == (201, 3, 2)
    np.testing.assert_allclose(y, 1.0, atol=1e-12)  # weights sum to one, ends held
    x = np.random.default_rng(0).normal(size=(50, 4))
    np.testing.assert_array_equal(lowpass_resample(x, RATE, RATE), x)


def test_up_sampling_and_bad_rates_are_refused():
    with pytest.raises(RecordingError, match="above the recording's 500 Hz"):
        lowpass_resample(np.zeros(10), RATE, 1000.0)
    with pytest.raises(RecordingError, match="positive"):
        hold_resample(np.zeros(10), RATE, 0.0)


def test_hold_keeps_steps_exact():
    alpha = np.where(np.arange(1000) < 437, 0.2, 0.9)
    held = hold_resample(alpha, RATE, 30.0)
    assert set(np.unique(held)) == {0.2, 0.9}  # no ringing outside the values taken
    times = np.arange(held.shape[0]) / 30.0
    np.testing.assert_array_equal(held, np.where(times * RATE < 437, 0.2, 0.9))


def test_held_frame_index():
    frames = np.array([0.0, 1 / 30, 2 / 30, 3 / 30])
    samples = np.array([-0.01, 0.0, 0.01, 1 / 30, 0.05, 0.2])
    np.testing.assert_array_equal(held_frame_index(frames, samples), [0, 0, 0, 1, 1, 3])
