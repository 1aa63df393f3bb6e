"""Every experiment of the paper, the comparisons it argues for and a sensitivity table:
one function that runs them all through the FMUs and writes data, figures and report."""
from __future__ import annotations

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


COMPARISONS = {
    "contact_loadcell": ("Contact with the classic load-cell law (3)-(4), Fig. 7 set", {"mode": 3}),
    "contact_stiff_position": ("Contact under stiff position control (m = M~, b = 300 N s/m, k = 20 kN/m)",
                               STIFF_POSITION),
    "contact_direct_law": ("Contact through the paper's law (20) applied directly (no reference model), "
                           "Fig. 7 set", {"reference_model": False}),
    "contact_no_spool_compensation": ("Contact without the spool compensation, Fig. 7 set",
                                      {"valve_compensation": False}),
}
"""The comparisons the paper argues for: run key -> (title in words, controller overrides)."""
EXPECTED_UNSTABLE = ("contact_direct_law",)
"""Runs the report shows because they are unstable: the paper's law (20) applied directly
oscillates on the Fig. 7 set.  Their verdict is reported, not counted against ``all``."""
LABELS = {"fig6": "Fig. 6 set (m = 0.5 kg)", "fig7": "Fig. 7 set (m = 1 kg)", "fig8": "Fig. 8 set (m = 2 kg)"}


def run_study(fmus: dict, out: Path, step: float = 1e-3, progress=None, sensitivity: bool = True,
              envelope=None, log=None, draw: bool = True) -> dict:
    """Run everything, write ``out/data/*.csv|json``, ``out/figures/*`` and ``out/report.{md,html}``.

    ``progress(key, n, total)`` is called before each run.  ``envelope``: a stability envelope
    (``python -m harness envelope``, as ``report.EnvelopeSummary``) to include in the report; ``log``:
    the master's message callback (FMU warnings as they come); ``draw`` False: no figures
    (a previous run's are removed; the report says where a figure is left out)."""
    out = Path(out)
    data, figs = out / "data", out / "figures"
    runs: dict = {}
    plan = study_plan(sensitivity)

    def go(key, scenario, figure: str = "", title: str = ""):
        if progress:
            progress(key, len(runs) + 1, len(plan))
        result, summary = run_scenario(scenario, fmus, data, name=key, step=step, log=log)
        runs[key] = {"result": result, "summary": summary, "scenario": scenario}
        if figure:
            if result.error or len(result.time) < 2 or not draw:
                figures.remove_figures(figs / figure)
            else:
                figures.scenario_figure(scenario, result, figs / figure, title)
        return result

    for key, scenario, figure, title, label in plan:
        go(key, scenario, figure, title)
        if label:
            runs[key]["label"] = label
    contact = {f: runs[f"contact_{f}"]["result"] for f in PAPER_SETS}
    if draw:
        figures.contact_overlay(contact, figs / "contact_overlay", PAPER_PEAK_FORCE, LABELS)
    else:
        figures.remove_figures(figs / "contact_overlay")
    write_report(runs, out, step, envelope=envelope)
    return runs


def study_plan(sensitivity: bool = True) -> list:
    """Every run of the study: (key, scenario, figure name or "", figure title or "", label)."""
    plan = [("pressure", PRESSURE, "fig4_pressure", "", ""),
            ("freespace", FREESPACE, "fig5_freespace", "", "")]
    for factor in (0.8, 1.2):
        plan.append((f"freespace_estimates_x{factor:g}",
                     FREESPACE.with_settings(controller=_scaled_estimates(factor)), "", "", ""))
    for fig, imp in PAPER_SETS.items():
        plan.append((f"contact_{fig}", CONTACT.with_impedance(**imp), f"{fig}_contact", "", ""))
    for fig, imp in PAPER_SETS.items():     # how much the peaks owe to rounding-level details
        for rtol in TOLERANCE_CHECK:
            plan.append((f"contact_{fig}_rtol{rtol:g}",
                         CONTACT.with_impedance(**imp).with_settings(plant={"rtol": rtol}), "", "", ""))
    for key, (title, ctrl) in COMPARISONS.items():
        plan.append((key, CONTACT.with_settings(controller=ctrl), key, title, ""))
    if sensitivity:
        for i, (label, plant, ctrl) in enumerate(SENSITIVITY):
            plan.append((f"sensitivity_{i}", CONTACT.with_settings(plant=plant, controller=ctrl), "", "", label))
    return plan
