"""Figures of the paper's experiments (PNG and SVG), from recorded results only."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ..cosim.master import Result  # noqa: E402


def _save(fig, path: Path) -> list:
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in (".png", ".svg"):
        fig.savefig(path.with_suffix(ext), dpi=120, bbox_inches="tight")
        out.append(path.with_suffix(ext))
    plt.close(fig)
    return out


def pressure_figure(result: Result, path: Path, title: str = "Fig. 4: pressure tracking at 10 Hz") -> list:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(result.time, result["pa_demand"] / 1e3, label="desired Pa")
    ax.plot(result.time, result["pa"] / 1e3, label="actual Pa")
    ax.set(xlabel="time (s)", ylabel="pressure, absolute (kPa)", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def position_figure(result: Result, path: Path, title: str) -> list:
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.plot(result.time, result["xd"] * 1e3, label="desired x")
    ax.plot(result.time, result["x"] * 1e3, label="actual x")
    ax.set(xlabel="time (s)", ylabel="position (mm)", title=title)
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)


def contact_figure(result: Result, path: Path, title: str, wall: float) -> list:
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True)
    ax1.plot(result.time, result["xd"] * 1e3, label="commanded x")
    ax1.plot(result.time, result["x"] * 1e3, label="actual x")
    ax1.axhline(wall * 1e3, color="k", lw=0.8, ls="--", label="wall")
    ax1.set(ylabel="position (mm)", title=title)
    ax1.legend(loc="lower right")
    ax2.plot(result.time, result["f_contact"], color="C3")
    ax2.set(xlabel="time (s)", ylabel="contact force (N)")
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    return _save(fig, path)


def contact_overlay(results: dict, path: Path, paper_peaks: dict) -> list:
    """The contact-force traces of several runs in one plot; dashed lines: the paper's peaks."""
    fig, ax = plt.subplots(figsize=(7, 3.5))
    for i, (label, res) in enumerate(results.items()):
        ax.plot(res.time, res["f_contact"], color=f"C{i}", label=label)
        if label in paper_peaks:
            ax.axhline(paper_peaks[label], color=f"C{i}", ls="--", lw=0.8)
    ax.set(xlabel="time (s)", ylabel="contact force (N)",
           title="Contact force of the three impedance sets (dashed: the paper's peaks)")
    ax.grid(True, alpha=0.3)
    ax.legend()
    return _save(fig, path)
