"""Reference trajectories (xd, xd', xd''), computed on the master side so the
controller FMU stays a clean component."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class RampHold:
    """Hold ``start`` until ``t_start``, ramp at ``speed`` to ``end``, then hold (Figs. 6-8)."""

    start: float = 0.020
    end: float = 0.060
    speed: float = 0.030
    t_start: float = 0.5

    def __call__(self, t: float):
        t_ramp = abs(self.end - self.start) / self.speed
        direction = 1.0 if self.end >= self.start else -1.0
        if t <= self.t_start:
            return self.start, 0.0, 0.0
        if t >= self.t_start + t_ramp:
            return self.end, 0.0, 0.0
        return self.start + direction * self.speed * (t - self.t_start), direction * self.speed, 0.0


@dataclass(frozen=True)
class Sine:
    """``centre + amplitude sin(2 pi f (t - t_start))`` after ``t_start`` (Fig. 5)."""

    centre: float = 0.075
    amplitude: float = 0.050
    frequency: float = 1.5
    t_start: float = 0.0

    def __call__(self, t: float):
        if t < self.t_start:
            return self.centre, 0.0, 0.0
        w = 2.0 * math.pi * self.frequency
        ph = w * (t - self.t_start)
        return (self.centre + self.amplitude * math.sin(ph), self.amplitude * w * math.cos(ph),
                -self.amplitude * w * w * math.sin(ph))


@dataclass(frozen=True)
class SinePressure:
    """Pressure demands for the pressure mode: chamber a sinusoidal, chamber b constant (Fig. 4)."""

    mean: float = 300e3
    amplitude: float = 50e3
    frequency: float = 10.0
    p_b: float = 200e3

    def __call__(self, t: float):
        return self.mean + self.amplitude * math.sin(2.0 * math.pi * self.frequency * t), self.p_b
