"""Figures of the paper's experiments (PNG and SVG), from recorded results only.

Titles are in words with units and wrapped, never cut; a contact figure has a second
column zooming on the contact transient; a monitor trip is marked where it happened."""
from __future__ import annotations

import math
import textwrap
from pathlib import Path

import numpy as np

from ..cosim.master import Result

from .safe_state import FAULT_NAMES, SAFE_STATE


def _pyplot():
    """matplotlib's pyplot on the Agg backend, imported at the first figure drawn (a run
    without figures never waits for it)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def __getattr__(name: str):
    if name == "plt":                  # ``from harness.paper.figures import plt``
        return _pyplot()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def save_figure(fig, path: Path) -> list:
    """Write ``fig`` as ``path`` + .png and .svg (``figure_paths``), then close it; returns the files."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = figure_paths(path)
    for file in out:
        fig.savefig(file, dpi=120, bbox_inches="tight")
    _pyplot().close(fig)
    return out


def figure_paths(path: Path) -> list:
    """``path`` + .png and .svg (appended: a name such as ``x0.8`` keeps its dot)."""
    path = Path(path)
    return [path.parent / (path.name + ext) for ext in (".png", ".svg")]


def remove_figures(path: Path) -> None:
    """Remove a figure's files (a failed run must not leave the previous run's figures)."""
    for p in figure_paths(path):
        p.unlink(missing_ok=True)


def set_title(fig_or_ax, text: str, width: int = 70) -> None:
    """A figure's title (its suptitle) or an axes' title: ``text`` wrapped at ``width`` characters."""
    wrapped = "\n".join(textwrap.wrap(text, width))
    (fig_or_ax.suptitle if hasattr(fig_or_ax, "suptitle") else fig_or_ax.set_title)(wrapped, fontsize=10)


def trip(result: Result):
    """(time, code) of the controller monitor's first trip, or None."""
    if "fault" not in result.columns:
        return None
    idx = np.nonzero(result["fault"] > 0)[0]
    return (float(result.time[idx[0]]), int(result["fault"][idx[0]])) if len(idx) else None


def _mark_trip(axes, result: Result, label: bool = True) -> None:
    hit = trip(result)
    if hit is None:
        return
    t, code = hit
    for i, ax in enumerate(axes):
        ax.axvline(t, color="C3", lw=1.2, ls=":",
                   label=(f"safe state at {t:.3f} s ({FAULT_NAMES.get(code, f'code {code}')}): {SAFE_STATE}"
                          if label and i == 0 else None))


def pressure_figure(result: Result, path: Path, title: str = "Pressure tracking at 10 Hz") -> list:
    fig, ax = _pyplot().subplots(figsize=(7, 3.5))
    ax.plot(result.time, result["pa_demand"] / 1e3, label="chamber a, demanded")
    ax.plot(result.time, result["pa"] / 1e3, label="chamber a, actual")
    if "pb" in result.columns:
        ax.plot(result.time, result["pb"] / 1e3, color="C2", lw=0.8, label="chamber b, actual")
    ax.set(xlabel="time (s)", ylabel="pressure, absolute (kPa)")
    set_title(ax, title)
    _mark_trip([ax], result)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def position_figure(result: Result, path: Path, title: str) -> list:
    fig, (ax, ax2) = _pyplot().subplots(2, 1, figsize=(7, 4.8), sharex=True, gridspec_kw={"height_ratios": [3, 1.3]})
    ax.plot(result.time, result["xd"] * 1e3, label="desired position")
    ax.plot(result.time, result["x"] * 1e3, label="actual position")
    ax.set(ylabel="position (mm)")
    ax2.plot(result.time, (result["x"] - result["xd"]) * 1e3, color="C2")
    ax2.set(xlabel="time (s)", ylabel="error (mm)")
    set_title(fig, title)
    _mark_trip([ax, ax2], result)
    for a in (ax, ax2):
        a.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)


def contact_window(result: Result, before: float = 0.05, after: float = 0.25):
    """(t0, t1) from just before the first wall contact to ``after`` past the peak contact
    force (the peak the summary reports is always in the zoom), or None without contact."""
    if "f_contact" not in result.columns:
        return None
    f = np.asarray(result["f_contact"])
    idx = np.nonzero(f > 0)[0]
    if not len(idx):
        return None
    tc = float(result.time[idx[0]])
    t_peak = float(result.time[int(np.argmax(f))])
    return max(tc - before, float(result.time[0])), min(max(tc, t_peak) + after, float(result.time[-1]))


def contact_figure(result: Result, path: Path, title: str, wall: float) -> list:
    """Position and contact force over the whole run (left) and zoomed on the contact
    transient (right)."""
    zoom = contact_window(result)
    ncols = 2 if zoom else 1
    fig, axes = _pyplot().subplots(2, ncols, figsize=(10 if zoom else 7, 5.5), sharex="col", squeeze=False,
                             gridspec_kw={"width_ratios": [2, 1] if zoom else [1]})
    for col in range(ncols):
        ax1, ax2 = axes[0][col], axes[1][col]
        ax1.plot(result.time, result["xd"] * 1e3, label="commanded position")
        ax1.plot(result.time, result["x"] * 1e3, label="actual position")
        ax1.axhline(wall * 1e3, color="k", lw=0.8, ls="--", label=f"wall ({wall * 1e3:.1f} mm)")
        ax2.plot(result.time, result["f_contact"], color="C3", label="contact force")
        if "f_act" in result.columns:
            ax2.plot(result.time, result["f_act"], color="C4", lw=0.8, label="actuator force")
        ax2.set(xlabel="time (s)")
        _mark_trip([ax1, ax2], result, label=col == 0)
        for ax in (ax1, ax2):
            ax.grid(True, alpha=0.3)
        if col == 1:
            t0, t1 = zoom
            sel = (result.time >= t0) & (result.time <= t1)
            ax1.set_xlim(t0, t1)
            ys = np.concatenate([result["x"][sel], result["xd"][sel], [wall]]) * 1e3
            ax1.set_ylim(ys.min() - 1, ys.max() + 1)
            ax1.set_title("contact transient", fontsize=9)
    axes[0][0].set(ylabel="position (mm)")
    axes[1][0].set(ylabel="force (N)")
    axes[0][0].legend(loc="lower right", fontsize=8)
    axes[1][0].legend(loc="upper left", fontsize=8)
    set_title(fig, title, 90 if zoom else 70)
    return save_figure(fig, path)


def scenario_figure(scenario, result: Result, path: Path, title: str = "") -> list:
    """The figure a scenario names (``Scenario.figure``), titled from its settings."""
    title = title or scenario.figure_title()
    if scenario.figure == "pressure":
        return pressure_figure(result, path, title)
    if scenario.figure == "contact":
        wall = scenario.wall_position()
        return contact_figure(result, path, title, wall if wall is not None else math.nan)
    return position_figure(result, path, title)


def contact_overlay(results: dict, path: Path, paper_peaks: dict, labels: dict | None = None) -> list:
    """The contact-force traces of several runs, whole run and zoomed on the contact;
    dashed lines: the paper's peaks."""
    labels = labels or {}
    zooms = [z for z in (contact_window(r) for r in results.values()) if z]
    fig, axes = _pyplot().subplots(1, 2 if zooms else 1, figsize=(10 if zooms else 7, 3.8), squeeze=False,
                             gridspec_kw={"width_ratios": [2, 1] if zooms else [1]})
    for ax in axes[0]:
        for i, (key, res) in enumerate(results.items()):
            ax.plot(res.time, res["f_contact"], color=f"C{i}", label=labels.get(key, key))
            if key in paper_peaks:
                ax.axhline(paper_peaks[key], color=f"C{i}", ls="--", lw=0.8)
        ax.set(xlabel="time (s)")
        ax.grid(True, alpha=0.3)
    axes[0][0].set(ylabel="contact force (N)")
    axes[0][0].legend(fontsize=8)
    if zooms:
        axes[0][1].set_xlim(min(z[0] for z in zooms), max(z[1] for z in zooms))
        axes[0][1].set_title("contact transient", fontsize=9)
    set_title(fig, "Contact force of the paper's three impedance sets (dashed: the paper's peaks)", 90)
    return save_figure(fig, path)
