"""The report: Markdown and HTML (figures embedded), numbers read from the runs only."""
from __future__ import annotations

import base64
import html
import re
from pathlib import Path
from typing import NamedTuple, Optional, Union

from .safe_state import SAFE_STATE
from .scenarios import PAPER_PEAK_FORCE, PAPER_SETS


def _f(x, fmt="{:.2f}"):
    """A figure, or "none" where the run had none (null: not settled, or unstable)."""
    return "none" if x is None or x != x else fmt.format(x)


def _verdict(summary: dict) -> str:
    """The run's stability verdict in a few words."""
    return "stable" if summary.get("stable", True) else "unstable: " + summary.get("instability", "")[:120]


def _row(cells):
    return "| " + " | ".join(str(c) for c in cells) + " |"


def _table(head, rows):
    return "\n".join([_row(head), _row(["---"] * len(head))] + [_row(r) for r in rows])


def _band(run):
    """Actuator-force band in which static friction lets the steady contact force settle."""
    from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
    p = {**PLANT_VARIABLES.defaults("parameter"), **run["result"].settings["parameters"]["plant"]}
    c = run["result"].settings["parameters"]["controller"]
    xd_end = run["scenario"].reference(float(run["result"].time[-1]))[0]
    fd = c["k"] * (xd_end - float(run["result"]["x"][-1]))
    r = p["breakaway_ratio"]
    return fd, fd - r * p["coulomb_friction_pos"], fd + r * p["coulomb_friction_neg"]


def contents(md: list) -> list:
    """A list of the report's sections, with links (inserted after the introduction)."""
    heads = [line[3:] for line in md if line.startswith("## ")]
    return ["## Contents", ""] + [f"- [{h}](#{_anchor(h)})" for h in heads] + [""]


def _anchor(head: str) -> str:
    return re.sub(r"[^a-z0-9 -]", "", head.lower()).strip().replace(" ", "-")


class EnvelopeSummary(NamedTuple):
    """What the report shows of a stability envelope (``python -m harness envelope``), as the
    envelope study summarises its table (``harness.studies.envelope.report_summary``): the
    report formats it and knows nothing of how it was measured."""

    head: list
    """The summary table's column heads."""
    rows: list
    """Its rows: per master kind and condition, the stable cases and impedances."""
    damping_ratio: float
    """The damping ratio of the table's cases."""
    figure: Union[Path, str, None] = None
    """The envelope's figure: in ``write_report`` its file (copied into figures/), in
    ``envelope_section`` the path the report links; None or "": no figure."""


def envelope_section(envelope: Optional[EnvelopeSummary]) -> list:
    """The envelope's figure and table (from ``python -m harness envelope``), if given."""
    if not envelope:
        return ["## Stability envelope", "",
                "Not measured in this run: `python -m harness envelope` measures it and writes "
                "`envelope/envelope.csv`; `all` then includes it.", ""]
    head, table, zeta, figure = envelope
    md = ["## Stability envelope", "",
          "Which target impedances this actuator and controller render stably (no monitor trip, no sustained "
          "oscillation, in contact a steady actuator force within 0.5 N + 3 % of k dx), measured per case "
          "by `python -m harness envelope` under both master kinds, at damping ratio "
          f"{zeta:.3g}. Free motion: a 1.5 Hz sine about each position; contact: a ramp onto a "
          "wall at each position.", "",
          _table(head, table), ""]
    if figure:
        md += [f"![envelope]({figure})", ""]
    return md


def build_markdown(runs: dict, step: float, envelope=None) -> str:
    s = {k: v["summary"] for k, v in runs.items()}
    md = ["# Zhu & Barth (ICRA 2005) reproduced with co-simulated FMUs", "",
          f"Every number below was measured in this run: both FMUs on the fmpy master, "
          f"communication step {step * 1e3:g} ms, default parameters unless stated. "
          "Data: `data/*.csv` (first column `time`) and `data/*.json` (settings).", ""]

    # targets
    fs, p4 = s["freespace"], s["pressure"]
    fs_err = max(s["freespace_estimates_x0.8"]["tracking_rms_m"], s["freespace_estimates_x1.2"]["tracking_rms_m"])
    peaks = [s[f"contact_{f}"]["peak_contact_force_N"] for f in PAPER_SETS]
    steady_dev = [abs(s[f"contact_{f}"]["steady_contact_force_N"] / s[f"contact_{f}"]["k_times_dx_N"] - 1)
                  for f in PAPER_SETS]
    md += ["## Targets", "", _table(["target", "measured", "met"], [
        ["free-space RMS error <= 1 mm, matched model", f"{fs['tracking_rms_m'] * 1e3:.2f} mm",
         "yes" if fs["tracking_rms_m"] <= 1e-3 else "no"],
        ["free-space RMS error <= 2 mm, M~, B~, Fc~ off by 20 %", f"{fs_err * 1e3:.2f} mm (worse of x0.8, x1.2)",
         "yes" if fs_err <= 2e-3 else "no"],
        ["pressure RMS error <= 5 kPa at 10 Hz", f"{p4['pressure_rms_error_Pa'] / 1e3:.2f} kPa",
         "yes" if p4["pressure_rms_error_Pa"] <= 5e3 else "no"],
        ["pressure phase lag <= 10 deg at 10 Hz", f"{p4['phase_lag_deg']:.1f} deg",
         "yes" if p4["phase_lag_deg"] <= 10 else "no"],
        ["peak contact force grows with target inertia", " < ".join(f"{p:.1f} N" for p in peaks),
         "yes" if peaks == sorted(peaks) and len(set(peaks)) == 3 else "no"],
        ["steady contact force within 10 % of k dx", ", ".join(f"{100 * d:.0f} %" for d in steady_dev),
         "yes" if max(steady_dev) <= 0.10 else "no (static friction, see below)"],
    ]), ""]

    # Fig. 4
    md += ["## Fig. 4: pressure tracking", "",
           runs["pressure"]["scenario"].description, "",
           _table(["quantity", "value"], [
               [f"RMS error of Pa (after {p4['tracking_window_s'][0]:g} s)",
                f"{p4['pressure_rms_error_Pa'] / 1e3:.2f} kPa"],
               ["amplitude ratio at 10 Hz (least-squares fit)", f"{p4['amplitude_ratio']:.3f}"],
               ["phase lag at 10 Hz", f"{p4['phase_lag_deg']:.1f} deg"],
               ["RMS error of Pb (held at 200 kPa)", f"{p4['pb_rms_error_Pa'] / 1e3:.2f} kPa"]]),
           "", "![Fig. 4](figures/fig4_pressure.png)", ""]

    # Fig. 5
    md += ["## Fig. 5: free-space tracking", "", runs["freespace"]["scenario"].description, "",
           _table(["controller estimates M~, B~, Fc~", "RMS error", "max error"], [
               [label, f"{s[k]['tracking_rms_m'] * 1e3:.2f} mm", f"{s[k]['tracking_max_m'] * 1e3:.2f} mm"]
               for label, k in (("matched", "freespace"), ("x0.8", "freespace_estimates_x0.8"),
                                ("x1.2", "freespace_estimates_x1.2"))]),
           "", "![Fig. 5](figures/fig5_freespace.png)", ""]

    # Figs. 6-8
    rows = []
    for fig, imp in PAPER_SETS.items():
        r = runs[f"contact_{fig}"]
        fd, lo, hi = _band(r)
        peaks = [r["summary"]["peak_contact_force_N"]] + [
            v["summary"]["peak_contact_force_N"] for k, v in runs.items() if k.startswith(f"contact_{fig}_rtol")]
        rows.append([fig.replace("fig", "Fig. "), f"{imp['m']:g} / {imp['b']:g} / {imp['k']:g}",
                     f"{PAPER_PEAK_FORCE[fig]:g} N", f"{r['summary']['peak_contact_force_N']:.1f} N",
                     f"{min(peaks):.1f} .. {max(peaks):.1f} N",
                     _f(r['summary']['steady_contact_force_N'], "{:.1f} N"), f"{r['summary']['k_times_dx_N']:.2f} N",
                     f"{fd:.2f} N", f"{lo:.1f} .. {hi:.1f} N",
                     f"{r['summary']['tracking_rms_m'] * 1e3:.2f} mm", _verdict(r["summary"])])
    md += ["## Figs. 6-8: free motion to contact", "", runs["contact_fig7"]["scenario"].description, "",
           _table(["set", "m / b / k", "paper peak", "our peak", "our peak, plant rtol 1e-6 .. 1e-8",
                   "our steady", "k dx (ramp end - wall)", "k (ramp end - x_end)", "static-friction band",
                   "tracking RMS before contact", "verdict"], rows), "",
           "The plant's tolerance changes the trajectory only within the step-size test's error, yet a "
           "peak can move by newtons: where the piston bounces on the wall under stick-slip friction, "
           "the height of the peak depends on small details of the impact. The range column says how far "
           "each peak can be read.", "",
           "The steady contact force differs from k dx because the piston comes to rest on the wall "
           "and static friction (breakaway 1.3 x Coulomb) then carries part of the wall's push: the "
           "actuator force is held at k (60 mm - x_end), and the contact force settles anywhere in the "
           "band around it that friction can hold. The controller never sees this force (no load cell), "
           "so it cannot remove the friction share.", ""]
    md += [f"![{f}](figures/{f}_contact.png)" for f in PAPER_SETS] + ["", "![overlay](figures/contact_overlay.png)", ""]

    # comparisons
    comp = [("impedance, load-cell free: (19) as a reference model, (20) through the motion loop, Fig. 7 set",
             "contact_fig7"),
            ("the paper's law (20) applied directly, Fig. 7 set", "contact_direct_law"),
            ("impedance with load cell (3)-(4), Fig. 7 set", "contact_loadcell"),
            ("stiff position control (m = M~, b = 300, k = 20000)", "contact_stiff_position"),
            ("without the spool compensation, Fig. 7 set", "contact_no_spool_compensation")]

    def trip(k):
        t = s[k].get("trip_time_s")
        return "none" if t is None or t != t else f"fault {s[k].get('fault_code')} at {t:.3f} s"
    md += ["## What the load-cell-free method buys", "",
           "The same contact experiment through the paper's law (20) applied directly, with the classic "
           "force-feedback law (3)-(4) (load cell in the loop), with a plain stiff position controller "
           "through the same pressure loops, and with the spool compensation switched off:", "",
           _table(["controller", "peak contact force", "steady contact force", "tracking RMS before contact",
                   "monitor trip", "verdict"],
                  [[label, f"{s[k].get('peak_contact_force_N', float('nan')):.1f} N",
                    _f(s[k].get("steady_contact_force_N"), "{:.1f} N"),
                    f"{s[k].get('tracking_rms_m', float('nan')) * 1e3:.2f} mm", trip(k), _verdict(s[k])]
                   for label, k in comp]), ""]
    md += [f"![{k}](figures/{k}.png)" for _, k in comp[1:]] + [""]
    md += envelope_section(envelope)

    # sensitivity
    sens = [k for k in runs if k.startswith("sensitivity_")]
    if sens:
        base = s["contact_fig7"]
        md += ["## Sensitivity to the unsourced plant parameters (Fig. 7 set)", "",
               "One parameter at a time; the controller's estimate of the same quantity follows "
               "(matched model), except for the wall, which the controller does not know.", "",
               _table(["change", "peak contact force", "steady contact force", "verdict"],
                      [["none (defaults)", f"{base['peak_contact_force_N']:.1f} N",
                        _f(base["steady_contact_force_N"], "{:.1f} N"), _verdict(base)]]
                      + [[runs[k]["label"], _f(s[k].get("peak_contact_force_N"), "{:.1f} N"),
                          _f(s[k].get("steady_contact_force_N"), "{:.1f} N"), _verdict(s[k])] for k in sens]), ""]

    diffs = []
    for f in PAPER_SETS:
        ours, paper = s[f"contact_{f}"]["peak_contact_force_N"], PAPER_PEAK_FORCE[f]
        pct = 100 * (ours / paper - 1)
        diffs.append(f"{f.replace('fig', 'Fig. ')} {ours:.1f} N against {paper:g} N "
                     f"({abs(pct):.0f} % {'above' if pct >= 0 else 'below'})")
    md += ["## Where we differ from the paper, and why", "",
           "- Peak contact forces: " + "; ".join(diffs) + ". The paper's wall "
           "stiffness, moving mass and friction are unknown; the sensitivity table shows how they move the peak.",
           "- The steady contact force is not k dx: static friction holds part of the wall's push (above).",
           "- The target impedance (19) is realised as a reference model driven by the environment force "
           "that the chamber pressures and (18) give, tracked by a motion loop of fixed bandwidth; where it "
           "tracks, its force is (20). Applied directly, (20) feeds the velocity back with b - B~ onto the "
           "bare slide wherever the 30 Hz acceleration estimate no longer renders the inertia, beyond what "
           "the force loop delivers through a sample of delay and the 95 Hz spool: the comparison table "
           "shows the Fig. 7 set, `python -m harness.studies.linearise` the margins over the stroke.",
           "- The controller has one sample of computational delay, as a rig has (A/D, computation, D/A), "
           "so every master gets the same trajectory.",
           "- The controller carries a spool-dynamics compensation that the paper does not have (the "
           "comparison table shows the Fig. 7 set without it).",
           f"- Its safe state: {SAFE_STATE}, so no actuator force remains.", ""]

    # parameters
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
    fig7 = runs["contact_fig7"]["result"].settings["parameters"]
    rows = []
    for fmu, decls in (("plant", PLANT_VARIABLES), ("controller", CONTROLLER_VARIABLES)):
        values = {**decls.defaults("parameter"), **fig7.get(fmu, {})}
        for k, v in values.items():
            shown = f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else v
            rows.append([fmu, k, shown, decls[k].unit, "set by the scenario" if k in fig7.get(fmu, {}) else "default"])
    md += ["## Parameters used (Fig. 7 run; the other runs differ as stated in their sections)", "",
           _table(["FMU", "parameter", "value", "unit", "origin"], rows), "",
           "Sources of the defaults: docs/parameters.md; every variable: docs/variables.md.", ""]
    intro = md.index("## Targets")
    md[intro:intro] = contents(md)
    return "\n".join(md)


def markdown_to_html(md: str, root: Path) -> str:
    """A small Markdown subset (headings, tables, lists, images, code) to HTML; images embedded."""
    out, in_table, in_list = [], False, False
    for line in md.splitlines():
        if in_table and not line.startswith("|"):
            out.append("</table>")
            in_table = False
        if in_list and not line.startswith("- "):
            out.append("</ul>")
            in_list = False
        if line.startswith("#"):
            level = len(line) - len(line.lstrip("#"))
            text = line[level:].strip()
            out.append(f'<h{level} id="{_anchor(text)}">{html.escape(text)}</h{level}>')
        elif line.startswith("|"):
            cells = [c.strip() for c in line.strip("|").split(" | ")]
            if set("".join(cells)) <= set("-"):
                continue
            tag = "th" if not in_table else "td"
            if not in_table:
                out.append("<table>")
                in_table = True
            out.append("<tr>" + "".join(f"<{tag}>{_inline(c)}</{tag}>" for c in cells) + "</tr>")
        elif line.startswith("!["):
            m = re.match(r"!\[(.*)\]\((.*)\)", line)
            data = base64.b64encode((root / m.group(2)).read_bytes()).decode()
            out.append(f'<p><img alt="{html.escape(m.group(1))}" src="data:image/png;base64,{data}"></p>')
        elif line.startswith("- "):
            if not in_list:
                out.append("<ul>")
                in_list = True
            out.append(f"<li>{_inline(line[2:])}</li>")
        elif line.strip():
            out.append(f"<p>{_inline(line)}</p>")
    if in_table:
        out.append("</table>")
    if in_list:
        out.append("</ul>")
    style = ("body{font-family:sans-serif;max-width:60em;margin:auto}table{border-collapse:collapse}"
             "td,th{border:1px solid #999;padding:2px 6px}img{max-width:100%}")
    return (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>Zhu & Barth reproduced</title>"
            f"<style>{style}</style></head><body>\n" + "\n".join(out) + "\n</body></html>\n")


def _inline(text: str) -> str:
    text = html.escape(text)
    text = re.sub(r"\[([^\]]*)\]\((#[^)]*)\)", r'<a href="\2">\1</a>', text)
    return re.sub(r"`([^`]*)`", r"<code>\1</code>", text)


def write_report(runs: dict, out: Path, step: float, envelope: Optional[EnvelopeSummary] = None) -> tuple:
    """Write report.md and report.html; ``envelope``: a stability envelope to include (its
    figure file, if any, is copied into figures/)."""
    out = Path(out)
    if envelope is not None:
        import shutil
        fig = Path(envelope.figure) if envelope.figure else None
        rel = ""
        if fig is not None and fig.is_file():
            (out / "figures").mkdir(parents=True, exist_ok=True)
            if fig.resolve() != (out / "figures" / "envelope.png").resolve():
                shutil.copyfile(fig, out / "figures" / "envelope.png")
            rel = "figures/envelope.png"
        envelope = envelope._replace(figure=rel)
    md = build_markdown(runs, step, envelope)
    md = re.sub(r"^!\[([^\]]*)\]\(([^)]*)\)$",            # a figure not drawn (all --no-figures)
                lambda m: m.group(0) if (out / m.group(2)).is_file() else f"({m.group(1)}: no figure drawn)",
                md, flags=re.M)
    (out / "report.md").write_text(md, encoding="utf-8")
    (out / "report.html").write_text(markdown_to_html(md, out), encoding="utf-8")
    return out / "report.md", out / "report.html"
