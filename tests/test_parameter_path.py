"""One parameter path: the scenario carries every override, the start state follows the
merged settings (no jump at t = 0), the defaults are declared once, and the envelope's
stability measure tells an oscillation from a settled run."""
import numpy as np
import pytest

from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.cylinder import Cylinder
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
from fmu_src.pneumatic_impedance.rest_state import rest_state
from harness.cosim.master import Result, run
from harness.paper.experiment import setup_for
from harness.paper.scenarios import CONTACT, FREESPACE, PRESSURE


def test_the_controllers_model_defaults_are_the_plants_declarations():
    for name in ("bore", "rod_diameter", "stroke", "dead_volume_a", "dead_volume_b", "p_supply", "p_atm",
                 "kappa", "gas_r", "gas_temperature", "flow_linear_ratio", "valve_area_max"):
        assert CONTROLLER_VARIABLES[name].start == PLANT_VARIABLES[name].start
        assert CONTROLLER_VARIABLES[name].range_text() == PLANT_VARIABLES[name].range_text()
    with pytest.raises(TypeError):
        Cylinder()                          # no second set of defaults


@pytest.mark.parametrize("controller", [{"psum": 600e3}, {"bore": 0.025, "rod_diameter": 0.010}])
def test_the_rest_state_is_the_split_of_the_merged_settings(controller):
    p = CONTROLLER_VARIABLES.checked(controller, "parameter")
    s = rest_state(controller, 0.03)
    assert s["pa0"] + s["pb0"] == pytest.approx(p["psum"])                         # (22)
    f_d = Cylinder.from_parameters(p).force(s["pa0"], s["pb0"], p["p_atm"])
    assert f_d == pytest.approx(0, abs=1e-9)                                        # (23), Fd = 0
    assert (s["x0"], s["v0"]) == (0.03, 0.0)


def test_overrides_reach_the_start_state_through_the_scenario():
    sc = CONTACT.with_settings(controller={"psum": 600e3})
    p = sc.plant_parameters()
    assert p["pa0"] + p["pb0"] == pytest.approx(600e3)          # not 191/209 kPa from the defaults
    assert p["pa0"] == pytest.approx(282.7e3, abs=100)
    assert PRESSURE.plant_parameters()["pa0"] == PRESSURE.pressure_demand(0.0)[0]
    assert FREESPACE.with_settings(reference={"centre": 0.05}).plant_parameters()["x0"] == 0.05
    explicit = CONTACT.with_settings(plant={"pa0": 3e5}).plant_parameters()
    assert explicit["pa0"] == 3e5                                  # an explicit start value wins


@pytest.mark.fmu
@pytest.mark.parametrize("settings", [
    {"controller": {"psum": 600e3}},
    {"plant": {"bore": 0.025}, "controller": {"bore": 0.025}},
])
def test_overriding_psum_or_the_bore_starts_without_a_jump(fmus, settings):
    setup = setup_for(CONTACT.with_settings(**settings), fmus, duration=0.02)
    res = run(setup)
    assert res.error is None
    # the chambers start at the controller's own demands (those of the sample at t = 0, which
    # the computational delay publishes one sample period later) ...
    assert abs(res["pa"][0] - res["pad"][1]) < 1.0 and abs(res["pb"][0] - res["pbd"][1]) < 1.0
    # ... so the piston stays put in the first milliseconds and the pressures stay near their
    # demands (only the valves' leakage moves them; a start from the defaults' 191/209 kPa
    # split would begin 90 kPa off with Psum = 600 kPa)
    first = res.time <= 0.005
    assert np.max(np.abs(res["x"][first] - res["x"][0])) < 1e-6
    n = int(first.sum())
    for p, d in (("pa", "pad"), ("pb", "pbd")):        # each reading against the demand it gave
        assert np.max(np.abs(res[p][:n - 1] - res[d][1:n])) < 10e3


def _fake(t, x, xd, scenario):
    n = len(t)
    cols = {"x": x, "xd": xd, "pa": np.full(n, 3e5), "pb": np.full(n, 3e5), "f_act": np.zeros(n),
            "f_contact": np.zeros(n), "fault": np.zeros(n)}
    return Result(t, cols, {})


def test_the_envelope_tells_a_sustained_oscillation_from_tracking():
    from harness.paper.metrics import summarise
    from harness.studies.envelope import measure
    sc = FREESPACE.with_settings(reference={"t_start": 0.2})
    t = np.arange(0, 2.5, 1e-3)
    xd = np.array([sc.reference(ti)[0] for ti in t])
    good = _fake(t, xd + 0.5e-3 * np.sin(2 * np.pi * 1.5 * t), xd, sc)
    bad = _fake(t, xd + 8e-3 * np.sin(2 * np.pi * 6.0 * t), xd, sc)
    assert measure(sc, good, summarise(sc, good))["stable"] == 1.0
    row = measure(sc, bad, summarise(sc, bad))
    assert row["stable"] == 0.0 and "tracking error" in row["reason"]
    bad.columns["fault"][1500:] = 4
    row = measure(sc, bad, summarise(sc, bad))
    assert "monitor trip (code 4) at 1.50 s" in row["reason"]
