"""Physical faults, each a scenario: the contact experiment of Fig. 7 with one
fault injected, run through both FMUs, summarised in a short report."""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import figures
from .experiment import run_scenario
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
    Fault("position_spike", "position reading jumps by +100 mm for one step at 1.0 s", plant={"fault_x_spike_time": 1.0}),
    Fault("valve_a_stuck", "spool of valve a sticks at 1.0 s", plant={"fault_valve_a_stuck_time": 1.0}),
    Fault("wall_10x_stiffer", "wall stiffness 3e6 N/m instead of 3e5", plant={"wall_stiffness": 3e6}),
    Fault("wall_10x_softer", "wall stiffness 3e4 N/m instead of 3e5", plant={"wall_stiffness": 3e4}),
    Fault("mass_estimate_50pct_high", "controller's mass estimate 0.9 kg, plant 0.6 kg", controller={"mass_est": 0.9}),
    Fault("payload_1kg", "unexpected 1 kg payload: moving mass 1.6 kg, controller assumes 0.6 kg",
          plant={"moving_mass": 1.6}),
)


def run_faults(fmus: dict, out: Path, duration: float = 4.0) -> list:
    """Run every fault; write data, one figure each and ``faults.md``; return the summaries."""
    out = Path(out)
    rows = []
    p_atm = CONTACT.plant_parameters().get("p_atm", 101325.0)
    for f in FAULTS:
        result, summary = run_scenario(CONTACT, fmus, out / "data", name=f"fault_{f.name}", duration=duration,
                                       plant=f.plant, controller=f.controller)
        row = {"fault": f.name, "description": f.description, "completed": result.error is None,
               "error": result.error or ""}
        if len(result.time):
            p = np.concatenate([result["pa"], result["pb"]])
            trip = np.nonzero(result["fault"] > 0)[0]
            row.update({
                "p_min_kPa": float(p.min()) / 1e3, "p_max_kPa": float(p.max()) / 1e3,
                "peak_contact_force_N": float(result["f_contact"].max()),
                "final_contact_force_N": float(result["f_contact"][-1]),
                "x_end_mm": float(result["x"][-1]) * 1e3,
                "monitor": "none" if not len(trip) else
                           f"code {int(result['fault'][trip[0]])} at {result.time[trip[0]]:.3f} s"})
            figures.contact_figure(result, out / "figures" / f"fault_{f.name}", f"fault: {f.description}",
                                   CONTACT.plant["wall_position"])
        rows.append(row)
    _write(rows, out, p_atm)
    return rows


def _write(rows: list, out: Path, p_atm: float) -> None:
    ps = CONTACT.plant_parameters().get("p_supply", 620e3)
    md = ["# Faults: the Fig. 7 contact experiment with one fault each", "",
          f"Physical bounds: atmosphere {p_atm / 1e3:.1f} kPa, supply {ps / 1e3:.0f} kPa. "
          "Monitor codes: 1 not finite, 2 out of range, 3 frozen position, 4 pressure tracking lost "
          "(both valves then closed).", "",
          "| fault | completed | pressures min..max (kPa) | peak / final contact force (N) | x at end (mm) | monitor |",
          "|---|---|---|---|---|---|"]
    for r in rows:
        if "p_min_kPa" in r:
            md.append(f"| {r['description']} | {'yes' if r['completed'] else 'no: ' + r['error'][:80]} | "
                      f"{r['p_min_kPa']:.1f} .. {r['p_max_kPa']:.1f} | {r['peak_contact_force_N']:.1f} / "
                      f"{r['final_contact_force_N']:.1f} | {r['x_end_mm']:.2f} | {r['monitor']} |")
        else:
            md.append(f"| {r['description']} | no: {r['error'][:80]} | | | | |")
    md += [""] + [f"![{r['fault']}](figures/fault_{r['fault']}.png)" for r in rows if "p_min_kPa" in r]
    (out / "faults.md").write_text("\n".join(md) + "\n", encoding="utf-8")
