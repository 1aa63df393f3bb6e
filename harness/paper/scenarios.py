"""The paper's experiments as data: one definition each (docs/equations.md, section 6).

A :class:`Scenario` is the one carrier of a run's settings: the reference, the plant's and
the controller's parameter overrides.  Everything else is derived from it after all
overrides are merged: the plant's initial state (:func:`rest_state`), the description,
the figure's title and the metrics' windows."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Dict, Mapping, Optional

from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES, MODES
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
from fmu_src.pneumatic_impedance.rest_state import rest_state
from fmu_src.pneumatic_impedance.trajectory import RampHold, Sine, SinePressure

PAPER_SETS = {"fig6": dict(m=0.5, b=200.0, k=800.0),
              "fig7": dict(m=1.0, b=400.0, k=1600.0),
              "fig8": dict(m=2.0, b=800.0, k=3200.0)}
"""The three impedance sets of Figs. 6-8 (damping ratio 5, natural frequency 40 rad/s)."""
PAPER_PEAK_FORCE = {"fig6": 17.0, "fig7": 23.0, "fig8": 44.0}
"""Peak contact forces the paper reports (N)."""

REFERENCE_FIELDS = {
    RampHold: {"x_start": "start", "x_end": "end", "speed": "speed", "t_start": "t_start"},
    Sine: {"centre": "centre", "amplitude": "amplitude", "frequency": "frequency", "t_start": "t_start"},
}
"""Reference-trajectory variable (``reference.NAME``) -> field of the trajectory object."""
PRESSURE_FIELDS = {"pa_mean": "mean", "pa_amplitude": "amplitude", "pa_frequency": "frequency", "pb_mean": "p_b"}
"""Pressure-demand variable (``reference.NAME``) -> field of :class:`SinePressure`."""
FIGURES = ("pressure", "position", "contact")


class SettingError(ValueError):
    """A setting a scenario cannot take (unknown name, or one its reference does not have)."""


FMU_KINDS = ("plant", "controller", "reference")
"""The FMUs a setting ``FMU.NAME`` names."""


def declarations_of(fmu: str):
    """The declarations of the FMU ``fmu`` (one of FMU_KINDS)."""
    from fmu_src.pneumatic_impedance.trajectory_variables import TRAJECTORY_VARIABLES
    return {"plant": PLANT_VARIABLES, "controller": CONTROLLER_VARIABLES, "reference": TRAJECTORY_VARIABLES}[fmu]


def split_settings(settings: dict):
    """``{"plant.x": 1, "controller.m": 2, "reference.speed": 3}`` -> (plant, controller, reference)."""
    out = {"plant": {}, "controller": {}, "reference": {}}
    for key, value in settings.items():
        fmu, _, var = key.partition(".")
        if fmu not in out or not var:
            raise ValueError(f"setting {key!r} must be plant.<name>, controller.<name> or reference.<name>")
        out[fmu][var] = value
    return out["plant"], out["controller"], out["reference"]


@dataclass(frozen=True)
class ScenarioSource:
    """The signals of a scenario's reference and pressure demands at ``t`` (a pure function of
    time that compares and hashes by its parts, so that a master may keep the values it
    computed for one and reuse them for an equal one)."""

    reference: object
    pressure_demand: Optional[SinePressure] = None

    def __call__(self, t: float) -> dict:
        xd, xd_dot, xd_ddot = self.reference(t)
        pad, pbd = self.pressure_demand(t) if self.pressure_demand is not None else (200e3, 200e3)
        return {"xd": xd, "xd_dot": xd_dot, "xd_ddot": xd_ddot, "pa_demand": pad, "pb_demand": pbd}


@dataclass(frozen=True)
class Scenario:
    """One experiment: reference, plant and controller settings, duration, figure kind."""

    name: str
    title: str
    """What the experiment is, in words (the description adds the settings)."""
    reference: Callable
    duration: float = 4.0
    plant: Dict[str, object] = field(default_factory=dict)
    controller: Dict[str, object] = field(default_factory=dict)
    pressure_demand: Optional[SinePressure] = None
    """t -> (pa_demand, pb_demand) for the controller's pressure mode; None: constant 200 kPa."""
    figure: str = "position"
    """Which figure shows this scenario: one of FIGURES."""
    paper_impedances: tuple = ()
    """The target impedances (m, b, k) with which the run is the paper's figure that the
    title names in parentheses; with another impedance the title leaves the reference out.
    Empty: the title's reference holds whatever the impedance (the pressure mode has none)."""

    # --- settings --------------------------------------------------------------------
    def with_settings(self, plant: Optional[Mapping] = None, controller: Optional[Mapping] = None,
                      reference: Optional[Mapping] = None) -> "Scenario":
        """This scenario with overrides merged in (later ones win); reference names are the
        ReferenceTrajectory FMU's (x_start, speed, centre, frequency, pa_mean, ...)."""
        ref, demand = self.reference, self.pressure_demand
        for name, value in (reference or {}).items():
            ref_fields = REFERENCE_FIELDS.get(type(ref), {})
            if name in ref_fields:
                ref = replace(ref, **{ref_fields[name]: float(value)})
            elif name in PRESSURE_FIELDS and demand is not None:
                demand = replace(demand, **{PRESSURE_FIELDS[name]: float(value)})
            else:
                allowed = list(ref_fields) + (list(PRESSURE_FIELDS) if demand is not None else [])
                raise SettingError(f"reference.{name}: the {self.name} scenario's reference has "
                                   f"{', '.join(allowed)}")
        return replace(self, reference=ref, pressure_demand=demand,
                       plant={**self.plant, **(plant or {})},
                       controller={**self.controller, **(controller or {})})

    def with_impedance(self, m: float, b: float, k: float) -> "Scenario":
        return self.with_settings(controller={"m": m, "b": b, "k": k})

    def merged(self, fmu: str) -> dict:
        """Every parameter of ``fmu`` ("plant" or "controller"): declared defaults, then this
        scenario's values (for the plant, with the derived initial state)."""
        if fmu == "plant":
            return {**PLANT_VARIABLES.defaults("parameter"), **self.plant_parameters()}
        return {**CONTROLLER_VARIABLES.defaults("parameter"), **self.controller}

    def reference_settings(self) -> dict:
        """The reference as ReferenceTrajectory-FMU parameters (names as in ``with_settings``)."""
        out = {name: getattr(self.reference, f) for name, f in REFERENCE_FIELDS.get(type(self.reference), {}).items()}
        if self.pressure_demand is not None:
            out.update({name: getattr(self.pressure_demand, f) for name, f in PRESSURE_FIELDS.items()})
        return out

    def source(self) -> "ScenarioSource":
        """The master-side source: desired trajectory and pressure demands."""
        return ScenarioSource(self.reference, self.pressure_demand)

    def plant_parameters(self) -> dict:
        """Plant parameters: the initial state derived from the merged controller settings
        (at rest at the reference's first point, chambers at the controller's demands; see
        ``rest_state``), then this scenario's plant overrides (an explicit x0/pa0/pb0 wins)."""
        demands = self.pressure_demand(0.0) if self.pressure_demand is not None else None
        return {**rest_state(self.controller, self.reference(0.0)[0], demands), **self.plant}

    def controller_parameters(self) -> dict:
        return dict(self.controller)

    # --- what follows from the settings ------------------------------------------------
    def wall_position(self) -> Optional[float]:
        """The wall's position (m) if the run has a wall, else None."""
        p = self.merged("plant")
        return float(p["wall_position"]) if p["wall_on"] else None

    def tracking_from(self) -> float:
        """Start of the tracking-error window: after the first period of a sine (the start
        transient), after three periods of a pressure demand, from 0 for a ramp."""
        if self.pressure_demand is not None:
            return 3.0 / self.pressure_demand.frequency if self.pressure_demand.frequency > 0 else 0.0
        if isinstance(self.reference, Sine) and self.reference.frequency > 0:
            return self.reference.t_start + 1.0 / self.reference.frequency
        return 0.0

    def impedance_text(self) -> str:
        c = self.merged("controller")
        mode = MODES[int(c["mode"]) - 1]
        if mode == "pressure":
            return "pressure mode"
        law = "" if mode == "impedance" else ", with the load cell"
        return (f"m = {c['m']:g} kg, b = {c['b']:g} N s/m, k = {c['k']:g} N/m, "
                f"Psum = {c['psum'] / 1e3:g} kPa{law}")

    def shown_title(self) -> str:
        """``title``, its "(Fig. N)" left out where the impedance is not one the paper ran."""
        if not self.paper_impedances or "(" not in self.title:
            return self.title
        c = self.merged("controller")
        if MODES[int(c["mode"]) - 1] != "pressure" and any(
                all(abs(float(c[n]) - v) <= 1e-9 * max(abs(v), 1.0) for n, v in zip("mbk", imp))
                for imp in self.paper_impedances):
            return self.title
        return self.title.rsplit(" (", 1)[0]

    def figure_title(self) -> str:
        """A figure title in words with units, from the settings."""
        wall = self.wall_position()
        at = f", wall at {wall * 1e3:.1f} mm" if wall is not None and self.figure == "contact" else ""
        if self.pressure_demand is not None:
            d = self.pressure_demand
            return (f"{self.shown_title()}: chamber a {d.mean / 1e3:g} kPa + {d.amplitude / 1e3:g} kPa at "
                    f"{d.frequency:g} Hz, chamber b {d.p_b / 1e3:g} kPa")
        return f"{self.shown_title()}: {self.impedance_text()}{at}"

    @property
    def description(self) -> str:
        """What this run does, from its actual settings."""
        ref, p = self.reference, self.merged("plant")
        if self.pressure_demand is not None:
            d = self.pressure_demand
            what = (f"chamber a follows {d.mean / 1e3:g} kPa + {d.amplitude / 1e3:g} kPa "
                    f"sin(2 pi {d.frequency:g} Hz t), chamber b holds {d.p_b / 1e3:g} kPa")
        elif isinstance(ref, RampHold):
            what = (f"hold {ref.start * 1e3:g} mm, at {ref.t_start:g} s ramp at {ref.speed * 1e3:g} mm/s "
                    f"to {ref.end * 1e3:g} mm and hold")
        elif isinstance(ref, Sine):
            what = (f"{ref.frequency:g} Hz sinusoid of +-{ref.amplitude * 1e3:g} mm about {ref.centre * 1e3:g} mm "
                    f"after {ref.t_start:g} s at rest")
        else:
            what = repr(ref)
        wall = (f"; wall at {p['wall_position'] * 1e3:.1f} mm, stiffness {p['wall_stiffness']:g} N/m"
                if p["wall_on"] else "; no wall")
        return f"{self.shown_title()}: {what}{wall}; {self.impedance_text()}; {self.duration:g} s"

    def settings(self) -> dict:
        """``FMU.NAME`` -> value: the plant and controller settings that differ from the
        declared defaults, and the reference's settings."""
        out = {}
        for fmu, decls, values in (("plant", PLANT_VARIABLES, self.plant),
                                   ("controller", CONTROLLER_VARIABLES, self.controller)):
            for k, v in values.items():
                if k in decls.by_name and decls[k].start != v:
                    out[f"{fmu}.{k}"] = v
        out.update({f"reference.{k}": v for k, v in self.reference_settings().items()})
        return out


CONTACT = Scenario(
    "contact", "Free motion to contact (Figs. 6-8)",
    RampHold(start=0.020, end=0.060, speed=0.030, t_start=0.5), duration=4.0,
    plant={"wall_on": True, "wall_position": 0.0556},
    controller={**PAPER_SETS["fig7"], "psum": 400e3}, figure="contact",
    paper_impedances=tuple((s["m"], s["b"], s["k"]) for s in PAPER_SETS.values()))

FREESPACE = Scenario(
    "freespace", "Free-space tracking (Fig. 5)",
    Sine(centre=0.075, amplitude=0.050, frequency=1.5, t_start=0.5), duration=3.5,
    controller={**PAPER_SETS["fig6"], "psum": 400e3}, figure="position",
    paper_impedances=((PAPER_SETS["fig6"]["m"], PAPER_SETS["fig6"]["b"], PAPER_SETS["fig6"]["k"]),))

PRESSURE = Scenario(
    "pressure", "Pressure tracking (Fig. 4), piston held on the wall",
    RampHold(start=0.0556, end=0.0556, speed=1.0, t_start=0.0), duration=1.0,
    plant={"wall_on": True, "wall_position": 0.0556},
    controller={"mode": 2},
    pressure_demand=SinePressure(300e3, 50e3, 10.0, 200e3), figure="pressure")

SCENARIOS = {s.name: s for s in (PRESSURE, FREESPACE, CONTACT)}
assert all(s.figure in FIGURES for s in SCENARIOS.values())

STIFF_POSITION = dict(m=0.6, b=300.0, k=20000.0)
"""A plain stiff position (PD) controller for comparison: no inertia shaping (m = M~),
k = 20 kN/m, b = 300 N s/m, through the same pressure loops."""
