"""The stability envelope: which target impedances (m, k at a fixed damping ratio) the
actuator and controller render stably, at several stroke positions, in free motion and in
contact, under both master kinds (in the spirit of a Z-width plot).

Every case is one co-simulation on the Dask sweep (``sweep.py``), one of the paper's
scenarios moved to the case's position:

- free motion about a centre c (the Fig. 5 scenario): a 1.5 Hz sine about c, amplitude
  25 mm or what the stroke allows (5 mm from an end stop), after 0.2 s at rest, no wall;
- contact with a wall at w (the Figs. 6-8 scenario): hold w - 20 mm, ramp at 30 mm/s to
  w + 4.4 mm (the paper's depth), hold.

A case is stable when the run's verdict (``harness.paper.verdict``, the one every run's
summary carries) says so: it completes, the controller's monitor does not trip, the force
is not saturated at the end, and there is no sustained oscillation over the last
``WINDOW`` seconds: in free motion the tracking error stays within ``ERR_MAX``; in contact
the contact force, position, chamber pressures and valve commands are at rest and the
steady actuator force is within 0.5 N + 3 % of k dx (dx = the reference's end minus the
piston's steady position).  The figures are measured, never adjusted: an unstable case is
shown as one.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..paper.verdict import ERR_MAX, FORCE_ABS, FORCE_REL, P_PP, WINDOW, X_PP  # noqa: F401 - the thresholds, defined once

FREQUENCY, AMPLITUDE, END_MARGIN = 1.5, 0.025, 0.005
"""Free motion: sine frequency (Hz), largest amplitude (m), closest approach to an end stop (m)."""
APPROACH, SPEED, T_START, DEPTH = 0.020, 0.030, 0.2, 0.0044
"""Reference: start APPROACH before the target, ramp at SPEED from T_START; contact depth."""
COUPLINGS = ("gauss-seidel", "jacobi")
DURATION = 4.0
"""Simulated time of a case (s): contact comes at 0.87 s and the reference stops at 1.01 s;
the slowest default target (m = 4 kg, k = 400 N/m at zeta = 5: a pole at 1 rad/s) needs
the seconds after that to come back onto the wall it bounced off, before the verdict's
last ``WINDOW`` is judged."""
MEASURES = ("stable", "x_err_max_m", "x_pp_m", "p_pp_Pa", "force_error_N", "reason")
"""Columns the envelope adds to a sweep row."""


def position_settings(contact: bool, position: float, stroke: float) -> dict:
    """The scenario and reference settings that put a case at ``position``."""
    if contact:
        return {"master.scenario": "contact", "plant.wall_position": position,
                "reference.x_start": position - APPROACH, "reference.x_end": position + DEPTH,
                "reference.speed": SPEED, "reference.t_start": T_START}
    amplitude = max(0.0, min(AMPLITUDE, position - END_MARGIN, stroke - END_MARGIN - position))
    return {"master.scenario": "freespace", "reference.centre": position, "reference.amplitude": amplitude,
            "reference.frequency": FREQUENCY, "reference.t_start": T_START}


FRICTIONS = ((0.0, 0.0), (0.0, 1.0), (1.0, 1.0), (2.0, 2.0))
"""Default friction axis: (plant Coulomb friction, controller's compensation), each as a
multiple of the declared defaults: none, none while the compensation tells the default,
the default, twice the default (told the truth)."""
WALL_STIFFNESSES = (1e3, 1e5, 1e7)
"""Default wall stiffnesses (N/m): the ends and the middle of 1e3-1e7 (the linearisation,
``linearise.py``, takes the range two points a decade)."""
NOISES = (False, True)
"""Default noise axis: ideal sensors, and the plant's default noise and quantisation."""
FRICTION_SETTINGS = (("plant", "coulomb_friction_pos"), ("plant", "coulomb_friction_neg"),
                     ("controller", "fc_pos_est"), ("controller", "fc_neg_est"))


def friction_settings(plant_scale: float, estimate_scale: float) -> dict:
    """The plant's Coulomb friction and the controller's compensation as multiples of their
    declared defaults."""
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
    decl = {"plant": PLANT_VARIABLES, "controller": CONTROLLER_VARIABLES}
    return {f"{fmu}.{name}": (plant_scale if fmu == "plant" else estimate_scale) * decl[fmu][name].start
            for fmu, name in FRICTION_SETTINGS}


def parse_frictions(text: str) -> list:
    """``"0,0/1,1,2"`` -> [(0, 0), (0, 1), (1, 1), (2, 2)]: PLANT[/ESTIMATE] multiples of the
    defaults, the estimate the plant's where it is not given.  ValueError on a bad item."""
    out = []
    for item in (i.strip() for i in text.split(",")):
        plant, _, estimate = item.partition("/")
        values = (float(plant), float(estimate or plant))
        if not all(math.isfinite(v) and v >= 0.0 for v in values):
            raise ValueError(item)
        out.append(values)
    return out


def cases(masses, stiffnesses, zeta: float, centres, walls, couplings=COUPLINGS, stroke: float = 0.150,
          wall_stiffnesses=(None,), frictions=(None,), noises=(None,)) -> list:
    """Sweep cases (settings dicts) for every impedance, position, master kind, wall stiffness
    (contact only), friction and sensor noise; None on an axis leaves that setting to the
    sweep's base."""
    out = []
    for coupling in couplings:
        for contact, positions in ((False, centres), (True, walls)):
            for pos in positions:
                for wall_k in (wall_stiffnesses if contact else (None,)):
                    for friction in frictions:
                        for noise in noises:
                            extra = {}
                            if wall_k is not None:
                                extra.update({"envelope.wall_stiffness": wall_k, "plant.wall_stiffness": wall_k})
                            if friction is not None:
                                extra.update({"envelope.friction": friction[0],
                                              "envelope.friction_estimate": friction[1],
                                              **friction_settings(*friction)})
                            if noise is not None:
                                extra.update({"envelope.noise": float(noise), "plant.noise_on": bool(noise),
                                              "plant.quantization_on": bool(noise)})
                            for m in masses:
                                for k in stiffnesses:
                                    out.append({"master.coupling": coupling, "envelope.contact": float(contact),
                                                "envelope.position": pos, "controller.m": m, "controller.k": k,
                                                "controller.b": 2 * zeta * math.sqrt(k * m),
                                                **position_settings(contact, pos, stroke), **extra})
    return out


def measure(scenario, result, summary) -> dict:
    """The stability columns of one run, read from the verdict in its ``summary`` (module
    level: the sweep ships it to the workers).  ``stable`` 1.0 / 0.0 and ``reason`` are the
    verdict's; the measures it rests on are NaN where the run had none (no rest window)."""
    v = summary["verdict"]
    return {"stable": float(bool(summary["stable"])), "x_err_max_m": v["tracking_error_max_m"],
            "x_pp_m": v["position_pp_m"], "p_pp_Pa": v["pressure_pp_Pa"], "force_error_N": v["force_error_N"],
            "reason": summary["instability"]}


def run_envelope(fmus: dict, table: Path, *, masses, stiffnesses, zeta: float, centres, walls,
                 couplings=COUPLINGS, duration: float = DURATION, step: float = 1e-3, base=None,
                 workers=None, scheduler=None, progress=None, wall_stiffnesses=(None,), frictions=(None,),
                 noises=(None,), fmus_kind: str = "python") -> dict:
    """Run the envelope's cases on the Dask sweep into ``table``; returns the sweep's counts.
    ``fmus_kind``: which of the project's FMUs ``fmus`` are (``sweep.sweep``)."""
    from .sweep import sweep
    from ..paper.scenarios import CONTACT, split_settings
    stroke = CONTACT.with_settings(*split_settings(base or {})).merged("plant")["stroke"]
    todo = cases(masses, stiffnesses, zeta, centres, walls, couplings, stroke, wall_stiffnesses, frictions, noises)
    return sweep("contact", todo, table, fmus,
                 scheduler=scheduler, workers=workers, step=step, duration=duration, progress=progress,
                 base=base, extra=measure, columns=MEASURES, fmus_kind=fmus_kind)


def _cells(rows: list, coupling: str, contact: bool):
    sel = [r for r in rows if r["master.coupling"] == coupling and bool(r["envelope.contact"]) == contact]
    ms = sorted({r["controller.m"] for r in sel})
    ks = sorted({r["controller.k"] for r in sel})
    cells = {}
    for r in sel:
        key = (r["controller.m"], r["controller.k"])
        ok, n = cells.get(key, (0, 0))
        cells[key] = (ok + (r["stable"] == 1.0), n + 1)
    return ms, ks, cells


def damping_ratio(rows: list) -> float:
    """The damping ratio b / (2 sqrt(k m)) of the table's cases (NaN if none)."""
    r = next(iter(rows), None)
    return math.nan if r is None else r["controller.b"] / (2 * math.sqrt(r["controller.k"] * r["controller.m"]))


def report_summary(table: Path):
    """The envelope table at ``table`` as the report of ``python -m harness all`` shows it (a
    ``report.EnvelopeSummary``; its figure ``<table stem>.png`` beside the table, if drawn),
    or None where there is no table."""
    from ..paper.report import EnvelopeSummary
    from .sweep import read_table
    if table is None or not Path(table).is_file():
        return None
    rows = read_table(Path(table))
    head, out = summary_rows(rows)
    fig = Path(table).with_suffix(".png")
    return EnvelopeSummary(head, out, damping_ratio(rows), fig if fig.is_file() else None)


def summary_rows(rows: list) -> tuple:
    """(head, rows) of the envelope's table: per master kind and condition, the stable cases
    and the impedances stable at every position."""
    head = ["master", "condition", "positions (mm)", "stable cases",
            "stiffest k (N/m) stable at every position, per m (kg)", "first failure"]
    out = []
    for coupling in COUPLINGS:
        for contact in (False, True):
            sel = [r for r in rows if r["master.coupling"] == coupling and bool(r["envelope.contact"]) == contact]
            if not sel:
                continue
            ms, ks, cells = _cells(rows, coupling, contact)
            everywhere = []
            for m in ms:
                good = [k for k in ks if cells.get((m, k), (0, 1))[0] == cells.get((m, k), (0, 1))[1]]
                everywhere.append(f"{m:g}: {max(good):g}" if good else f"{m:g}: none")
            bad = next((r for r in sorted(sel, key=lambda r: (r["controller.m"], r["controller.k"]))
                        if r["stable"] != 1.0), None)
            first = ("none" if bad is None else
                     f"m = {bad['controller.m']:g} kg, k = {bad['controller.k']:g} N/m at "
                     f"{bad['envelope.position'] * 1e3:.0f} mm: {bad['reason'] or bad['error'][:80]}")
            out.append([coupling, "contact" if contact else "free motion",
                        ", ".join(f"{p * 1e3:.0f}" for p in sorted({r["envelope.position"] for r in sel})),
                        f"{sum(r['stable'] == 1.0 for r in sel)} of {len(sel)}",
                        "; ".join(everywhere), first])
    return head, out


AXES = (("envelope.wall_stiffness", "wall stiffness (N/m)", lambda r: f"{r['envelope.wall_stiffness']:g}"),
        ("envelope.friction", "Coulomb friction (x default): plant / compensation",
         lambda r: f"{r['envelope.friction']:g} / {r['envelope.friction_estimate']:g}"),
        ("envelope.noise", "sensor noise and quantisation", lambda r: "on" if r["envelope.noise"] else "off"))
"""The envelope's further axes: column, heading, and the label of a row's value."""


def _finite(values) -> list:
    return [v for v in values if isinstance(v, float) and math.isfinite(v)]


def axis_rows(rows: list) -> tuple:
    """(head, rows): for each further axis the table has, per value, the stable cases, the
    largest valve activity above 50 Hz (V RMS) and time at a valve limit, the largest steady
    contact-force error off the target's (the friction deadband: ``target_contact_force_N``,
    the target spring and the wall in series), and the first failure."""
    head = ["axis", "value", "stable cases", "valve HF RMS max (V)", "at a limit max (%)",
            "|steady contact force - target| max (N)", "first failure"]
    out = []
    for column, heading, label in AXES:
        sel = [r for r in rows if isinstance(r.get(column), float) and math.isfinite(r[column])]
        for value in sorted({label(r) for r in sel}, key=lambda v: [float(x) if x[0].isdigit() else x
                                                                      for x in v.replace("/", " ").split()]):
            group = [r for r in sel if label(r) == value]
            bad = next((r for r in group if r["stable"] != 1.0), None)
            hf = _finite(r.get("valve_hf_rms_V") for r in group)
            lim = _finite(r.get("valve_at_limit_fraction") for r in group)
            dev = _finite(r.get("steady_force_error_N") for r in group)
            out.append([heading, value, f"{sum(r['stable'] == 1.0 for r in group)} of {len(group)}",
                        f"{max(hf):.3f}" if hf else "none", f"{100 * max(lim):.2f}" if lim else "none",
                        f"{max(abs(d) for d in dev):.2f}" if dev else "none",
                        "none" if bad is None else
                        f"m = {bad['controller.m']:g}, k = {bad['controller.k']:g}, {bad['master.coupling']}, "
                        f"{'contact' if bad['envelope.contact'] else 'free'} at "
                        f"{bad['envelope.position'] * 1e3:.0f} mm: "
                        f"{(bad['reason'] or bad['error'])[:80]}"])
    return head, out


def plot(rows: list, path: Path, zeta: float, paper_sets: dict) -> list:
    """One panel per master kind and condition: m (x) against k (y), each cell the share of
    the positions at which the impedance is stable; the paper's three sets marked."""
    from matplotlib.colors import LinearSegmentedColormap

    from ..paper.figures import plt, save_figure, set_title
    couplings = [c for c in COUPLINGS if any(r["master.coupling"] == c for r in rows)]
    fig, axes = plt.subplots(len(couplings), 2, figsize=(9, 3.9 * len(couplings) + 0.8), squeeze=False)
    cmap = LinearSegmentedColormap.from_list("stable", ["#e8a0a0", "#f4f4c0", "#a8d8a0"])
    for ax, (coupling, contact) in zip(axes.flat, [(c, x) for c in couplings for x in (False, True)]):
        if not any(r["master.coupling"] == coupling and bool(r["envelope.contact"]) == contact for r in rows):
            ax.set_axis_off()
            continue
        ms, ks, cells = _cells(rows, coupling, contact)
        grid = np.full((len(ks), len(ms)), np.nan)
        for (m, k), (ok, n) in cells.items():
            grid[ks.index(k), ms.index(m)] = ok / n
        ax.imshow(grid, origin="lower", cmap=cmap, vmin=0, vmax=1, aspect="auto")
        for (m, k), (ok, n) in cells.items():
            ax.text(ms.index(m), ks.index(k), f"{ok}/{n}", ha="center", va="center", fontsize=8, color="#202020")
        for name, imp in paper_sets.items():
            if imp["m"] in ms and imp["k"] in ks:
                ax.plot(ms.index(imp["m"]), ks.index(imp["k"]), marker="o", ms=18, mfc="none", mec="k", mew=1.5)
        ax.set_xticks(range(len(ms)), [f"{m:g}" for m in ms])
        ax.set_yticks(range(len(ks)), [f"{k:g}" for k in ks])
        ax.set(xlabel="target inertia m (kg)", ylabel="target stiffness k (N/m)")
        ax.set_title(f"{'contact' if contact else 'free motion'}, {coupling} master", fontsize=9)
    set_title(fig, f"Stability envelope at damping ratio {zeta:g}: stable positions / positions tried for each "
                "impedance (green: all, red: none); circles: the paper's Figs. 6-8 sets", 95)
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    return save_figure(fig, Path(path))
