"""Var.closed_range, the adapter's fast path for Real inputs, accepts exactly what
Var.check accepts, strict bounds included."""
import math
import random

import pytest

from fmu_src.pneumatic_impedance.declarations import RangeError, Var


@pytest.mark.parametrize("strict_min, strict_max", [(False, False), (True, False), (False, True), (True, True)])
@pytest.mark.parametrize("lo, hi", [(0.0, 10.0), (-1.0, None), (None, 1e5), (None, None)])
def test_closed_range_agrees_with_check(lo, hi, strict_min, strict_max):
    var = Var("u", "input", "V", "a test input", 0.5 if lo is None or lo < 0.5 else lo + 1, lo, hi,
              strict_min=strict_min and lo is not None, strict_max=strict_max and hi is not None)
    a, b = var.closed_range()
    rng = random.Random(1)
    probes = [0.0, -0.0, 5e-324, -5e-324, math.nan, math.inf, -math.inf, 1e308, -1e308]
    for bound in (lo, hi):
        if bound is not None:
            probes += [bound, math.nextafter(bound, math.inf), math.nextafter(bound, -math.inf)]
    probes += [rng.uniform(-20, 20) for _ in range(200)]
    for x in probes:
        try:
            var.check(x)
            allowed = True
        except RangeError:
            allowed = False
        fast = a <= x <= b and x - x == 0.0
        assert fast == allowed, (x, a, b)


@pytest.mark.fmu
@pytest.mark.parametrize("role", ["plant", "controller"])
def test_the_declared_min_and_max_are_inclusive_as_fmi_reads_them(fmus, role):
    """FMI 2.0 min/max include the bound: every Real's declared min and max reads back
    exactly and is accepted, and the float just outside is refused (strict bounds included)."""
    from fmpy import read_model_description
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
    decls = {"plant": PLANT_VARIABLES, "controller": CONTROLLER_VARIABLES}[role]
    md = read_model_description(str(fmus[role]))
    checked = 0
    for sv in md.modelVariables:
        var = decls[sv.name]
        if sv.type != "Real" or var.causality not in ("parameter", "input"):
            continue
        for text, outward in ((sv.min, -math.inf), (sv.max, math.inf)):
            if text is None:
                continue
            bound = float(text)
            assert var.check(bound) == bound, (sv.name, text)
            with pytest.raises(RangeError):
                var.check(math.nextafter(bound, outward))
            checked += 1
    assert checked > 20
