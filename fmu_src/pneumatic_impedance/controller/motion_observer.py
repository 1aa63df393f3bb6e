"""Motion observer: position, velocity and the environment force from the position sensor
and the force the controller demands, in place of differentiating the position.

The plant model (18), M~ x'' + B~ x' + Ff~ = F + Fe, is driven by the force demand of the
last sample (the pressure loops make the actuator give it).  What the model does not know
is an acceleration d that the observer estimates with its rate j (a ramp, not a constant):
the environment force, friction the estimate misses, a mass that is not M~ and the force
loop's own lag and error.  Each sample the model predicts x, v, d and j, and the position
reading corrects them with four error poles at ``bandwidth_hz``.

Why not the differentiating filters of the paper:
- their velocity lags by the filter's phase wherever the piston moves, and the motion
  loop's damping then fails at tens of Hz (a heavy target rang at 30-40 Hz);
- each derivative raises the position sensor's noise by the frequency, and that noise
  reaches the valves.
The observer's velocity follows the demanded force without that lag; the sensor's noise
reaches it only through the correction gains.

Why a ramp for d: where the piston stands still (on a wall, or held by static friction) and
the demand changes, the model predicts motion that the sensor does not see, and a
constant-d observer reads a force changing at a rate r as a velocity of about 3 r / (M~ w^2)
until it catches up (w the observer's bandwidth): damping on that velocity acts as a lag on
the force, and held pistons wandered at 2-5 Hz.  With the rate j in the model a steadily
changing force leaves no velocity error.
"""
from __future__ import annotations

import math


class MotionObserver:
    """x, v, d = (Fe + what the model misses) / M~ and its rate j, one sample at a time."""

    __slots__ = ("ts", "mass", "viscous", "damping", "l_x", "l_v", "l_d", "l_j", "x", "v", "d", "j", "drive")

    def __init__(self, bandwidth_hz: float, sample_period: float, mass_est: float, viscous_est: float):
        t = sample_period
        self.mass, self.viscous = mass_est, viscous_est
        self.damping = t * viscous_est / mass_est   # B~ T / M~, taken implicitly: stable however large
        q = math.exp(-2.0 * math.pi * bandwidth_hz * t)
        r = 1.0 - q
        # error dynamics (I - L C) A of the current estimator: a fourfold pole at q
        self.ts = t
        self.l_x = 1.0 - q * q * q * q
        self.l_v = r * r * (11.0 * q * q + 14.0 * q + 11.0) / (6.0 * t)
        self.l_d = 2.0 * r * r * r * (1.0 + q) / (t * t)
        self.l_j = r * r * r * r / (t * t * t)
        self.x = None           # not started: the first reading
        self.v = self.d = self.j = 0.0
        self.drive = 0.0        # (Fd - Ff~) / M~ of the last sample, acting to this one

    def update(self, x_meas: float) -> float:
        """The estimate at this sample from the last one and the reading ``x_meas``; returns v."""
        if self.x is None:
            self.x = x_meas
            return self.v
        t = self.ts
        # (18) over one period, the viscous term B~ v implicit (backward Euler) and x by the
        # trapezoidal rule: without damping exactly x + T v + T^2/2 (drive + d) + T^3/6 j
        v_pred = (self.v + t * (self.drive + self.d) + 0.5 * t * t * self.j) / (1.0 + self.damping)  # (18)
        x_pred = self.x + 0.5 * t * (self.v + v_pred) - t * t * t / 12.0 * self.j         # (18)
        d_pred = self.d + t * self.j
        innovation = x_meas - x_pred
        self.x = x_pred + self.l_x * innovation
        self.v = v_pred + self.l_v * innovation
        self.d = d_pred + self.l_d * innovation
        self.j += self.l_j * innovation
        return self.v

    def environment_force(self) -> float:
        """Fe~ of (18): the force the model does not explain, M~ d."""
        return self.mass * self.d                                                         # (18)

    def drive_with(self, f_demand: float, ff_est: float) -> float:
        """The model's acceleration (18) under this sample's force demand, held to the next
        sample; returns the acceleration estimate (18), the model's plus d."""
        self.drive = (f_demand - ff_est) / self.mass                                    # (18)
        return (f_demand - self.viscous * self.v - ff_est) / self.mass + self.d          # (18)

    def get_state(self):
        return [self.x, self.v, self.d, self.j, self.drive]

    def set_state(self, s):
        self.x, self.v, self.d, self.j, self.drive = s
