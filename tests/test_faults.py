"""Physical faults: every run completes, the plant stays physical, the monitor reacts."""
import pytest

from harness.faults import FAULTS, run_faults

pytestmark = pytest.mark.fmu


def test_every_fault_run_completes_and_the_plant_stays_between_atmosphere_and_supply(fmus, tmp_path):
    rows = {r["fault"]: r for r in run_faults(fmus, tmp_path)}
    assert set(rows) == {f.name for f in FAULTS}
    for r in rows.values():
        assert r["completed"], r["error"]
        assert 101.325 - 1e-3 <= r["p_min_kPa"] and r["p_max_kPa"] <= 620.0
    assert rows["position_frozen"]["monitor"].startswith("code 3")     # frozen sensor -> safe state
    assert rows["supply_lost"]["p_max_kPa"] < 620.0
    assert (tmp_path / "faults.md").read_text().count("| yes |") == len(FAULTS)
