"""The spool of a proportional valve: a 2nd-order lag from commanded to actual opening,

    z'' + 2 zeta wn z' + wn^2 z = wn^2 z_cmd,

solved in closed form for a command held over a step.  The spool depends on nothing but
its command, which is held between communication points, so the plant's integrator
carries only the piston and the chambers and evaluates the spool exactly at each of
its stages: the spool never limits the internal step, and it carries no integration
error.  ``rates`` is the same law as an ODE, for the full right-hand side that the
independent reference solver integrates.
``native/spool.h`` mirrors this module for the compiled plant step (tests/test_plant_native.py
holds the two equal, bit for bit).
"""
from __future__ import annotations

import math


class Spool:
    """Spool dynamics of natural frequency ``frequency`` (Hz) and damping ratio ``damping``."""

    __slots__ = ("wn2", "alpha", "two_alpha", "w", "kind")

    def __init__(self, frequency: float, damping: float):
        wn = 2.0 * math.pi * frequency
        self.wn2 = wn * wn
        self.alpha = damping * wn               # decay rate zeta wn
        self.two_alpha = 2.0 * self.alpha
        q = 1.0 - damping * damping
        self.w = wn * math.sqrt(abs(q))         # damped frequency, or the spread of the two real poles
        self.kind = "under" if q > 0.0 else "over" if q < 0.0 else "critical"

    def rates(self, z: float, zd: float, z_cmd: float):
        """(z', z'') of the spool ODE."""
        return zd, self.wn2 * (z_cmd - z) - self.two_alpha * zd

    def basis(self, tau: float):
        """(c, s) with e(tau) = c e0 + s (e0' + alpha e0) for the error e = z - z_cmd, and
        e'(tau) = c e0' - s (alpha e0' + wn^2 e0); the decay exp(-alpha tau) is folded in."""
        decay = math.exp(-self.alpha * tau)
        if self.kind == "under":
            wt = self.w * tau
            return decay * math.cos(wt), decay * math.sin(wt) / self.w
        if self.kind == "critical":
            return decay, decay * tau
        wt = self.w * tau
        if wt < 1.0:                            # near critical damping: no cancellation
            return decay * math.cosh(wt), decay * math.sinh(wt) / self.w
        fast = math.exp(-(self.alpha + self.w) * tau)      # two decaying exponentials: no overflow
        slow = math.exp(-(self.alpha - self.w) * tau)
        return 0.5 * (slow + fast), 0.5 * (slow - fast) / self.w

    def held(self, z0: float, zd0: float, z_cmd: float):
        """Coefficients (z_cmd, e0, e0' + alpha e0) of the response from (z0, zd0) to a held
        command; the opening at ``tau`` is ``z_cmd + c e0 + s g`` with ``(c, s) = basis(tau)``."""
        e0 = z0 - z_cmd
        return z_cmd, e0, zd0 + self.alpha * e0

    def response(self, z0: float, zd0: float, z_cmd: float, tau: float):
        """(z, z') at ``tau`` after (z0, zd0), the command held at ``z_cmd``."""
        c, s = self.basis(tau)
        e0 = z0 - z_cmd
        return z_cmd + c * e0 + s * (zd0 + self.alpha * e0), c * zd0 - s * (self.alpha * zd0 + self.wn2 * e0)
