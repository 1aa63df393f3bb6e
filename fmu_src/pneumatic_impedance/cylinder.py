"""Cylinder geometry shared by the plant and the controller's model of it."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Cylinder:
    """Double-acting cylinder; see ``conventions`` for the sense of ``x``."""

    bore: float = 0.020
    rod_diameter: float = 0.008
    stroke: float = 0.150
    dead_volume_a: float = 5e-6
    dead_volume_b: float = 5e-6

    @property
    def area_a(self) -> float:
        """Cap-side piston area Aa (m^2)."""
        return math.pi / 4.0 * self.bore ** 2

    @property
    def area_rod(self) -> float:
        """Rod area Ar (m^2)."""
        return math.pi / 4.0 * self.rod_diameter ** 2

    @property
    def area_b(self) -> float:
        """Rod-side piston area Ab = Aa - Ar (m^2)."""
        return self.area_a - self.area_rod

    def volumes(self, x: float):
        """Chamber volumes (Va, Vb) in m^3 at position ``x``."""
        return (self.dead_volume_a + self.area_a * x,
                self.dead_volume_b + self.area_b * (self.stroke - x))

    def force(self, pa: float, pb: float, p_atm: float) -> float:
        """Actuator force, eq. (18): F = Pa Aa - Pb Ab - Patm Ar."""
        return pa * self.area_a - pb * self.area_b - p_atm * self.area_rod   # (18)
