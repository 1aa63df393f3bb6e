"""Plots of a sweep table: heat map over two parameters, and peak force along the paper's line.
Axes name the quantity and its unit; failed and tripped cases are marked as such."""
from __future__ import annotations

import math
from pathlib import Path

from ..paper.figures import plt, save_figure, set_title
from ..paper.scenarios import PAPER_PEAK_FORCE, PAPER_SETS

NAMES = {"controller.m": "target inertia m", "controller.b": "target damping b", "controller.k": "target stiffness k",
         "controller.psum": "pressure sum Psum", "plant.moving_mass": "moving mass",
         "plant.p_supply": "supply pressure",
         "plant.wall_stiffness": "wall stiffness", "plant.wall_position": "wall position",
         "peak_contact_force_N": "peak contact force", "steady_contact_force_N": "steady contact force",
         "tracking_rms_m": "tracking error, RMS", "settling_time_s": "settling time",
         "max_chamber_pressure_Pa": "highest chamber pressure"}


def label(key: str) -> str:
    """Axis label in words with the unit: declared unit for FMU.NAME, the suffix for a metric."""
    if "." in key:
        fmu, name = key.split(".", 1)
        from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
        from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
        decls = {"plant": PLANT_VARIABLES, "controller": CONTROLLER_VARIABLES}.get(fmu)
        unit = decls[name].unit if decls is not None and name in decls.by_name else ""
        unit = {"N.s/m": "N s/m", "1": ""}.get(unit, unit)
        return f"{NAMES.get(key, f'{fmu} {name}')}" + (f" ({unit})" if unit else "")
    unit = key.rsplit("_", 1)[-1] if "_" in key else ""
    return NAMES.get(key, key.replace("_", " ")) + (f" ({unit})" if unit in ("N", "m", "s", "Pa") else "")


def _bad(r) -> str:
    if r.get("error"):
        return "failed"
    code = r.get("fault_code", 0)
    return "trip" if isinstance(code, float) and code > 0 else ""


MAX_PANELS = 12
"""Most panels a heat map draws (one per combination of the further swept parameters)."""


class TooManyPanels(ValueError):
    """The further swept parameters have more combinations than ``MAX_PANELS``."""


def _unit(key: str) -> str:
    text = label(key)
    return text[text.rindex("(") + 1:-1] if text.endswith(")") else ""


def _value_text(key: str, value) -> str:
    unit = _unit(key)
    return f"{NAMES.get(key, key)} = {value:g}" + (f" {unit}" if unit else "")


def facets(rows: list, x: str, y: str) -> list:
    """The swept parameters besides ``x`` and ``y`` that take more than one value: a heat map
    draws one panel per combination of theirs, so that no cell hides another case."""
    keys = [k for k in (rows[0] if rows else {}) if "." in k and not k.startswith("envelope.")
            and k not in (x, y) and len({r[k] for r in rows}) > 1]
    return keys


def heat_map(rows: list, path: Path, x="controller.m", y="controller.k", z="peak_contact_force_N") -> list:
    """``z`` over ``x`` and ``y``: one panel per combination of the values of the further swept
    parameters (``facets``), on one colour scale; TooManyPanels beyond ``MAX_PANELS``."""
    import itertools
    further = facets(rows, x, y)
    values = [sorted({r[k] for r in rows}) for k in further]
    combos = list(itertools.product(*values))
    if len(combos) > MAX_PANELS:
        raise TooManyPanels(f"{' x '.join(f'{len(v)} values of {k}' for k, v in zip(further, values))} "
                            f"would make {len(combos)} panels (at most {MAX_PANELS}); sweep fewer, or "
                            f"plot the table yourself")
    xs = sorted({r[x] for r in rows})
    ys = sorted({r[y] for r in rows})
    zs = [r[z] for r in rows if not math.isnan(r[z])]
    lo, hi = (min(zs), max(zs)) if zs else (0.0, 1.0)
    if hi == lo:                       # one value: the middle of the scale on every panel
        lo, hi = lo - 0.5 * max(abs(lo), 1.0), hi + 0.5 * max(abs(hi), 1.0)
    ncols = min(len(combos), 3)
    nrows = math.ceil(len(combos) / ncols)
    size = (6.5 if ncols == 1 else 4.6 * ncols, 4.8 if nrows == 1 else 3.9 * nrows)
    fig, axes = plt.subplots(nrows, ncols, figsize=size, squeeze=False)
    im = None
    for n, (ax, combo) in enumerate(zip(axes.flat, combos)):
        sel = [r for r in rows if all(r[k] == v for k, v in zip(further, combo))]
        im = _panel(ax, sel, xs, ys, x, y, z, lo, hi)
        if n % ncols:
            ax.set_ylabel("")
        if further:
            ax.set_title(", ".join(_value_text(k, v) for k, v in zip(further, combo)), fontsize=9)
    for ax in list(axes.flat)[len(combos):]:
        ax.set_visible(False)
    what = f"{label(z)} over {NAMES.get(x, x)} and {NAMES.get(y, y)}"
    if further:
        set_title(fig, what + f", one panel per {' and '.join(NAMES.get(k, k) for k in further)}", 100)
    else:
        set_title(axes[0, 0], what)
    fig.colorbar(im, ax=list(axes.flat), label=label(z))
    return save_figure(fig, Path(path))


def _panel(ax, rows, xs, ys, x, y, z, lo, hi):
    grid = [[math.nan] * len(xs) for _ in ys]
    marks = {}
    for r in rows:
        grid[ys.index(r[y])][xs.index(r[x])] = r[z]
        marks[(xs.index(r[x]), ys.index(r[y]))] = _bad(r)
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", vmin=lo, vmax=hi)
    ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
    ax.set(xlabel=label(x), ylabel=label(y))
    for j, row in enumerate(grid):
        for i, v in enumerate(row):
            bad = marks.get((i, j), "")
            shade = 0.0 if math.isnan(v) or hi == lo else (v - lo) / (hi - lo)
            light = math.isnan(v) or shade > 0.55                   # blank (NaN) and yellow cells
            color = "#101010" if light else "white"                 # dark text on light cells
            text = ("failed" if bad == "failed" else "no value") if math.isnan(v) else \
                f"{v:.3g}" + {"trip": " (trip)", "failed": " (failed)"}.get(bad, "")
            ax.text(i, j, text, ha="center", va="center", color=color, fontsize=8)
    return im


def paper_line(rows: list, path: Path) -> list:
    """Peak contact force against target inertia for b = 400 m, k = 1600 m (zeta 5, wn 40);
    a case whose controller tripped (or that failed) is marked, not drawn as a valid point."""
    good = sorted((r["controller.m"], r["peak_contact_force_N"]) for r in rows if not _bad(r))
    bad = sorted((r["controller.m"], r["peak_contact_force_N"]) for r in rows if _bad(r) == "trip")
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot([p[0] for p in good], [p[1] for p in good], "o-", label="this model")
    if bad:
        ax.plot([p[0] for p in bad], [p[1] for p in bad], "x", color="C3", ms=9,
                label="this model, controller tripped to its safe state")
    ax.plot([PAPER_SETS[f]["m"] for f in PAPER_SETS], [PAPER_PEAK_FORCE[f] for f in PAPER_SETS], "s",
            color="C2", label="paper (Figs. 6-8)")
    ax.set(xlabel="target inertia m (kg)", ylabel="peak contact force (N)")
    set_title(ax, "Peak contact force along damping ratio 5, natural frequency 40 rad/s")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, Path(path))
