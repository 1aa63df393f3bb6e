"""Figures a reader takes in at a glance: every scenario's figure carries its whole title (in
words, with units, wrapped, never cut), and a contact figure zooms on the transient."""
import pytest

from harness.paper import figures
from harness.paper.experiment import run_scenario
from harness.paper.scenarios import SCENARIOS

pytestmark = pytest.mark.fmu


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_each_scenario_figure_has_its_whole_title_and_the_contact_one_a_transient_panel(fmus, name, tmp_path,
                                                                                     monkeypatch):
    scenario = SCENARIOS[name]
    result, _ = run_scenario(scenario, fmus, duration=2.0 if scenario.figure == "contact" else 0.3)
    shown = {}
    save = figures.save_figure

    def keep(fig, path):
        shown["title"] = fig._suptitle.get_text() if fig._suptitle is not None else ""
        shown["axes"] = [ax.get_title() for ax in fig.axes]
        return save(fig, path)
    monkeypatch.setattr(figures, "save_figure", keep)
    paths = figures.scenario_figure(scenario, result, tmp_path / name)
    title = scenario.figure_title()
    shown_title = shown["title"] or next(t for t in shown["axes"] if t)   # a figure's or its axes'
    assert shown_title.replace("\n", " ") == title                  # wrapped, not cut
    assert any(unit in title for unit in (" mm", " kPa", " kg"))     # quantities with units
    assert all(p.exists() and p.stat().st_size > 0 for p in paths)
    if scenario.figure == "contact":                                 # touches the wall at 1.7 s
        assert "contact transient" in shown["axes"]


def test_the_contact_zoom_holds_the_peak_the_summary_reports():
    """A peak long after first contact (a slow press into a wall) is inside the zoom."""
    import numpy as np

    from harness.cosim.master import Result
    from harness.paper.figures import contact_window
    t = np.arange(0, 2.0 + 5e-4, 1e-3)
    f = np.where(t >= 1.12, 10.0 + 30.0 * np.exp(-((t - 1.83) / 0.05) ** 2), 0.0)
    t0, t1 = contact_window(Result(t, {"f_contact": f}, {}))
    assert t0 <= 1.12 and t0 <= t[np.argmax(f)] <= t1
