"""Physical faults, each a scenario: the contact experiment of Fig. 7 with one
fault injected, run through both FMUs, summarised in a short report."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

from . import figures
from .experiment import run_scenario
from .safe_state import codes_text
from .scenarios import CONTACT


@dataclass(frozen=True)
class Fault:
    name: str
    description: str
    plant: dict = field(default_factory=dict)
    controller: dict = field(default_factory=dict)


FAULTS = (
    Fault("supply_lost", "supply pressure drops to atmospheric at 2.5 s (piston on the wall)",
          plant={"fault_supply_time": 2.5}),
    Fault("position_frozen", "position reading freezes at 1.0 s, during the ramp", plant={"fault_x_freeze_time": 1.0}),
    Fault("position_spike", "position reading jumps by +100 mm for one step at 1.0 s",
          plant={"fault_x_spike_time": 1.0}),
    Fault("valve_a_stuck", "spool of valve a sticks at 1.0 s", plant={"fault_valve_a_stuck_time": 1.0}),
    Fault("wall_10x_stiffer", "wall stiffness 3e6 N/m instead of 3e5", plant={"wall_stiffness": 3e6}),
    Fault("wall_10x_softer", "wall stiffness 3e4 N/m instead of 3e5", plant={"wall_stiffness": 3e4}),
    Fault("mass_estimate_50pct_high", "controller's mass estimate 0.9 kg, plant 0.6 kg", controller={"mass_est": 0.9}),
    Fault("payload_1kg", "unexpected 1 kg payload: moving mass 1.6 kg, controller assumes 0.6 kg",
          plant={"moving_mass": 1.6}),
)


def run_faults(fmus: dict, out: Path, duration: float = 4.0, step: float = 1e-3, progress=None,
               log=None) -> list:
    """Run every fault; write data, one figure each and ``faults.md``; return the summaries.
    ``progress(name, n, total)`` before each run."""
    out = Path(out)
    rows = []
    for n, f in enumerate(FAULTS, 1):
        if progress:
            progress(f.name, n, len(FAULTS))
        scenario = replace(CONTACT.with_settings(plant=f.plant, controller=f.controller), duration=duration)
        result, summary = run_scenario(scenario, fmus, out / "data", name=f"fault_{f.name}", step=step, log=log)
        row = {"fault": f.name, "description": f.description, **summary}
        if len(result.time) > 1:
            row.update(final_contact_force_N=float(result["f_contact"][-1]), x_end_m=float(result["x"][-1]))
            figures.scenario_figure(scenario, result, out / "figures" / f"fault_{f.name}", f"Fault: {f.description}")
        else:
            figures.remove_figures(out / "figures" / f"fault_{f.name}")
        rows.append(row)
    _write(rows, out, CONTACT.merged("plant"))
    return rows


def _monitor(r: dict) -> str:
    if not r["fault_code"]:
        return "none"
    return f"code {r['fault_code']} ({figures.FAULT_NAMES.get(r['fault_code'], '?')}) at {r['trip_time_s']:.3f} s"


def _write(rows: list, out: Path, plant: dict) -> None:
    p_atm, ps = plant["p_atm"], plant["p_supply"]
    md = ["# Faults: the Fig. 7 contact experiment with one fault each", "",
          f"Physical bounds: atmosphere {p_atm / 1e3:.1f} kPa, supply {ps / 1e3:.0f} kPa. "
          + codes_text(), "",
          "| fault | completed | pressures min..max (kPa) | peak / final contact force (N) | x at end (mm) | monitor |",
          "|---|---|---|---|---|---|"]
    for r in rows:
        if "x_end_m" in r:
            md.append(f"| {r['description']} | {'yes' if r['completed'] else 'no: ' + r['error'][:80]} | "
                      f"{r['min_chamber_pressure_Pa'] / 1e3:.1f} .. {r['max_chamber_pressure_Pa'] / 1e3:.1f} | "
                      f"{r['peak_contact_force_N']:.1f} / {r['final_contact_force_N']:.1f} | "
                      f"{r['x_end_m'] * 1e3:.2f} | {_monitor(r)} |")
        else:
            md.append(f"| {r['description']} | no: {r['error'][:80]} | | | | |")
    md += [""] + [f"![{r['fault']}](figures/fault_{r['fault']}.png)" for r in rows if "x_end_m" in r]
    (out / "faults.md").write_text("\n".join(md) + "\n", encoding="utf-8")
