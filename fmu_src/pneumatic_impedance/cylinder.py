"""Cylinder geometry shared by the plant and the controller's model of it."""
from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Cylinder:
    """Double-acting cylinder; see ``conventions`` for the sense of ``x``.

    The areas are computed once (they are read in every right-hand-side evaluation).  No
    defaults here: the values are declared once, in ``plant/variables.py``; build one from a
    parameter dict with :meth:`from_parameters`."""

    bore: float
    rod_diameter: float
    stroke: float
    dead_volume_a: float
    dead_volume_b: float
    area_a: float = field(init=False)
    """Cap-side piston area Aa (m^2)."""
    area_rod: float = field(init=False)
    """Rod area Ar (m^2)."""
    area_b: float = field(init=False)
    """Rod-side piston area Ab = Aa - Ar (m^2)."""

    def __post_init__(self):
        area_a = math.pi / 4.0 * self.bore ** 2
        area_rod = math.pi / 4.0 * self.rod_diameter ** 2
        object.__setattr__(self, "area_a", area_a)
        object.__setattr__(self, "area_rod", area_rod)
        object.__setattr__(self, "area_b", area_a - area_rod)

    @classmethod
    def from_parameters(cls, p) -> "Cylinder":
        """The cylinder of a parameter dict that has the plant's (or the controller's) geometry names."""
        return cls(p["bore"], p["rod_diameter"], p["stroke"], p["dead_volume_a"], p["dead_volume_b"])

    def volumes(self, x: float):
        """Chamber volumes (Va, Vb) in m^3 at position ``x``."""
        return (self.dead_volume_a + self.area_a * x,
                self.dead_volume_b + self.area_b * (self.stroke - x))

    def force(self, pa: float, pb: float, p_atm: float) -> float:
        """Actuator force, eq. (18): F = Pa Aa - Pb Ab - Patm Ar."""
        return pa * self.area_a - pb * self.area_b - p_atm * self.area_rod   # (18)
