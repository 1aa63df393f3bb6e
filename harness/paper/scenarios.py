"""The paper's experiments as data: one definition each (docs/equations.md, section 6)."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Dict, Optional

from fmu_src.pneumatic_impedance.controller.impedance_loop import pressure_split
from fmu_src.pneumatic_impedance.cylinder import Cylinder
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES

from fmu_src.pneumatic_impedance.trajectory import RampHold, Sine, SinePressure

PAPER_SETS = {"fig6": dict(m=0.5, b=200.0, k=800.0),
              "fig7": dict(m=1.0, b=400.0, k=1600.0),
              "fig8": dict(m=2.0, b=800.0, k=3200.0)}
"""The three impedance sets of Figs. 6-8 (damping ratio 5, natural frequency 40 rad/s)."""
PAPER_PEAK_FORCE = {"fig6": 17.0, "fig7": 23.0, "fig8": 44.0}
"""Peak contact forces the paper reports (N)."""


@dataclass(frozen=True)
class Scenario:
    """One experiment: reference, plant and controller settings, duration."""

    name: str
    description: str
    reference: Callable
    duration: float = 4.0
    plant: Dict[str, object] = field(default_factory=dict)
    controller: Dict[str, object] = field(default_factory=dict)
    tracking_window: tuple = (0.0, float("inf"))
    """Time window (s) over which the tracking error is reported."""
    pressure_demand: Optional[Callable] = None
    """t -> (pa_demand, pb_demand) for the controller's pressure mode; None: constant 200 kPa."""

    def with_impedance(self, m: float, b: float, k: float) -> "Scenario":
        return replace(self, controller={**self.controller, "m": m, "b": b, "k": k})

    def source(self):
        """The master-side source: desired trajectory and (constant) pressure demands."""
        ref, demand = self.reference, self.pressure_demand or (lambda t: (200e3, 200e3))

        def signals(t: float):
            xd, xd_dot, xd_ddot = ref(t)
            pad, pbd = demand(t)
            return {"xd": xd, "xd_dot": xd_dot, "xd_ddot": xd_ddot, "pa_demand": pad, "pb_demand": pbd}
        return signals

    def plant_parameters(self) -> dict:
        """Plant parameters; starts at rest at the reference's first point, with the chamber
        pressures the controller's split (24) asks for at Fd = 0 (or the first pressure
        demands in pressure mode), so no start-up jump."""
        psum = self.controller.get("psum", 400e3)
        p_atm = self.plant.get("p_atm", PLANT_VARIABLES["p_atm"].start)
        if self.pressure_demand is not None:
            pa0, pb0 = self.pressure_demand(0.0)
        else:
            pa0, pb0 = pressure_split(0.0, psum, Cylinder(), p_atm)
        x0 = self.reference(0.0)[0]
        return {"x0": x0, "pa0": pa0, "pb0": pb0, **self.plant}

    def controller_parameters(self) -> dict:
        return dict(self.controller)


CONTACT = Scenario(
    "contact",
    "Free motion to contact (Figs. 6-8): ramp at 30 mm/s from 20 mm, starting at 0.5 s, "
    "toward a wall at 55.6 mm; the ramp stops at the estimated wall, 60 mm; Psum = 400 kPa. "
    "Tracking error reported before contact (t < 1.6 s).",
    RampHold(start=0.020, end=0.060, speed=0.030, t_start=0.5), duration=4.0,
    plant={"wall_on": True, "wall_position": 0.0556},
    controller={**PAPER_SETS["fig7"], "psum": 400e3}, tracking_window=(0.0, 1.6))

FREESPACE = Scenario(
    "freespace",
    "Free-space tracking (Fig. 5): 1.5 Hz sinusoid of +-50 mm about mid-stroke, after 0.5 s at rest; "
    "tracking error reported after the first period.",
    Sine(centre=0.075, amplitude=0.050, frequency=1.5, t_start=0.5), duration=3.5,
    controller={**PAPER_SETS["fig6"], "psum": 400e3}, tracking_window=(0.5 + 1 / 1.5, float("inf")))

PRESSURE = Scenario(
    "pressure",
    "Pressure tracking (Fig. 4): chamber a follows 300 kPa + 50 kPa sin(2 pi 10 Hz t), chamber b "
    "holds 200 kPa; the piston stays pressed on the wall at 55.6 mm (the paper's rig held it).",
    RampHold(start=0.0556, end=0.0556, speed=1.0, t_start=0.0), duration=1.0,
    plant={"wall_on": True, "wall_position": 0.0556},
    controller={"mode": 2},
    pressure_demand=SinePressure(300e3, 50e3, 10.0, 200e3),
    tracking_window=(0.3, float("inf")))

SCENARIOS = {s.name: s for s in (PRESSURE, FREESPACE, CONTACT)}

STIFF_POSITION = dict(m=0.6, b=300.0, k=20000.0)
"""A plain stiff position (PD) controller for comparison: no inertia shaping (m = M~),
k = 20 kN/m, b = 300 N s/m, through the same pressure loops."""
