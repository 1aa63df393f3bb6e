"""Compensation of the valve spool dynamics (an addition to the paper, on by default).

The 95 Hz spool lags the pressure loops so much that the paper's larger
impedance sets (m = 1 and 2 kg, b = 400 and 800 N s/m) oscillate in the
model: the active damping b - B~ needs a faster force loop.  This pre-filter
cancels the estimated 2nd-order spool poles and puts faster ones in their place:

    C(s) = (s^2 + 2 z wn s + wn^2) / wn^2  *  wf^2 / (s^2 + 2 z wf s + wf^2)

discretised with the plain bilinear (Tustin) transform, s = (2/T)(z-1)/(z+1): its
warping is small at the spool frequency, where the cancellation must be exact
(prewarping at wf would move the cancelling zeros).
Switch it off (``valve_compensation = false``) for the paper's controller as printed.
"""
from __future__ import annotations

import math


class SpoolCompensator:
    """Biquad on the commanded valve opening (any unit: it has unit DC gain)."""

    __slots__ = ("b", "a", "x1", "x2", "y1", "y2")

    def __init__(self, valve_hz: float, valve_damping: float, target_hz: float, sample_period: float):
        wn, wf = 2 * math.pi * valve_hz, 2 * math.pi * target_hz
        if wf * sample_period >= math.pi:
            raise ValueError(f"valve_compensation_frequency = {target_hz:g} Hz must be below the "
                             f"Nyquist frequency {0.5 / sample_period:g} Hz")
        c = 2.0 / sample_period
        z = valve_damping
        num = (1.0 * wf * wf / (wn * wn), 2 * z * wn * wf * wf / (wn * wn), wf * wf)
        den = (1.0, 2 * z * wf, wf * wf)

        def bilinear(p):
            return (p[0] * c * c + p[1] * c + p[2], 2 * p[2] - 2 * p[0] * c * c,
                    p[0] * c * c - p[1] * c + p[2])
        b, a = bilinear(num), bilinear(den)
        self.b = tuple(v / a[0] for v in b)
        self.a = tuple(v / a[0] for v in a)
        self.x1 = self.x2 = self.y1 = self.y2 = 0.0

    def update(self, x: float) -> float:
        b, a = self.b, self.a
        y = b[0] * x + b[1] * self.x1 + b[2] * self.x2 - a[1] * self.y1 - a[2] * self.y2
        self.x2, self.x1, self.y2, self.y1 = self.x1, x, self.y1, y
        return y

    def frequency_response(self, f_hz: float, sample_period: float) -> complex:
        zi = complex(math.cos(2 * math.pi * f_hz * sample_period), -math.sin(2 * math.pi * f_hz * sample_period))
        b, a = self.b, self.a
        return (b[0] + b[1] * zi + b[2] * zi * zi) / (a[0] + a[1] * zi + a[2] * zi * zi)

    def get_state(self):
        return [self.x1, self.x2, self.y1, self.y2]

    def set_state(self, s):
        self.x1, self.x2, self.y1, self.y2 = s
