"""Every scenario runs through both FMUs and produces its figures and the report."""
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
    assert (tmp_path / "data" / "contact_fig7.csv").read_text().startswith("time,")
    # the paper's qualitative result: the peak contact force grows with the target inertia
    peaks = [runs[f"contact_{f}"]["summary"]["peak_contact_force_N"] for f in ("fig6", "fig7", "fig8")]
    assert peaks[0] < peaks[1] < peaks[2]
    p = runs["pressure"]["summary"]
    assert p["pressure_rms_error_Pa"] < 5e3 and p["phase_lag_deg"] < 10.0
