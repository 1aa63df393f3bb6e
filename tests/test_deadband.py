"""The friction deadband study (``harness.studies.deadband``), quick: what must hold
physically, whatever the figures.

At rest the piston stays stuck while the actuator force F = k (xd - x) that the controller
holds (it takes F for an environment force) is inside the plant's breakaway band: the
free-space error x - xd lies in [-Fs+/k, Fs-/k], the contact force in [F - Fs+, F + Fs-];
without friction the controller comes to its target.  A dither added to the valve commands
is valve activity above 50 Hz by itself."""
import math

import pytest

from harness.studies import deadband as db


@pytest.fixture(scope="module")
def rows():
    return db.study(quick=True)


def pick(rows, case, friction, noise=False, kind="none"):
    (row,) = [r for r in rows if r["case"] == case and r["friction"] == friction and r["noise"] == noise
              and r["kind"] == kind]
    return row


def force_units(row):
    """The deadband as a force: k |x - xd| in free space, |contact force - target| on the wall."""
    return abs(row["force_error_N"]) if row["case"] == "contact" else row["k"] * abs(row["position_error_m"])


def test_without_friction_the_controller_comes_to_its_target(rows):
    for case in db.CASES:
        row = pick(rows, case, (0.0, 0.0))
        assert row["verdict"] == "stable", row
        assert force_units(row) < 0.1, row                  # 0.1 N: 60 um at k = 1600 N/m


def test_the_deadband_lies_inside_the_breakaway_band_and_shows_the_friction(rows):
    for friction in ((1.0, 1.0), (2.0, 1.0)):
        worst = 0.0
        for case in db.CASES:
            row = pick(rows, case, friction)
            assert row["verdict"] == "stable", row
            lo, hi = row["breakaway_pos_N"], row["breakaway_neg_N"]
            # x - xd in [-Fs+/k, Fs-/k]; the contact force - F in [-Fs+, Fs-] (F within 1 % of the target)
            err = row["force_error_N"] if case == "contact" else row["k"] * row["position_error_m"]
            slack = 0.05 * hi + (0.01 * row["target_N"] if case == "contact" else 0.0)
            assert -lo - slack <= err <= hi + slack, row
            worst = max(worst, force_units(row))
        # the friction the controller does not know shows: not below a quarter of the Coulomb friction
        assert worst >= 0.25 * lo / 1.3, (friction, worst)


def test_unknown_friction_moves_the_rest_by_about_friction_over_k(rows):
    """Twice the friction it compensates: the piston, stuck at the end of a step, is off by
    the force it holds over k, which the breakaway bounds and the friction makes nonzero
    (beyond the 0.1 N over k that a run without friction comes within); where in the band it
    stops depends on how it got there."""
    row = pick(rows, "step up", (2.0, 1.0))
    assert row["verdict"] == "stable"
    k, err = row["k"], abs(row["position_error_m"])
    assert 0.1 / k < err <= 1.05 * row["breakaway_neg_N"] / k


def test_a_dither_is_valve_activity_above_50_hz_by_itself(rows):
    for row in rows:
        if row["kind"] == "dither":
            assert row["valve_hf_rms_V"] >= 0.9 * row["injected_rms_V"], row


def test_the_quiet_valve_figures_are_measured_for_every_row(rows):
    for row in rows:
        assert math.isfinite(row["valve_hf_rms_V"]) and 0.0 <= row["valve_at_limit_fraction"] <= 1.0, row
        quiet = row["valve_hf_rms_V"] <= db.HF_BOUND and row["valve_at_limit_fraction"] < db.LIMIT_BOUND
        assert row["quiet"] == quiet


def test_the_table_prints_every_case(rows):
    text = db.table(rows)
    assert "up dx mm" in text and "contact dF N" in text
    assert len(text.splitlines()) == 2 + len({(r["friction"], r["noise"], r["remedy"]) for r in rows})
