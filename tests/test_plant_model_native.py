"""The plant's standalone C model (plant/native/plant_model.c) is the Python plant bit for bit.

``CompiledModel("plant", params)`` runs the C through its ``native_model.h`` entry points;
``PlantSimulator`` is the reference (its integration in Python, or the compiled step that
tests/test_plant_native.py holds equal to it).  Both are stepped with the same valve
commands (steps, sines, random), external forces and communication steps (0.1 to 20 ms);
every output, after every step and feedthrough, must be the same double (compared by its
bits), and so must the calculated parameters, the messages, the refusals and the
discarded steps.  The sensor noise generator is compared with CPython's random.Random
directly.
"""
import ctypes
import math
import random
import subprocess

import pytest

from fmu_src.c_compiler import find_compiler
from fmu_src.fmi2_native.compiled_model import CompiledModel
from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.plant import compiled
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
from fmu_src.pneumatic_impedance.rest_state import rest_state
from harness.paper import scenarios

NATIVE = compiled.SOURCE_DIR

pytestmark = pytest.mark.skipif(not find_compiler(), reason="no C compiler here: the C plant model is not built")


@pytest.fixture(scope="module")
def step_library(tmp_path_factory):
    """The compiled step, to run the Python plant faster in the long cases."""
    return compiled.compile_library(tmp_path_factory.mktemp("plant_step"))


def bits(values: dict) -> dict:
    """Each value by its bits (so that -0.0 and 0.0 differ), ints as they are."""
    return {k: v.hex() if isinstance(v, float) else (type(v), v) for k, v in values.items()}


class Pair:
    """The Python plant and the C model, stepped alike; compared after every call."""

    def __init__(self, params, library=None):
        self.params = params
        self.py = PlantSimulator(params, library=library)
        assert self.py.step_path == ("python" if library is None else "compiled")
        self.c = CompiledModel("plant", params)
        self.calls = 0
        assert bits(self.c.calculated) == bits(self.py.calculated)
        self.same()

    def same(self):
        assert bits(self.c.outputs) == bits(self.py.outputs), self.calls
        assert self.c.messages == self.py.messages, self.calls

    def step(self, h, ua, ub, f_ext=0.0):
        """Step both; returns (discarded, message) of the failure both had, or None."""
        inputs = dict(u_valve_a=ua, u_valve_b=ub, f_ext=f_ext)
        failures = []
        for model in (self.py, self.c):
            try:
                model.advance(h, inputs)
                failures.append(None)
            except FloatingPointError as e:
                failures.append((True, str(e)))
            except ValueError as e:
                failures.append((False, str(e)))
        assert failures[0] == failures[1], self.calls
        self.calls += 1
        self.same()
        return failures[0]

    def feedthrough(self, f_ext, ua=5.0, ub=5.0):
        inputs = dict(u_valve_a=ua, u_valve_b=ub, f_ext=f_ext)
        assert bits(self.c.feedthrough(inputs)) == bits(self.py.feedthrough(inputs)), self.calls
        self.calls += 1


def commands(kind, rng, t):
    """Valve voltages (a, b) at time t for an input kind."""
    if kind == "steps":
        return ((9.0, 1.0), (1.0, 9.0), (5.0, 5.0), (6.5, 4.0))[int(t / 0.04) % 4]
    if kind == "sines":
        return 5.0 + 4.5 * math.sin(2 * math.pi * 7.0 * t), 5.0 - 3.0 * math.sin(2 * math.pi * 11.0 * t)
    return rng.uniform(0.0, 10.0), rng.uniform(0.0, 10.0)


def run(pair, kind, h, duration, seed=0, forces=False, feedthrough_every=0):
    rng = random.Random(seed)
    n = int(round(duration / h))
    for k in range(n):
        f_ext = rng.choice((0.0, 0.0, rng.uniform(-60.0, 60.0))) if forces else 0.0
        assert pair.step(h, *commands(kind, rng, k * h), f_ext) is None, pair.calls
        if feedthrough_every and k % feedthrough_every == 0:
            pair.feedthrough(f_ext + rng.uniform(-20.0, 20.0))
    return pair


# --- the generator ---------------------------------------------------------------------
RANDOM_C = r"""
#include "pyrandom.h"
__attribute__((visibility("default"))) void seed(PyRandom *g, unsigned long long s) { pyrandom_seed(g, s); }
__attribute__((visibility("default"))) double uniform(PyRandom *g) { return pyrandom_random(g); }
__attribute__((visibility("default"))) double gauss(PyRandom *g, double mu, double sigma)
{ return pyrandom_gauss(g, mu, sigma); }
__attribute__((visibility("default"))) int size(void) { return (int)sizeof(PyRandom); }
"""


class PyRandomC(ctypes.Structure):
    _fields_ = [("mt", ctypes.c_uint32 * 624), ("index", ctypes.c_int32), ("has_gauss_next", ctypes.c_int32),
                ("gauss_next", ctypes.c_double)]


@pytest.fixture(scope="module")
def generator(tmp_path_factory):
    folder = tmp_path_factory.mktemp("pyrandom")
    (folder / "r.c").write_text(RANDOM_C)
    out = folder / "r.so"
    subprocess.run([*find_compiler(), *compiled.CFLAGS, f"-I{NATIVE}", str(folder / "r.c"), "-o", str(out), "-lm"],
                   check=True)
    lib = ctypes.CDLL(str(out))
    lib.seed.argtypes = [ctypes.POINTER(PyRandomC), ctypes.c_ulonglong]
    lib.uniform.argtypes = [ctypes.POINTER(PyRandomC)]
    lib.uniform.restype = ctypes.c_double
    lib.gauss.argtypes = [ctypes.POINTER(PyRandomC), ctypes.c_double, ctypes.c_double]
    lib.gauss.restype = ctypes.c_double
    assert lib.size() == ctypes.sizeof(PyRandomC)
    return lib


@pytest.mark.parametrize("seed", [0, 1, 2, 42, 12345, 2**31 - 1, 2**32 - 1, 2**32 + 7, 2**63 + 12345])
def test_the_generator_is_cpythons_random_bit_for_bit(generator, seed):
    g, r = PyRandomC(), random.Random(seed)
    generator.seed(ctypes.byref(g), seed)
    version, internal, gauss_next = r.getstate()
    assert (list(g.mt), g.index, bool(g.has_gauss_next)) == (list(internal[:624]), internal[624], False)
    for i in range(700):                      # past a regeneration of the 624 words
        if i % 3:
            assert generator.gauss(ctypes.byref(g), 0.0, 3.5).hex() == r.gauss(0.0, 3.5).hex(), i
        else:
            assert generator.uniform(ctypes.byref(g)).hex() == r.random().hex(), i
    version, internal, gauss_next = r.getstate()
    assert (list(g.mt), g.index) == (list(internal[:624]), internal[624])
    assert (g.gauss_next if g.has_gauss_next else None) == gauss_next


# --- the model, case by case ---------------------------------------------------------------
REST = rest_state({}, 0.075)
CASES = {
    "default": ({}, "steps", 1e-3),
    "default_python_step": ({}, "sines", 1e-3),
    "noise_quantised_python_step": (dict(noise_on=True, quantization_on=True, noise_seed=11, wall_on=True,
                                         wall_position=0.08), "random", 1e-3),
    "faults_python_step": (dict(fault_supply_time=0.12, fault_valve_a_stuck_time=0.05, fault_x_freeze_time=0.15,
                                fault_x_spike_time=0.1, noise_on=True), "sines", 1e-3),
    "zero_friction": (dict(viscous_friction=0.0, coulomb_friction_pos=0.0, coulomb_friction_neg=0.0), "random", 1e-3),
    "wall_soft": (dict(wall_on=True, wall_position=0.09, wall_stiffness=1e4), "steps", 1e-3),
    "wall_default": (dict(wall_on=True, wall_position=0.08), "steps", 5e-4),
    "wall_stiff": (dict(wall_on=True, wall_position=0.08, wall_stiffness=1e8, wall_damping=0.0), "steps", 1e-3),
    "wall_off_position_set": (dict(wall_on=False, wall_position=0.08, wall_stiffness=1e8), "steps", 1e-3),
    "end_stops": (dict(end_stop_stiffness=1e5, end_stop_damping=10.0), "steps", 2e-3),
    "noise_seed_1": (dict(noise_on=True), "random", 1e-3),
    "noise_quantised_seed_7": (dict(noise_on=True, quantization_on=True, noise_seed=7), "sines", 1e-3),
    "noise_quantised_seed_max": (dict(noise_on=True, quantization_on=True, noise_seed=2**31 - 1), "random", 5e-3),
    "noise_seed_0_no_f_noise": (dict(noise_on=True, noise_seed=0, f_noise_std=0.0, wall_on=True,
                                     wall_position=0.08), "steps", 1e-3),
    "quantised_only": (dict(quantization_on=True, x_quantum=1e-3, p_quantum=5e3, f_quantum=1.0, wall_on=True,
                            wall_position=0.08), "steps", 1e-3),
    "fault_supply": (dict(fault_supply_time=0.05), "steps", 1e-3),
    "fault_valve_a_stuck": (dict(fault_valve_a_stuck_time=0.03), "sines", 1e-3),
    "fault_x_freeze": (dict(fault_x_freeze_time=0.04, noise_on=True), "steps", 1e-3),
    "fault_x_freeze_at_start": (dict(fault_x_freeze_time=0.0), "steps", 1e-3),
    "fault_x_spike": (dict(fault_x_spike_time=0.0305, fault_x_spike=-0.02), "steps", 1e-3),
    "fault_x_spike_at_start": (dict(fault_x_spike_time=0.0), "steps", 1e-3),
    "hysteresis": (dict(valve_hysteresis=0.05), "sines", 1e-3),
    "under_damped_spool": (dict(valve_damping=0.3, valve_frequency=200.0), "random", 1e-3),
    "critically_damped_spool": (dict(valve_damping=1.0), "steps", 1e-3),
    "over_damped_spool": (dict(valve_damping=3.0, valve_frequency=40.0), "steps", 1e-3),
    "rest_state_start": (REST, "steps", 1e-3),
    "moving_start": (dict(v0=0.3, x0=0.02, pa0=3e5, pb0=2e5), "sines", 1e-3),
    "moving_start_negative": (dict(v0=-0.5, x0=0.14), "steps", 1e-3),
    "other_gas": (dict(kappa=1.67, gas_r=2077.0, gas_temperature=350.0, flow_linear_ratio=0.99, bore=0.032,
                       rod_diameter=0.012, p_supply=8e5, r_exhaust=1.3, valve_leakage=0.0), "random", 1e-3),
    "short_steps": ({}, "random", 1e-4),
    "long_steps": ({}, "steps", 2e-2),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_c_model_is_the_python_plant_bit_for_bit(name, step_library):
    params, kind, h = CASES[name]
    library = None if name.endswith("python_step") or h >= 2e-3 else step_library
    pair = run(Pair(params, library), kind, h, 0.2, seed=len(name), forces="wall" not in name,
               feedthrough_every=3)
    if name == "end_stops":
        assert pair.py.state.n_events > 0
        assert min(pair.py.outputs["x"], 0.15 - pair.py.outputs["x"]) < 0.05
    if name.startswith("wall_") and name != "wall_off_position_set":
        assert pair.py.n_events > 0


def test_the_cases_reach_the_end_stops_and_the_wall(step_library):
    pair = Pair(dict(wall_on=True, wall_position=0.1, wall_stiffness=3e5), step_library)
    contact = 0.0
    for k in range(100):
        pair.step(1e-3, 10.0, 0.0)
        contact = max(contact, pair.c.outputs["f_contact"])
    assert contact > 10.0
    pair = Pair({}, step_library)
    x_max = 0.0
    for k in range(150):
        pair.step(2e-3, 10.0, 0.0)
        x_max = max(x_max, pair.c.outputs["x"])
    assert x_max > 0.15                                    # into the end stop
    for k in range(150):
        pair.step(2e-3, 0.0, 10.0)
    assert pair.c.outputs["x"] < 0.0


@pytest.mark.parametrize("pa0, pb0", [(101325.0, 101325.0), (3e5, 2e5), (1.2e5, 3e5)])
def test_a_start_exactly_on_the_edge_of_the_stick_band_is_the_same(pa0, pb0):
    """The applied force exactly the breakaway force (f_act == fs_pos, or -fs_neg): the piston
    sticks, and the break-away event function starts at -STICK_EDGE (+STICK_EDGE)."""
    f_act = PlantSimulator(dict(pa0=pa0, pb0=pb0), library=None).outputs["f_act"]
    side = "coulomb_friction_pos" if f_act > 0.0 else "coulomb_friction_neg"
    params = dict(pa0=pa0, pb0=pb0, breakaway_ratio=1.0, **{side: abs(f_act)})
    pair = Pair(params)
    assert pair.py.outputs["stuck"] == 1 and pair.py.model.mode_from_rest(f_act) == 0
    pair.step(1e-3, 5.0, 5.0)
    pair.feedthrough(0.0)
    run(pair, "steps", 1e-3, 0.05)


def test_bad_combinations_are_refused_alike():
    for params in (dict(x0=0.2), dict(x0=0.1, stroke=0.05), dict(pa0=1e7), dict(pb0=100.0),
                   dict(pb0=6.2e6), dict(rod_diameter=0.02), dict(rod_diameter=0.03), dict(p_supply=1e5),
                   dict(p_supply=101325.0)):
        with pytest.raises(ValueError) as py:
            PlantSimulator(params, library=None)
        with pytest.raises(ValueError) as c:
            CompiledModel("plant", params)
        assert str(c.value) == str(py.value), params


def test_steps_refused_and_discarded_alike():
    pair = Pair(dict(max_internal_steps=5))
    failed = pair.step(0.01, 5.0, 5.0)                                         # sure to run out: refused
    assert failed[0] and "internal steps of max_internal_step" in failed[1]
    for h in (0.0, -0.0, -1e-3, -1e-5, -2.5e-7, -1e20, -123456789012345.0, -1e16, -0.0001, math.nan,
              -math.inf):
        assert pair.step(h, 5.0, 5.0)[0] is False                              # a ValueError alike
    assert pair.step(1e-3, 9.0, 1.0) is None                                   # and goes on alike
    pair = Pair(dict(moving_mass=1e-3, viscous_friction=1e5, max_internal_steps=500))
    failed = None
    for _ in range(10):
        failed = pair.step(1e-3, 10.0, 0.0)
        if failed:
            break
    assert failed is not None and failed[0] and "budget ran out" in failed[1]
    assert pair.step(1e-5, 5.0, 5.0) is None                                   # rolled back alike
    pair = Pair(dict(p_supply=2e5, pa0=1.95e6, pb0=1.5e5, v0=-2.0, x0=0.05))
    assert pair.step(1e-3, 5.0, 5.0) is None
    before = pair.c.state_bytes()
    failed = pair.step(1e-3, 5.0, 5.0)
    assert failed[0] and "left the physical range" in failed[1]
    assert pair.c.state_bytes() == before


def test_retune_is_refused_alike():
    py, c = PlantSimulator({}, library=None), CompiledModel("plant", {})
    with pytest.raises(KeyError) as e:
        py.retune("bore", 0.02)
    with pytest.raises(ValueError, match="^bore: the plant has no tunable parameters$") as f:
        c.retune("bore", 0.02)
    assert str(f.value) == e.value.args[0]
    assert c.watched_inputs == py.watched_inputs == () and c.uses_host_time is py.uses_host_time is False


@pytest.mark.parametrize("params", [dict(noise_on=True, quantization_on=True, noise_seed=3, wall_on=True,
                                         wall_position=0.08, fault_x_freeze_time=0.05),
                                    dict(valve_hysteresis=0.03, fault_supply_time=0.04)])
def test_a_state_continues_identically_in_a_fresh_instance(params, step_library):
    pair = run(Pair(params, step_library), "random", 1e-3, 0.04, seed=5, forces=True, feedthrough_every=4)
    saved_c, saved_py = pair.c.get_state(), pair.py.get_state()
    fresh = Pair(params, step_library)
    fresh.c.set_state(saved_c)
    fresh.py.set_state(saved_py)
    fresh.same()
    for model in (pair, fresh):
        run(model, "random", 1e-3, 0.04, seed=9, forces=True, feedthrough_every=4)
    assert bits(fresh.c.outputs) == bits(pair.c.outputs) and fresh.c.state_bytes() == pair.c.state_bytes()


def random_params(seed):
    r = random.Random(seed)
    x0 = r.uniform(0.01, 0.14)
    params = dict(x0=x0, pa0=r.uniform(1.2e5, 5e5), pb0=r.uniform(1.2e5, 5e5), v0=r.choice((0.0, 0.0, 0.1, -0.1)),
                  wall_on=r.random() < 0.5, wall_position=x0 + r.uniform(0.002, 0.03),
                  wall_stiffness=r.choice((1e4, 3e5, 1e7)), valve_damping=(0.3, 0.7, 1.0, 1.5, 3.0)[seed % 5],
                  valve_frequency=r.choice((40.0, 95.0, 200.0)), valve_hysteresis=r.choice((0.0, 0.004, 0.05)),
                  noise_on=r.random() < 0.5, quantization_on=r.random() < 0.5, noise_seed=r.randrange(2**31),
                  coulomb_friction_pos=r.choice((0.0, 3.0)), viscous_friction=r.choice((0.0, 30.0)))
    for fault in ("fault_supply_time", "fault_valve_a_stuck_time", "fault_x_freeze_time", "fault_x_spike_time"):
        if r.random() < 0.25:
            params[fault] = r.uniform(0.0, 0.1)
    return r, params


@pytest.mark.parametrize("seed", range(12))
def test_seeded_random_cases_with_varying_steps_are_bit_identical(seed):
    r, params = random_params(seed)
    pair = Pair(params)
    t = 0.0
    while t < 0.15:
        h = r.choice((1e-4, 5e-4, 1e-3, 2e-3, 5e-3, 2e-2))
        ua, ub = r.choice(((10.0, 0.0), (0.0, 10.0), (r.uniform(0, 10), r.uniform(0, 10))))
        f_ext = r.choice((0.0, r.uniform(-80.0, 80.0)))
        assert pair.step(h, ua, ub, f_ext) is None
        if r.random() < 0.3:
            pair.feedthrough(f_ext + r.uniform(-30.0, 30.0), ua, ub)
        t += h


@pytest.mark.parametrize("scenario", ["CONTACT", "PRESSURE", "FREESPACE"])
def test_the_paper_scenarios_in_closed_loop_are_bit_identical(scenario, step_library):
    s = getattr(scenarios, scenario)
    pair = Pair({**s.plant_parameters(), "noise_on": True}, step_library)
    ctrl = ImpedanceController(s.controller_parameters())
    source = s.source()
    inputs = CONTROLLER_VARIABLES.defaults("input")
    h = 1e-3
    for i in range(int(round(min(s.duration, 1.0) / h))):
        o = pair.c.outputs
        inputs.update(source(i * h), x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"],
                      f_loadcell=o["f_loadcell"])
        c = ctrl.feedthrough(dict(inputs))
        assert pair.step(h, c["u_valve_a"], c["u_valve_b"]) is None
        ctrl.advance(h, dict(inputs))
    assert pair.py.n_events > 0


def test_a_quantisation_that_overflows_fails_alike():
    """round() of an infinity (a quantum of 5e-324): refused at the start, or after a step
    that succeeded (whose state both keep, with the last outputs)."""
    params = dict(quantization_on=True, p_quantum=5e-324, pa0=2e5)
    with pytest.raises(OverflowError) as py:
        PlantSimulator(params, library=None)
    with pytest.raises(ValueError) as c:
        CompiledModel("plant", params)
    assert str(c.value) == str(py.value) == "cannot convert float infinity to integer"
    params = dict(x0=0.0, quantization_on=True, x_quantum=5e-324)
    py, c = PlantSimulator(params, library=None), CompiledModel("plant", params)
    inputs = dict(u_valve_a=10.0, u_valve_b=0.0, f_ext=0.0)
    failed = 0
    for _ in range(40):
        outcomes = []
        for model, error in ((py, OverflowError), (c, ValueError)):
            try:
                model.advance(1e-3, inputs)
                outcomes.append(None)
            except error as e:
                outcomes.append(str(e))
        assert outcomes[0] == outcomes[1] and bits(c.outputs) == bits(py.outputs)
        failed += outcomes[0] is not None
    assert failed > 10
