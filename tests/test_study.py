"""Every scenario runs through both FMUs and produces its figures and the report."""
import re

import pytest

from harness.paper.study import run_study

pytestmark = pytest.mark.fmu


def test_the_study_writes_every_figure_data_file_and_the_report(fmus, tmp_path):
    runs = run_study(fmus, tmp_path, sensitivity=False)
    assert all(r["result"].error is None for r in runs.values())
    for name in ("fig4_pressure", "fig5_freespace", "fig6_contact", "fig7_contact", "fig8_contact",
                 "contact_overlay", "contact_loadcell", "contact_stiff_position"):
        for ext in (".png", ".svg"):
            assert (tmp_path / "figures" / (name + ext)).stat().st_size > 1000
    md = (tmp_path / "report.md").read_text()
    html = (tmp_path / "report.html").read_text()
    for fig, peak in (("fig6", 17), ("fig7", 23), ("fig8", 44)):
        ours = runs[f"contact_{fig}"]["summary"]["peak_contact_force_N"]
        assert f"{peak} N | {ours:.1f} N" in md          # the paper's peak beside ours
    assert html.count("data:image/png;base64,") == md.count("![")
    assert md.index("## Contents") < md.index("## Targets") and "- [Targets](#targets)" in md
    assert '<h2 id="targets">' in html
    assert "% below" in md or "% above" in md
    assert not re.search(r"-\d+-\d+ % below", md)           # each set's difference stated on its own
    assert (tmp_path / "data" / "freespace_estimates_x0.8.csv").is_file()   # the name keeps its dot
    assert "../" + "shared" not in md
    assert (tmp_path / "data" / "contact_fig7.csv").read_text().startswith("time,")
    # the paper's qualitative result: the peak contact force grows with the target inertia
    peaks = [runs[f"contact_{f}"]["summary"]["peak_contact_force_N"] for f in ("fig6", "fig7", "fig8")]
    assert peaks[0] < peaks[1] < peaks[2]
    p = runs["pressure"]["summary"]
    assert p["pressure_rms_error_Pa"] < 5e3 and p["phase_lag_deg"] < 10.0


def test_the_report_includes_an_envelope_table_with_its_counts():
    from harness.paper.report import EnvelopeSummary, envelope_section
    from harness.studies.envelope import damping_ratio, summary_rows
    rows = [{"master.coupling": c, "envelope.contact": 1.0, "envelope.position": 0.075, "controller.m": m,
             "controller.k": 800.0, "controller.b": 2 * 5 * (800 * m) ** 0.5,
             "stable": float(c == "gauss-seidel" or m == 0.5), "reason": "", "error": ""}
            for c in ("gauss-seidel", "jacobi") for m in (0.5, 2.0)]
    md = "\n".join(envelope_section(EnvelopeSummary(*summary_rows(rows), damping_ratio(rows), "figures/envelope.png")))
    assert "| gauss-seidel | contact | 75 | 2 of 2 | 0.5: 800; 2: 800 |" in md
    assert "| jacobi | contact | 75 | 1 of 2 | 0.5: 800; 2: none |" in md
    assert "damping ratio 5." in md
    assert "![envelope](figures/envelope.png)" in md
    assert "Not measured" in "\n".join(envelope_section(None))
