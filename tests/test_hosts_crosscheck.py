"""The cross-check folders: each FMU run ALONE by another master (fmpy's simulate_fmu, as
an importer following the FMI Cross-Check rules would: the FMU's defaults, its _in.csv,
the options of its _ref.opt) reproduces its _ref.csv from our closed-loop run.

The bound is the _ref.opt's RelTol times the signal's largest magnitude: simulate_fmu
passes each step as t[k+1] - t[k] of its own clock (start + k*interval), which differs
from 1 ms in the last bit at some steps, and the plant's variable-step integration
follows that difference at the level of its own tolerance (measured: x within 4e-9 m).
"""
import numpy as np
import pytest
from fmpy import simulate_fmu
from fmpy.util import read_csv

from harness.interop.crosscheck import REFERENCE_OUTPUTS, write_cross_check
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES

pytestmark = pytest.mark.fmu

_LAZY = CONTROLLER_VARIABLES["computational_delay"].start is False


@pytest.fixture(scope="module")
def folders(fmus, tmp_path_factory):
    return write_cross_check(fmus, tmp_path_factory.mktemp("cross-check"))


def _options(path):
    return {k.strip(): float(v) if k.strip() != "SolverType" else v.strip()
            for k, v in (line.split(",") for line in path.read_text().splitlines() if line)}


def test_each_folder_has_the_files_the_cross_check_rules_name(folders):
    for role, d in folders.items():
        model = d.name
        files = {p.name for p in d.iterdir()}
        expected = {f"{model}.fmu", f"{model}_ref.csv", f"{model}_ref.opt"}
        if role != "reference":                        # the trajectory FMU has no inputs
            expected.add(f"{model}_in.csv")
        assert files == expected
        for csv in d.glob("*.csv"):
            assert csv.stat().st_size < 1_000_000       # the rules' limit
            header = csv.read_text().split("\n", 1)[0].split(",")
            assert header[0] == '"time"' and all(h.startswith('"') and h.endswith('"') for h in header)
        opt = _options(d / f"{model}_ref.opt")
        assert {"StartTime", "StopTime", "StepSize", "RelTol"} <= set(opt)
        ref = read_csv(d / f"{model}_ref.csv")
        assert ref["time"][0] == opt["StartTime"] and ref["time"][-1] == pytest.approx(opt["StopTime"])
        assert list(ref.dtype.names[1:]) == REFERENCE_OUTPUTS[role]


@pytest.mark.parametrize("role", [
    "plant", "reference",
    pytest.param("controller", marks=pytest.mark.xfail(
        _LAZY, strict=True, reason="controller outputs are computed lazily: an importer that records "
                                   "right after doStep logs the sample before it is redone")),
])
def test_another_master_reproduces_the_reference_run_of_each_fmu_alone(folders, role):
    d = folders[role]
    model = d.name
    opt = _options(d / f"{model}_ref.opt")
    ref = read_csv(d / f"{model}_ref.csv")
    inputs = read_csv(d / f"{model}_in.csv") if (d / f"{model}_in.csv").exists() else None
    out = simulate_fmu(str(d / f"{model}.fmu"), start_time=opt["StartTime"], stop_time=opt["StopTime"],
                       step_size=opt["StepSize"], output_interval=opt["StepSize"], input=inputs,
                       relative_tolerance=opt["RelTol"], output=list(ref.dtype.names[1:]))
    assert len(out) == len(ref)
    for name in ref.dtype.names[1:]:
        scale = max(np.max(np.abs(ref[name])), 1e-12)
        assert np.max(np.abs(out[name] - ref[name])) <= opt["RelTol"] * scale, name
