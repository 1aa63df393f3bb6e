"""Every parameter and input of the plant and controller FMUs against NaN, +-inf, a huge
value, zero and a negative value: refused at fmi2SetReal/fmi2SetInteger with fmi2Error and
the variable's name and range where the declaration forbids it, stored where it allows it;
never a crash, never NaN out.  After each refusal the FMU is in its error state, and a
state saved before it (fmi2SetFMUstate) brings it back, as FMI 2.0 provides."""
import math

import numpy as np
import pytest

from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.declarations import RangeError
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
from harness.cosim.fmu_handle import CoSimulationError, FmuHandle

pytestmark = [pytest.mark.fmu, pytest.mark.native_runtime]
VALUES = (math.nan, math.inf, -math.inf, 1e300, 0.0, -1.0)


@pytest.mark.parametrize("role, decls", [("plant", PLANT_VARIABLES), ("controller", CONTROLLER_VARIABLES)])
def test_every_variable_with_every_bad_value(fmus, role, decls):
    h = FmuHandle(role, fmus[role])
    cases = refused = 0
    try:
        h.call("setup", h.fmu.setupExperiment, startTime=0.0)
        h.call("enter", h.fmu.enterInitializationMode)
        saved = h.fmu.getFMUstate()
        for var in decls:
            if var.causality not in ("parameter", "input") or var.type == "Boolean":
                continue
            for value in VALUES:
                if var.type == "Integer" and not math.isfinite(value):
                    continue                                 # not representable in fmi2Integer
                value = min(value, 2.0 ** 31 - 1) if var.type == "Integer" else value
                cases += 1
                n_log = len(h.log)
                try:
                    h.set({var.name: value})
                    status = "ok"
                except CoSimulationError as e:
                    status = e.status
                try:
                    var.check(value)
                    legal = True
                except RangeError:
                    legal = False
                if legal:
                    assert status == "ok", (var.name, value, h.log[n_log:])
                    assert h.get([var.name])[0] == pytest.approx(value), var.name
                    h.set({var.name: var.start})             # back to the default
                else:
                    refused += 1
                    assert status == "error", (var.name, value)
                    msg = h.log[n_log][2]
                    assert h.log[n_log][0] == "error" and var.name in msg and "refused" in msg, msg
                    if math.isfinite(value):
                        assert var.range_text() in msg
                    assert h.get([var.name])[0] == var.start, var.name
                    with pytest.raises(CoSimulationError, match="error state"):
                        h.set({var.name: var.start})         # nothing is taken in the error state
                    h.fmu.setFMUstate(saved)                 # ... until a saved state is restored
        h.call("exit", h.fmu.exitInitializationMode)
        h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)
        outputs = [v.name for v in decls if v.causality == "output" and v.type == "Real"]
        assert all(np.isfinite(h.get(outputs)))
    finally:
        h.close()
    print(f"{role}: {cases} cases, {refused} refused")
    assert cases > 100 and refused > 50
