"""Metric functions used by the summaries and reports."""
import numpy as np
import pytest

from harness.paper.metrics import rms, sine_fit, steady_value, window


def test_sine_fit_recovers_amplitude_phase_and_offset():
    t = np.arange(0, 1, 1e-3)
    x = 3.0 + 2.0 * np.sin(2 * np.pi * 10 * t - 0.3)
    amp, phase, offset = sine_fit(t, x, 10.0)
    assert (amp, phase, offset) == pytest.approx((2.0, -0.3, 3.0), abs=1e-12)


def test_rms_window_and_steady_value():
    t = np.linspace(0, 2, 2001)
    x = np.where(t < 1.5, 10.0, 4.0)
    assert rms(np.sin(2 * np.pi * t[:-1])) == pytest.approx(np.sqrt(0.5), rel=1e-9)
    assert steady_value(t, x, last=0.4) == 4.0
    assert len(window(t, x, 1.0, 1.1)) == 101
