"""The target impedance (19) as a reference model, and the motion loop that tracks it.

The paper's law (20) asks the actuator for the force that makes the plant (18) obey the
target (19).  Applied directly, it feeds the acceleration estimate back with the gain
(M~ - m) and the velocity with (B~ - b): above the acceleration filter's cut-off the
rendered inertia falls back to the slide's own M, while the damping b stays, so the
damping loop's crossover (b - B~)/M (617 rad/s for the Fig. 7 set, 1283 rad/s for
Fig. 8) lies beyond what the force loop can deliver through a sample of delay, the
95 Hz spool and the filters: the loop oscillates near 70-100 Hz (measured by
linearising the sampled loop; see docs/modelling.md).

Here the same balance is solved the other way round (an admittance realisation of (19)):

- the environment force follows from (18) with the actuator force the pressure sensors
  give, Fe~ = M~ x'' + B~ x' + Ff~ - (Pa Aa - Pb Ab - Patm Ar), low-passed;
- the reference model m (xr'' - xd'') + b (xr' - xd') + k (xr - xd) = Fe~ (19) gives the
  motion the target impedance would make under that force;
- a motion loop of fixed bandwidth (three real poles at ``tracking_bandwidth``, on the
  estimated mass M~) tracks xr with the model force M~ xr'' + B~ xr' + Ff~ as feedforward.

Where the motion loop tracks (x = xr), its force is exactly (20); its bandwidth no longer
depends on the target, so light and heavy, soft and stiff targets are all rendered within
the actuator's bandwidth, and the integral action makes the steady actuator force equal
k (xd - x) on a wall.  Still load-cell free: only position and the two chamber pressures.
"""
from __future__ import annotations

import math


class ReferenceModel:
    """x_r of the target impedance (19) driven by a force, stepped by the trapezoidal rule
    (A-stable for every m > 0, b, k >= 0, no numerical damping)."""

    __slots__ = ("x", "v", "a")

    def __init__(self):
        self.x = None               # not started: takes the reference's first point
        self.v = self.a = 0.0

    def step(self, fe, xd, xd_dot, xd_ddot, m, b, k, h):
        """Advance by ``h`` with the environment force ``fe`` held; returns (xr, xr', xr'')."""
        if self.x is None:
            self.x, self.v, self.a = xd, xd_dot, xd_ddot
        x0, v0, a0 = self.x, self.v, self.a
        # m a1 = fe + m xd'' + b (xd' - v1) + k (xd - x1)                              (19)
        # v1 = v0 + h/2 (a0 + a1),  x1 = x0 + h/2 (v0 + v1)          (trapezoidal rule)
        drive = fe + m * xd_ddot + b * xd_dot + k * xd
        v_pred = v0 + 0.5 * h * a0
        x_pred = x0 + h * v0 + 0.25 * h * h * a0
        a1 = (drive - b * v_pred - k * x_pred) / (m + 0.5 * b * h + 0.25 * k * h * h)
        v1 = v_pred + 0.5 * h * a1
        self.x, self.v, self.a = x0 + 0.5 * h * (v0 + v1), v1, a1
        return self.x, self.v, self.a

    def get_state(self):
        return [self.x, self.v, self.a]

    def set_state(self, s):
        self.x, self.v, self.a = s


class MotionLoop:
    """PID on the position error xr - x with three real closed-loop poles at ``bandwidth_hz``
    for the estimated mass: M~ e''' + ... gives gains 3 w^2 M~, 3 w M~, w^3 M~.

    The integral stops while the force demand is saturated in the direction it would
    push further (anti-windup)."""

    __slots__ = ("kp", "kd", "ki", "ts", "integral")

    def __init__(self, bandwidth_hz: float, mass_est: float, sample_period: float):
        w = 2.0 * math.pi * bandwidth_hz
        self.kp, self.kd, self.ki = 3.0 * w * w * mass_est, 3.0 * w * mass_est, w ** 3 * mass_est
        self.ts = sample_period
        self.integral = 0.0

    def force(self, e: float, e_dot: float) -> float:
        """The feedback force for the error ``e`` = xr - x and its rate."""
        return self.kp * e + self.kd * e_dot + self.ki * (self.integral + e * self.ts)

    def reference_force(self, xr: float, vr: float) -> float:
        """The part of ``force`` that the reference motion alone gives (kp xr + kd vr): its
        rate is fed forward, the rest (the measured position's) is not differentiated."""
        return self.kp * xr + self.kd * vr

    def integrate(self, e: float, saturation: int) -> None:
        """Take this sample's error into the integral unless the force is saturated
        (``saturation`` +1 / -1) in the direction the error pushes."""
        if saturation == 0 or (saturation > 0) != (e > 0.0):
            self.integral += e * self.ts

    def get_state(self):
        return [self.integral]

    def set_state(self, s):
        (self.integral,) = s
