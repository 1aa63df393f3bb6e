"""Each FMU's documentation: documentation/index.html (its ports, parameters with units and
ranges, and the timing contract, all from the variable declarations) and its icon,
model.png at the FMU's root."""
from __future__ import annotations

from pathlib import Path

from .sources import FMUS, declarations, model_info

TIMING_CONTRACT = (
    "Co-simulation (FMI 2.0). Inputs are held over each communication step [t, t+h). After "
    "fmi2DoStep(t, h) the outputs are those at t+h; an output listed under 'depends directly on' "
    "changes with those inputs at the same instant, so a master reads it after setting them; every "
    "other output is final once fmi2DoStep returns.")


def write_documentation(script: Path, folder: Path) -> None:
    """documentation/index.html of an FMU: titled with the model name; its ports and parameters
    with units and ranges, and the timing contract, all from the variable declarations."""
    import html

    role = next(r for r, s in FMUS.items() if s == script)
    decls = list(declarations()[role])
    name, description = model_info(script)
    folder.mkdir(parents=True, exist_ok=True)
    esc = html.escape

    def table(rows, head):
        cells = "".join(f"<th>{esc(h)}</th>" for h in head)
        body = "".join("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in r) + "</tr>" for r in rows)
        return f"<table border='1' cellspacing='0' cellpadding='3'><tr>{cells}</tr>{body}</table>"

    def rng(v):
        lo = "(" if v.strict_min else "["
        hi = ")" if v.strict_max else "]"
        return "" if v.min is None and v.max is None else f"{lo}{v.min:g}, {v.max:g}{hi}" \
            if v.min is not None and v.max is not None else ""

    ports = [(v.name, v.causality, v.unit, "" if v.start is None else v.start, ", ".join(v.depends_on) or "-",
              v.description)
             for v in decls if v.causality in ("input", "output")]
    params = [(v.name, v.unit, v.start, rng(v), v.description) for v in decls if v.causality == "parameter"]
    timing = [(v.name, v.start, v.description) for v in decls if v.group == "timing"]
    page = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(name)}</title></head><body>",
            f"<h1>{esc(name)}</h1><p>{esc(description)}</p>",
            "<h2>Ports</h2>", table(ports, ["name", "causality", "unit", "start", "depends directly on",
                                            "description"]),
            "<h2>Timing contract</h2>", f"<p>{esc(TIMING_CONTRACT)}</p>"]
    if timing:
        page.append(table(timing, ["parameter", "default", "meaning"]))
    page += ["<h2>Parameters</h2>", table(params, ["name", "unit", "default", "range", "description"]),
             "<h2>Conventions</h2><p>Positive x extends the rod; positive force pushes toward +x; valve "
             "command 0..10 V, 5 V closed, above 5 V supply to the chamber. Pressures absolute, SI units.</p>",
             "<h2>What the FMU needs</h2><p>The model is the Python package in <code>resources/</code>; the "
             "linux64 binary runs it in a CPython 3 interpreter that it loads into the host's process "
             "(only the standard library is used). No other tool is coupled, hence "
             "needsExecutionTool=\"false\".</p>",
             "</body></html>"]
    (folder / "index.html").write_text("\n".join(page), encoding="utf-8")


def icon(role: str) -> bytes:
    """model.png of an FMU: a small drawing of what it is (cylinder, controller, trajectory)."""
    import io

    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyBboxPatch, Rectangle

    fig = Figure(figsize=(1.28, 1.28), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    if role == "plant":                      # barrel, piston, rod, two ports
        ax.add_patch(Rectangle((0.08, 0.35), 0.6, 0.3, fill=False, lw=2))
        ax.add_patch(Rectangle((0.36, 0.36), 0.06, 0.28, color="0.3"))
        ax.add_patch(Rectangle((0.42, 0.47), 0.5, 0.06, color="0.3"))
        for x in (0.16, 0.6):
            ax.plot([x, x], [0.65, 0.8], color="tab:blue", lw=2)
        ax.text(0.38, 0.12, "plant", ha="center", fontsize=9)
    elif role == "controller":               # a block with the impedance law inside
        ax.add_patch(FancyBboxPatch((0.12, 0.28), 0.76, 0.44, boxstyle="round,pad=0.02", fill=False, lw=2))
        ax.text(0.5, 0.5, "m b k", ha="center", va="center", fontsize=12)
        ax.annotate("", (0.12, 0.5), (0.0, 0.5), arrowprops=dict(arrowstyle="->", lw=1.5))
        ax.annotate("", (1.0, 0.5), (0.88, 0.5), arrowprops=dict(arrowstyle="->", lw=1.5))
        ax.text(0.5, 0.12, "controller", ha="center", fontsize=9)
    else:                                    # ramp and hold
        ax.plot([0.08, 0.3, 0.7, 0.92], [0.3, 0.3, 0.75, 0.75], color="tab:red", lw=2.5)
        ax.plot([0.08, 0.92], [0.2, 0.2], color="0.4", lw=1)
        ax.text(0.5, 0.05, "reference", ha="center", fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def add_icon(fmu: Path, role: str) -> None:
    """Put ``model.png`` at the FMU's root (FMI 2.0: the FMU's icon), replacing one there."""
    import zipfile
    fmu = Path(fmu)
    tmp = fmu.with_suffix(".icon.tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename != "model.png":
                dst.writestr(info, src.read(info.filename))
        dst.writestr("model.png", icon(role))
    tmp.replace(fmu)
