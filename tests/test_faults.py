"""Physical faults: every run completes, the plant stays physical, the monitor reacts."""
import pytest

from harness.paper.faults import FAULTS, run_faults

pytestmark = pytest.mark.fmu


def test_every_fault_run_completes_and_the_plant_stays_between_atmosphere_and_supply(fmus, tmp_path):
    rows = {r["fault"]: r for r in run_faults(fmus, tmp_path)}
    assert set(rows) == {f.name for f in FAULTS}
    for r in rows.values():
        assert r["completed"], r["error"]
        assert 101.325e3 - 1.0 <= r["min_chamber_pressure_Pa"] and r["max_chamber_pressure_Pa"] <= 620e3
    # a frozen reading during the ramp: the loop pushes harder (it sees the reference run away),
    # the piston runs on to the wall and stalls there, pressed beyond friction; from then on the
    # measurements are those of a piston blocked at the frozen reading, which the monitor takes
    # as a stall (monitor.py): it cannot tell the two apart, and the force stays bounded
    assert rows["position_frozen"]["fault_code"] in (0, 3)
    assert rows["position_frozen"]["peak_contact_force_N"] < 200.0
    # a stuck spool (at 1.0 s): either chamber a leaves its demand and the monitor trips (0.1 s
    # after the error exceeds 50 kPa: when the demand moves away from what the stuck spool
    # gives, at the latest in contact), or the loop, which sees the actuator force in the
    # pressures, still renders the target with the other chamber: then the wall's push stays
    # within the static-friction band (breakaway 1.3 x 8 N) around k dx
    stuck = rows["valve_a_stuck"]
    if stuck["fault_code"]:
        assert stuck["fault_code"] == 4 and 1.1 <= stuck["trip_time_s"], stuck
    else:
        assert stuck["final_contact_force_N"] <= 1600 * (0.060 - 0.0556) + 1.3 * 8.0, stuck
    assert rows["supply_lost"]["fault_code"] == 4
    for name in ("wall_10x_stiffer", "wall_10x_softer", "mass_estimate_50pct_high", "payload_1kg"):
        assert rows[name]["fault_code"] == 0, (name, rows[name]["trip_time_s"])   # no false alarm
    assert rows["supply_lost"]["max_chamber_pressure_Pa"] < 620e3
    assert (tmp_path / "faults.md").read_text().count("| yes |") == len(FAULTS)
