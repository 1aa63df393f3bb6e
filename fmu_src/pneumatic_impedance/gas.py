"""Compressible mass flow through an orifice, eqs. (13)-(16).

Psi(Pu, Pd) is the mass flux per unit effective area (kg/(s m^2)).  The
discharge coefficient Cf is folded into the *effective* area (Cf A), as the
valve data of ``docs/parameters.md`` give it, so Psi here has Cf = 1.

Regularisation at zero pressure drop: the unchoked branch of (15) has an
infinite slope at Pd/Pu = 1, which makes the chamber ODE infinitely stiff there.
Above the pressure ratio ``linear_ratio`` (default 0.995, a drop of 0.5 % of
the upstream pressure) Psi is replaced by the straight line from its value at
``linear_ratio`` to zero at ratio 1.  The result is continuous, exactly zero at
zero drop, has a finite slope, and equals (15) everywhere else.
"""
from __future__ import annotations

import math


def flow_constants(kappa: float, gas_r: float):
    """C1, C2, Cr of eq. (16) for ratio of specific heats ``kappa`` and gas constant ``gas_r``."""
    c1 = math.sqrt(kappa / gas_r * (2.0 / (kappa + 1.0)) ** ((kappa + 1.0) / (kappa - 1.0)))
    c2 = math.sqrt(2.0 * kappa / (gas_r * (kappa - 1.0)))
    cr = (2.0 / (kappa + 1.0)) ** (kappa / (kappa - 1.0))
    return c1, c2, cr


class OrificeFlow:
    """Psi of eq. (15) for one gas, with the documented regularisation."""

    __slots__ = ("kappa", "c1", "c2", "cr", "sqrt_t", "linear_ratio", "_e1", "_e2",
                 "_lin_slope")

    def __init__(self, kappa: float, gas_r: float, temperature: float, linear_ratio: float):
        """No defaults: the gas values are declared once (``plant/variables.py``); see
        :meth:`from_parameters`."""
        self.kappa = kappa
        self.c1, self.c2, self.cr = flow_constants(kappa, gas_r)          # (16)
        self.sqrt_t = math.sqrt(temperature)
        self.linear_ratio = linear_ratio
        self._e1 = 1.0 / kappa
        self._e2 = (kappa - 1.0) / kappa
        # Psi/(Pu/sqrt T) at linear_ratio, divided by the ratio span down to 1.
        g = self.c2 * linear_ratio ** self._e1 * math.sqrt(1.0 - linear_ratio ** self._e2)
        self._lin_slope = g / (1.0 - linear_ratio)

    @classmethod
    def from_parameters(cls, p) -> "OrificeFlow":
        """The orifice flow of a parameter dict with the declared gas names."""
        return cls(p["kappa"], p["gas_r"], p["gas_temperature"], p["flow_linear_ratio"])

    def psi(self, p_up: float, p_down: float) -> float:
        """Signed mass flux from ``p_up`` to ``p_down``; negative when ``p_down > p_up``
        (the flow reverses and runs from the higher to the lower pressure)."""
        if p_down > p_up:
            return -self.psi(p_down, p_up)
        if p_up <= 0.0:
            return 0.0
        ratio = p_down / p_up
        scale = p_up / self.sqrt_t
        if ratio <= self.cr:                                                # (15) choked
            return self.c1 * scale
        if ratio > self.linear_ratio:                                       # regularised
            return scale * self._lin_slope * (1.0 - ratio)
        return self.c2 * scale * ratio ** self._e1 * math.sqrt(1.0 - ratio ** self._e2)  # (15)

    def valve_flux(self, area: float, p_chamber: float, p_supply: float, p_atm: float) -> float:
        """Psi of eq. (14) for a 3-way valve of signed area: supply -> chamber for
        A >= 0, chamber -> exhaust for A < 0.  Mass flow (13) is ``area * valve_flux``."""
        if area >= 0.0:
            return self.psi(p_supply, p_chamber)                             # (14)
        return self.psi(p_chamber, p_atm)                                    # (14)

    def valve_mass_flow(self, area: float, p_chamber: float, p_supply: float, p_atm: float) -> float:
        """Mass flow into the chamber (kg/s), eq. (13): m_dot = A Psi."""
        return area * self.valve_flux(area, p_chamber, p_supply, p_atm)      # (13)
