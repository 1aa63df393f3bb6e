"""Plots of a sweep table: heat map over (m, k), and peak force along the paper's line."""
from __future__ import annotations

import math
from pathlib import Path

from ..paper.figures import _save, plt
from ..paper.scenarios import PAPER_PEAK_FORCE, PAPER_SETS


def heat_map(rows: list, path: Path, x="controller.m", y="controller.k", z="peak_contact_force_N") -> list:
    xs = sorted({r[x] for r in rows})
    ys = sorted({r[y] for r in rows})
    grid = [[math.nan] * len(xs) for _ in ys]
    for r in rows:
        grid[ys.index(r[y])][xs.index(r[x])] = r[z]
    fig, ax = plt.subplots(figsize=(6, 4.5))
    im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
    ax.set_xticks(range(len(xs)), [f"{v:g}" for v in xs])
    ax.set_yticks(range(len(ys)), [f"{v:g}" for v in ys])
    ax.set(xlabel=x, ylabel=y, title=f"{z} over ({x}, {y})")
    for j, row in enumerate(grid):
        for i, v in enumerate(row):
            ax.text(i, j, "fail" if math.isnan(v) else f"{v:.0f}", ha="center", va="center", color="w")
    fig.colorbar(im, ax=ax, label=z)
    return _save(fig, Path(path))


def paper_line(rows: list, path: Path) -> list:
    """Peak contact force against target inertia for b = 400 m, k = 1600 m (zeta 5, wn 40)."""
    pts = sorted((r["controller.m"], r["peak_contact_force_N"]) for r in rows)
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot([p[0] for p in pts], [p[1] for p in pts], "o-", label="this model")
    ax.plot([PAPER_SETS[f]["m"] for f in PAPER_SETS], [PAPER_PEAK_FORCE[f] for f in PAPER_SETS], "s",
            color="C3", label="paper (Figs. 6-8)")
    ax.set(xlabel="target inertia m (kg)", ylabel="peak contact force (N)",
           title="Peak contact force along zeta = 5, wn = 40 rad/s")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, Path(path))
