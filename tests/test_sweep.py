"""A small sweep on a dask LocalCluster: one row per case, failures recorded, resumable."""
import math

import pytest

from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from harness.studies import sweep as sw

pytestmark = pytest.mark.fmu


def test_grid_and_random_cases_are_reproducible():
    assert sw.grid({"controller.m": [1, 2], "controller.k": [3, 4]}) == [
        {"controller.m": 1, "controller.k": 3}, {"controller.m": 1, "controller.k": 4},
        {"controller.m": 2, "controller.k": 3}, {"controller.m": 2, "controller.k": 4}]
    a = sw.random_cases({"plant.moving_mass": (0.4, 1.0)}, 5, seed=3)
    assert a == sw.random_cases({"plant.moving_mass": (0.4, 1.0)}, 5, seed=3)
    assert all(0.4 <= c["plant.moving_mass"] <= 1.0 for c in a)


def test_settling_time():
    from harness.paper.metrics import settling_time
    t = [0.0, 1.0, 2.0, 3.0, 4.0]
    assert settling_time(t, [0, 5, 9, 10, 10], 1.0, band=0.5) == 1.0


def test_a_four_case_sweep_on_a_local_cluster(fmus, tmp_path):
    line = [{"controller.m": m, "controller.b": 400.0 * m, "controller.k": 1600.0 * m} for m in (0.5, 1.0, 2.0)]
    cases = line + [{"controller.m": 0.0}]               # the last is illegal: m must be at least 1 g
    table = tmp_path / "sweep.csv"
    roles = {k: fmus[k] for k in ("plant", "controller")}
    stats = sw.sweep("contact", cases, table, roles, workers=2, duration=2.5)
    assert stats == {"cases": 4, "skipped": 0, "failed": 1, "tripped": 0, "ran": 4}
    rows = {r["controller.m"]: r for r in sw.read_table(table)}
    assert set(rows) == {0.5, 1.0, 2.0, 0.0}
    allowed = CONTROLLER_VARIABLES["m"].range_text()
    assert f"m = 0 kg is outside the allowed range {allowed} kg" in rows[0.0]["error"]
    for m in (0.5, 1.0, 2.0):
        assert rows[m]["error"] == ""
        assert all(math.isfinite(rows[m][k]) for k in ("peak_contact_force_N", "max_chamber_pressure_Pa"))
    assert rows[0.5]["peak_contact_force_N"] < rows[2.0]["peak_contact_force_N"]     # as in Figs. 6-8
    # a rerun resumes: nothing is computed again
    assert sw.sweep("contact", cases, table, roles, workers=2, duration=2.5)["skipped"] == 4
    assert len(sw.read_table(table)) == 4
    # every row carries the verdict and the valve activity; a failed case is not stable
    assert rows[0.0]["stable"] == 0.0
    for m in (0.5, 1.0, 2.0):
        assert rows[m]["stable"] in (0.0, 1.0) and rows[m]["valve_hf_rms_V"] >= 0
        assert (rows[m]["stable"] == 1.0) == (rows[m]["instability"] != rows[m]["instability"])   # empty: NaN
    # cases of another grid would misplace every cell of this table: refused, not appended
    with pytest.raises(sw.TableMismatch, match="other columns"):
        sw.sweep("contact", [{"plant.moving_mass": 0.7}], table, roles, workers=1, duration=0.1)
    assert len(sw.read_table(table)) == 4
