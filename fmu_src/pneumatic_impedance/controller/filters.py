"""Differentiating filters H(s) = s wc / (s + wc), discretised.

Discretisation: the backward difference of the input followed by the exact
(zero-order-hold) discretisation of the first-order low-pass wc / (s + wc):

    y[k] = p y[k-1] + (1 - p) (u[k] - u[k-1]) / T,   p = exp(-wc T)

The pole is exactly the continuous one mapped by z = exp(sT); a ramp of slope
c gives y -> c exactly; DC gain is zero.  (Tustin would warp the 100 Hz pole
at a 1 kHz sample rate and ring at the Nyquist frequency.)
"""
from __future__ import annotations

import math


class DifferentiatingFilter:
    """One discretised differentiating filter with its two states."""

    __slots__ = ("pole", "gain", "u_prev", "y")

    def __init__(self, cutoff_hz: float, sample_period: float):
        wc = 2.0 * math.pi * cutoff_hz
        self.pole = math.exp(-wc * sample_period)
        self.gain = (1.0 - self.pole) / sample_period
        self.u_prev = None
        self.y = 0.0

    def update(self, u: float) -> float:
        """Feed the sample ``u``; returns the filtered derivative.  The first sample
        only initialises the filter (output 0: no start-up kick)."""
        if self.u_prev is not None:
            self.y = self.pole * self.y + self.gain * (u - self.u_prev)
        self.u_prev = u
        return self.y

    def get_state(self):
        return [self.u_prev, self.y]

    def set_state(self, s):
        self.u_prev, self.y = s

    def frequency_response(self, f_hz: float, sample_period: float) -> complex:
        """H(exp(j w T)) of the discrete filter, for tests and reports."""
        z = complex(math.cos(2 * math.pi * f_hz * sample_period), math.sin(2 * math.pi * f_hz * sample_period))
        return self.gain * (1 - 1 / z) / (1 - self.pole / z)


class LowPassFilter:
    """First-order low-pass wc / (s + wc), discretised exactly for a held input (ZOH):
    y[k] = p y[k-1] + (1 - p) u[k], p = exp(-wc T).  The first sample sets the output."""

    __slots__ = ("pole", "cutoff", "ts", "y")

    def __init__(self, cutoff_hz: float, sample_period: float):
        self.cutoff, self.ts = cutoff_hz, sample_period
        self.pole = math.exp(-2.0 * math.pi * cutoff_hz * sample_period)
        self.y = None

    def set_cutoff(self, cutoff_hz: float) -> None:
        """Move the cut-off between samples (the output stays where it is)."""
        if cutoff_hz != self.cutoff:
            self.cutoff = cutoff_hz
            self.pole = math.exp(-2.0 * math.pi * cutoff_hz * self.ts)

    def update(self, u: float) -> float:
        self.y = u if self.y is None else self.pole * self.y + (1.0 - self.pole) * u
        return self.y

    def get_state(self):
        return [self.y]

    def set_state(self, s):
        (self.y,) = s
