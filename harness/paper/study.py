"""Every experiment of the paper, the comparisons it argues for and a sensitivity table:
one function that runs them all through the FMUs and writes data, figures and report."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from . import figures
from .experiment import run_scenario
from .report import write_report
from .scenarios import CONTACT, FREESPACE, PAPER_PEAK_FORCE, PAPER_SETS, PRESSURE, STIFF_POSITION

ESTIMATES = ("mass_est", "viscous_est", "fc_pos_est", "fc_neg_est")

SENSITIVITY = [
    # (label, plant overrides, matching controller-estimate overrides)
    ("moving mass 0.4 kg", {"moving_mass": 0.4}, {"mass_est": 0.4}),
    ("moving mass 1.0 kg", {"moving_mass": 1.0}, {"mass_est": 1.0}),
    ("Coulomb friction x0.5", {"coulomb_friction_pos": 1.5, "coulomb_friction_neg": 4.0},
     {"fc_pos_est": 1.5, "fc_neg_est": 4.0}),
    ("Coulomb friction x2", {"coulomb_friction_pos": 6.0, "coulomb_friction_neg": 16.0},
     {"fc_pos_est": 6.0, "fc_neg_est": 16.0}),
    ("supply 722 kPa", {"p_supply": 722e3}, {"p_supply": 722e3}),
    ("dead volume 3e-6 m3", {"dead_volume_a": 3e-6, "dead_volume_b": 3e-6},
     {"dead_volume_a": 3e-6, "dead_volume_b": 3e-6}),
    ("dead volume 8e-6 m3", {"dead_volume_a": 8e-6, "dead_volume_b": 8e-6},
     {"dead_volume_a": 8e-6, "dead_volume_b": 8e-6}),
    ("wall stiffness 1e5 N/m", {"wall_stiffness": 1e5}, {}),
    ("wall stiffness 1e6 N/m", {"wall_stiffness": 1e6}, {}),
]
"""Unsourced plant parameters varied one at a time on the Fig. 7 set; the controller's
estimate of the same quantity (where it has one) follows, so the model stays matched."""


TOLERANCE_CHECK = (1e-7, 1e-8)
"""Plant tolerances at which the contact runs are repeated: the spread of the peak force
against the default 1e-6 shows how far the impact is sensitive to small numerical details."""


def _scaled_estimates(factor: float) -> dict:
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    return {n: CONTROLLER_VARIABLES[n].start * factor for n in ESTIMATES}


def run_study(fmus: dict, out: Path, step: float = 1e-3, progress=None, sensitivity: bool = True) -> dict:
    """Run everything, write ``out/data/*.csv|json``, ``out/figures/*`` and ``out/report.{md,html}``."""
    out = Path(out)
    data, figs = out / "data", out / "figures"
    runs: dict = {}

    def go(key, scenario, **kw):
        if progress:
            progress(key)
        result, summary = run_scenario(scenario, fmus, data, name=key, step=step, **kw)
        runs[key] = {"result": result, "summary": summary, "scenario": scenario,
                     "plant": kw.get("plant", {}), "controller": kw.get("controller", {})}
        return result

    res = go("pressure", PRESSURE)
    figures.pressure_figure(res, figs / "fig4_pressure")
    res = go("freespace", FREESPACE)
    figures.position_figure(res, figs / "fig5_freespace",
                            "Fig. 5: free-space tracking, 1.5 Hz, +-50 mm (m = 0.5, b = 200, k = 800)")
    for factor in (0.8, 1.2):
        go(f"freespace_estimates_x{factor:g}", FREESPACE, controller=_scaled_estimates(factor))
    contact = {}
    for fig, imp in PAPER_SETS.items():
        res = go(f"contact_{fig}", CONTACT.with_impedance(**imp))
        contact[fig] = res
        figures.contact_figure(res, figs / f"{fig}_contact",
                               f"{fig.replace('fig', 'Fig. ')}: contact, m = {imp['m']:g}, b = {imp['b']:g}, k = {imp['k']:g}",
                               CONTACT.plant["wall_position"])
    figures.contact_overlay(contact, figs / "contact_overlay", PAPER_PEAK_FORCE)
    for fig, imp in PAPER_SETS.items():     # how much the peaks owe to rounding-level details
        for rtol in TOLERANCE_CHECK:
            go(f"contact_{fig}_rtol{rtol:g}", CONTACT.with_impedance(**imp), plant={"rtol": rtol})
    go("contact_loadcell", CONTACT, controller={"mode": 3})
    go("contact_stiff_position", CONTACT.with_impedance(**STIFF_POSITION))
    go("contact_no_spool_compensation", CONTACT, controller={"valve_compensation": False})
    for key in ("contact_loadcell", "contact_stiff_position", "contact_no_spool_compensation"):
        figures.contact_figure(runs[key]["result"], figs / key, key.replace("_", " "),
                               CONTACT.plant["wall_position"])
    if sensitivity:
        for i, (label, plant, ctrl) in enumerate(SENSITIVITY):
            go(f"sensitivity_{i}", replace(CONTACT, name="contact"), plant=plant, controller=ctrl)
            runs[f"sensitivity_{i}"]["label"] = label
    write_report(runs, out, step)
    return runs
