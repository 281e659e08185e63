"""Pseudo-differentiation θ̇ = g s/(s+g) θ, at T = 2 ms and one other T."""

import numpy as np

from retouch_console.backend.control import filters, jit
from retouch_console.backend.control.filters import lowpass_pole

# the kernel the controllers' tick runs per joint; its uncompiled twin steps all joints at once
pseudo_differentiate = jit.uncompiled(filters.pseudo_differentiate)


def differentiate(signal, cutoff, period):
    pole = lowpass_pole(cutoff, period)
    v, out = np.zeros_like(cutoff), []
    for k in range(1, len(signal)):
        v = pseudo_differentiate(v, signal[k], signal[k - 1], pole, (1 - pole) / period)
        out.append(v)
    return np.array(out)


def test_sinusoid_well_below_cutoff_is_differentiated_within_2_percent(paper_params, period):
    g = paper_params.cutoff
    w = g / 100.0  # rad/s, per joint
    t = np.arange(int(round(3.0 / period))) * period
    theta = 0.3 * np.sin(np.outer(t, w))
    v = differentiate(theta, g, period)
    settled = t[1:] > 1.0
    truth = 0.3 * w * np.cos(np.outer(t[1:], w))
    error = np.abs(v - truth)[settled].max(axis=0) / (0.3 * w)
    assert np.all(error < 0.02), error


def test_response_matches_the_continuous_filter_near_cutoff(paper_params, period):
    g = paper_params.cutoff
    w = g / 5.0
    t = np.arange(int(round(3.0 / period))) * period
    theta = np.sin(np.outer(t, w))
    v = differentiate(theta, g, period)
    h = 1j * w * g / (1j * w + g)  # continuous g s/(s+g) at s = jω
    expected = np.abs(h) * np.sin(np.outer(t[1:], w) + np.angle(h))
    settled = t[1:] > 1.0
    error = np.abs(v - expected)[settled].max(axis=0) / np.abs(h)
    assert np.all(error < 0.02), error


def test_ramp_slope_is_exact_in_steady_state(paper_params, period):
    t = np.arange(int(round(2.0 / period))) * period
    theta = np.outer(t, np.linspace(-2, 2, 8))
    v = differentiate(theta, paper_params.cutoff, period)
    np.testing.assert_allclose(v[-1], np.linspace(-2, 2, 8), rtol=1e-6)
