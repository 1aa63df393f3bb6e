"""Every parameter and input of the plant and controller FMUs against NaN, +-inf, a huge
value, zero and a negative value: refused with the variable's name and range where the
declaration forbids it, stored where it allows it; never a crash, never NaN out."""
import math

import numpy as np
import pytest

from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.declarations import RangeError
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
from harness.fmu_handle import FmuHandle

pytestmark = pytest.mark.fmu
VALUES = (math.nan, math.inf, -math.inf, 1e300, 0.0, -1.0)


@pytest.mark.parametrize("role, decls", [("plant", PLANT_VARIABLES), ("controller", CONTROLLER_VARIABLES)])
def test_every_variable_with_every_bad_value(fmus, role, decls):
    h = FmuHandle(role, fmus[role])
    cases = refused = 0
    try:
        h.call("setup", h.fmu.setupExperiment, startTime=0.0)
        h.call("enter", h.fmu.enterInitializationMode)
        for var in decls:
            if var.causality not in ("parameter", "input") or var.type == "Boolean":
                continue
            for value in VALUES:
                if var.type == "Integer" and not math.isfinite(value):
                    continue                                 # not representable in fmi2Integer
                value = min(value, 2.0 ** 31 - 1) if var.type == "Integer" else value
                cases += 1
                n_log = len(h.log)
                h.set({var.name: value})
                try:
                    var.check(value)
                    legal = True
                except RangeError:
                    legal = False
                if legal:
                    assert h.get([var.name])[0] == pytest.approx(value), var.name
                    h.set({var.name: var.start})             # back to the default
                else:
                    refused += 1
                    msg = h.log[n_log][2]
                    assert h.log[n_log][0] == "error" and var.name in msg and "refused" in msg, msg
                    if math.isfinite(value):
                        assert var.range_text() in msg
                    assert h.get([var.name])[0] == var.start, var.name
        outputs = [v.name for v in decls if v.causality == "output" and v.type == "Real"]
        assert all(np.isfinite(h.get(outputs)))
    finally:
        h.close()
    print(f"{role}: {cases} cases, {refused} refused")
    assert cases > 100 and refused > 50
