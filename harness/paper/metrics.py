"""Metrics of a run, as plain functions of arrays (tested in tests/test_metrics.py)."""
from __future__ import annotations

import numpy as np


def rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def window(t, x, t_from: float, t_to: float = np.inf):
    """Samples of ``x`` with t_from <= t <= t_to."""
    t = np.asarray(t)
    sel = (t >= t_from) & (t <= t_to)
    return np.asarray(x)[sel]


def steady_value(t, x, last: float = 0.5) -> float:
    """Mean of ``x`` over the last ``last`` seconds."""
    t = np.asarray(t)
    return float(np.mean(window(t, x, t[-1] - last)))


def sine_fit(t, x, frequency: float):
    """Least-squares fit x ~ c + A sin(w t + phi); returns (A, phi in rad, c)."""
    t = np.asarray(t, dtype=float)
    w = 2.0 * np.pi * frequency
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (a, b, c), *_ = np.linalg.lstsq(basis, np.asarray(x, dtype=float), rcond=None)
    return float(np.hypot(a, b)), float(np.arctan2(b, a)), float(c)
