"""The built FMUs: validation, modelDescription contents, safe refusal of bad values,
several instances in one process, and the closed loop through both FMUs."""
import sys
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
from fmu_src.pneumatic_impedance.trajectory_variables import TRAJECTORY_VARIABLES
from harness.paper.experiment import run_scenario, setup_for
from harness.cosim.fmu_handle import CoSimulationError, FmuHandle
from harness.paper.scenarios import CONTACT, FREESPACE

pytestmark = pytest.mark.fmu
DECLS = {"plant": PLANT_VARIABLES, "controller": CONTROLLER_VARIABLES, "reference": TRAJECTORY_VARIABLES}


@pytest.mark.parametrize("role", ["plant", "controller", "reference"])
def test_validate_fmu_reports_nothing(fmus, role):
    assert validate_fmu(str(fmus[role])) == []


@pytest.mark.parametrize("role", ["plant", "controller", "reference"])
def test_model_description_has_units_descriptions_and_real_dependencies(fmus, role):
    with zipfile.ZipFile(fmus[role]) as z:
        root = ET.fromstring(z.read("modelDescription.xml"))
    units = {u.get("name") for u in root.iter("Unit")}
    svs = root.find("ModelVariables").findall("ScalarVariable")
    assert [sv.get("name") for sv in svs] == [v.name for v in DECLS[role]]
    for sv in svs:
        assert sv.get("description"), sv.get("name")
        real = sv.find("Real")
        if real is not None:
            declared = DECLS[role][sv.get("name")].unit
            # a unit FMI cannot express (non-integer exponents) is left out, not faked
            assert real.get("unit") == (declared or None), sv.get("name")
            assert not declared or declared in units, sv.get("name")
    index = {i + 1: sv.get("name") for i, sv in enumerate(svs)}
    deps = {index[int(u.get("index"))]: {index[int(d)] for d in u.get("dependencies").split()}
            for u in root.find("ModelStructure/Outputs")}
    if role == "plant":   # sensors come from states: no feedthrough, no algebraic loop
        assert all(not deps[n] for n in ("x_meas", "pa_meas", "pb_meas", "f_loadcell"))
        assert deps["a"] == {"f_ext"}
    elif role == "controller":
        assert {"x_meas", "pa_meas", "pb_meas"} <= deps["u_valve_a"]
    else:
        assert not any(deps.values())
    assert root.find("DefaultExperiment") is not None and root.find("LogCategories") is not None
    assert root.find("CoSimulation").get("canGetAndSetFMUstate") == "true"
    assert root.find("CoSimulation").get("canSerializeFMUstate") == "true"


def _initialised(fmus, role, params=None):
    h = FmuHandle(role, fmus[role])
    h.call("setup", h.fmu.setupExperiment, startTime=0.0)
    h.call("enter", h.fmu.enterInitializationMode)
    if params:
        h.set(params)
    h.call("exit", h.fmu.exitInitializationMode)
    return h


@pytest.mark.native_runtime
@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), 1e300, -1.0])
def test_a_bad_input_is_refused_with_its_name_and_range_and_nothing_crashes(fmus, value):
    h = _initialised(fmus, "plant")
    try:
        with pytest.raises(CoSimulationError, match=r"u_valve_a.*\[0, 10\] V") as refused:
            h.set({"u_valve_a": value})
        assert refused.value.status == "error" and refused.value.call == "fmi2SetReal"
        assert h.get(["u_valve_a"]) == [5.0]          # the value was not taken
        with pytest.raises(CoSimulationError, match="error state since: u_valve_a") as again:
            h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)
        assert again.value.status == "error"
        assert all(np.isfinite(h.get(["x", "pa", "pb", "a"])))
    finally:
        h.close()


def test_many_instances_in_one_process_and_the_fmu_runs_its_own_bundled_code(fmus):
    handles = [_initialised(fmus, "plant", {"x0": 0.01 * (i + 1)}) for i in range(12)]
    try:
        for h in handles:
            h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)
        assert [h.get(["x"])[0] for h in handles] == pytest.approx([0.01 * (i + 1) for i in range(12)])
    finally:
        for h in handles:
            h.close()
    cores = [m for n, m in sys.modules.items() if n.startswith("_pneumatic_plant_fmu__pneumatic_impedance")]
    assert cores
    project = Path(__file__).resolve().parents[1] / "fmu_src"
    for core in cores:  # every copy loaded came out of an FMU, none is the project's own
        assert project not in Path(core.__file__).resolve().parents


def test_cosimulation_equals_the_plain_python_loop_bit_for_bit(fmus):
    setup = setup_for(CONTACT, fmus, duration=1.0)
    from harness.cosim.master import run
    res = run(setup)
    assert res.error is None
    plant = PlantSimulator(setup.parameters["plant"])
    ctrl = ImpedanceController(setup.parameters["controller"])
    source = setup.sources["reference"]
    xs = []
    for i in range(1001):
        t = i * 1e-3
        o = plant.outputs
        xs.append(o["x"])
        u = dict(source(t), x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"],
                 f_loadcell=o["f_loadcell"])
        c = ctrl.output_at(u)
        if i == 1000:
            break
        plant.advance(1e-3, dict(u_valve_a=c["u_valve_a"], u_valve_b=c["u_valve_b"], f_ext=0.0))
        ctrl.advance(1e-3, u)
    assert np.array_equal(res["x"], np.array(xs))


def test_freespace_sine_tracking_error_is_bounded(fmus):
    result, summary = run_scenario(FREESPACE, fmus)
    assert result.error is None
    assert summary["tracking_rms_m"] < 1e-3        # the 1 mm target, matched model
    assert summary["tracking_max_m"] < 3e-3


def test_contact_settles_to_k_times_the_wall_offset_within_the_static_friction_band(fmus):
    """With the piston pressed on the wall and at rest, static friction can carry any force
    between -1.3 Fcpos and +1.3 Fcneg, so the contact force settles within that band around
    the actuator force, which the controller holds at k (60 mm - x) (+-1 N for the pressure loops)."""
    result, summary = run_scenario(CONTACT, fmus)
    assert result.error is None
    p = PLANT_VARIABLES.defaults("parameter")
    k, xd = CONTACT.controller["k"], 0.060
    x_end = float(result["x"][-1])
    steady = summary["steady_contact_force_N"]
    fd = k * (xd - x_end)
    wall_deflection = steady / p["wall_stiffness"]                 # the wall gives a little
    assert x_end == pytest.approx(0.0556 + wall_deflection, abs=1e-6)
    assert fd - 1.3 * p["coulomb_friction_pos"] - 1.0 <= steady <= fd + 1.3 * p["coulomb_friction_neg"] + 1.0
    assert np.ptp(result["f_contact"][-500:]) < 1.0   # settled, not oscillating
    assert result["fault"].max() == 0                  # the monitor does not mistake contact for a fault
    assert summary["peak_contact_force_N"] < 60.0


def test_calculated_parameters_are_readable_and_consistent(fmus):
    h = _initialised(fmus, "plant", {"bore": 0.025})
    try:
        area_a, c1, nominal = h.get(["area_a", "flow_c1", "valve_nominal_flow"])
        assert area_a == pytest.approx(np.pi / 4 * 0.025 ** 2, rel=1e-12)
        assert c1 == pytest.approx(0.040418, abs=1e-6)
        # the default effective area reproduces the catalogue's 350 l/min within its +-10 %
        assert nominal == pytest.approx(350 / 60000, rel=0.10)
    finally:
        h.close()


def test_guid_and_version_change_when_the_code_changes(tmp_path):
    import shutil
    from fmu_src.pneumatic_impedance.fmi_adapter import source_digest
    src = Path(__file__).resolve().parents[1] / "fmu_src" / "pneumatic_impedance"
    copy = tmp_path / "pkg"
    shutil.copytree(src, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = source_digest(copy)
    assert source_digest(copy) == before                       # stable for the same code
    gas = copy / "gas.py"
    gas.write_text(gas.read_text() + "\n# changed\n")
    assert source_digest(copy) != before


def test_the_controller_fmu_logs_a_warning_when_it_goes_to_its_safe_state(fmus):
    h = _initialised(fmus, "controller")
    try:
        h.set({"x_meas": 0.5})                          # 0.5 m on a 150 mm stroke
        h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)   # its sample appears one period later
        assert h.get(["fault", "u_valve_a", "u_valve_b"]) == [2, 0.0, 0.0]
        assert any(status == "warning" and "x_meas = 0.5" in msg for status, _, msg in h.log)
    finally:
        h.close()


def test_display_units_convert_as_their_names_say(fmus):
    """Hosts may show bar, mm, l/min, degC: 1 bar = 1e5 Pa, 1 mm = 1e-3 m,
    1 l/min = 1e-3/60 m3/s, 0 degC = 273.15 K."""
    from fmpy import read_model_description
    md = read_model_description(str(fmus["plant"]))
    shown = {(u.name, d.name): (d.factor, d.offset) for u in md.unitDefinitions for d in u.displayUnits}
    for unit, name, si, displayed in (("Pa", "bar", 1e5, 1.0), ("m", "mm", 1e-3, 1.0),
                                      ("m3/s", "l/min", 1e-3 / 60, 1.0), ("K", "degC", 273.15, 0.0)):
        factor, offset = shown[(unit, name)]
        assert factor * si + offset == pytest.approx(displayed, abs=1e-12), (unit, name)
