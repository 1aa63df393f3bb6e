"""The reference trajectory's C (native/trajectory_model.c) against the Python
TrajectorySource, bit for bit, through the ctypes driver (CompiledModel)."""
import random

import pytest

from fmu_src.c_compiler import find_compiler
from fmu_src.pneumatic_impedance.trajectory import TrajectorySource, on_the_ns_grid

pytestmark = pytest.mark.skipif(not find_compiler(), reason="no C compiler (cc or gcc) on PATH")

CASES = ({}, {"kind": 2}, {"kind": 2, "pa_amplitude": 5e4, "pa_frequency": 3.3, "t_start": 0.1},
         {"x_end": 0.01, "speed": 0.5, "t_start": 0.0}, {"kind": 2, "frequency": 1e4, "amplitude": 10.0})


def times():
    """Ties of the 1 ns rounding (k / 1024 s), the master's grid, accumulated steps, random
    times up to 2^23 s and beyond, tiny and negative ones."""
    rng = random.Random(7)
    ts = [k / 1024 for k in range(3000)] + [k * 1e-3 for k in range(3000)]
    ts += [(k + 0.5) * 1e-9 for k in range(1000)] + [rng.uniform(0, 10) for _ in range(5000)]
    ts += [rng.uniform(0, 9e6) for _ in range(3000)] + [rng.uniform(-1, 1) * 10 ** rng.uniform(-12, 7)
                                                        for _ in range(3000)]
    t = 0.0
    for _ in range(3000):
        t += 1e-3
        ts.append(t)
    return ts


@pytest.mark.parametrize("params", CASES)
def test_trajectory_c_is_the_python_one_bit_for_bit(params):
    from fmu_src.fmi2_native.compiled_model import CompiledModel
    c, p = CompiledModel("reference", params), TrajectorySource(params)
    assert c.uses_host_time and c.outputs == p.outputs and c.calculated == {}
    for t in times():
        c.advance(1e-3, {}, t_end=t)
        p.advance(1e-3, {}, t_end=t)
        assert c.outputs == p.outputs, (t.hex(), c.outputs, p.outputs)
        assert c.feedthrough({}) == p.feedthrough({})
    assert c.messages == [] and c.watched_inputs == ()


def test_ns_grid_ties_go_to_even():
    from fmu_src.fmi2_native.compiled_model import CompiledModel
    c = CompiledModel("reference", {"kind": 1, "x_start": 0.0, "x_end": 10.0, "speed": 1.0, "t_start": 0.0})
    for k in range(1, 4096, 3):
        t = k / 1024                      # t 1e9 ends in .5 for odd k: round half to even
        c.advance(1e-3, {}, t_end=t)
        assert c.outputs["xd"] == min(10.0, on_the_ns_grid(t)), t


def test_retune_is_refused():
    from fmu_src.fmi2_native.compiled_model import CompiledModel
    with pytest.raises(ValueError, match="speed: the trajectory has no tunable parameters"):
        CompiledModel("reference").retune("speed", 0.1)
