"""The controller's C (``controller/native/``) gives the Python controller's results bit for bit.

The Python ``ImpedanceController`` and ``CompiledModel("controller", ...)`` run side by side
with the same inputs, and after every call their outputs must be equal bit for bit (the
floats' bytes), their messages equal, and a refusal the same refusal with the same text:

- in closed loop with the Python plant on the paper's scenarios (Fig. 4 pressure mode,
  Fig. 5 free space, Figs. 6-8 contact), on corners of the envelope and with the plant's
  sensor faults (the monitor's trips);
- on seeded random cases: parameter sets anywhere in the declared ranges, inputs with
  NaN, infinities and readings out of range, all three modes, communication steps on and
  off the sample grid, both settings of computational_delay with feedthrough calls (and
  their redo) interleaved, retunes, and states taken from one C instance continued in a
  fresh one;
- on every refusal (a step not positive, too many samples, inconsistent parameters, a
  parameter that is not tunable).

The C library's variable table must equal the declarations.  A change to either side
without the other fails here.
"""
import ctypes
import math
import random
import struct

import pytest

from fmu_src.c_compiler import find_compiler
from fmu_src.fmi2_native.compiled_model import CompiledModel, NmVariable, compile_direct
from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController, TUNABLE
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
from harness.paper.scenarios import CONTACT, FREESPACE, PAPER_SETS, PRESSURE

INPUTS = CONTROLLER_VARIABLES.names("input")
PARAMETERS = [v for v in CONTROLLER_VARIABLES if v.causality == "parameter"]


@pytest.fixture(scope="module")
def library():
    if not find_compiler():
        pytest.skip("no C compiler here: the controller's C cannot be built")
    return compile_direct("controller")


def bits(outputs: dict, nan_sign: bool = True) -> dict:
    """The outputs with every float as its bytes: -0.0 is not 0.0, NaN equals only its own bits
    (with ``nan_sign`` false, any NaN equals any NaN)."""
    return {k: (type(v), b"nan" if not nan_sign and v != v else struct.pack("<d", v) if isinstance(v, float) else v)
            for k, v in outputs.items()}


def raised(call, *args):
    """What the call raised, as (kind, text) the C driver can raise too (FloatingPointError
    for a discarded step, ValueError for any other refusal), or None."""
    try:
        call(*args)
    except FloatingPointError as e:
        return FloatingPointError, str(e)
    except (ValueError, KeyError, ArithmeticError) as e:
        return ValueError, e.args[0] if e.args else str(e)
    return None


class Twins:
    """The Python controller and the C one for the same parameters, called alike; each call compared."""

    def __init__(self, library, params, nan_sign=True):
        self.params = params
        self.nan_sign = nan_sign
        self.py = ImpedanceController(dict(params))
        self.c = CompiledModel("controller", dict(params), library=library)
        self.calls = 0
        self.log = []
        """every message so far"""
        assert self.c.watched_inputs == self.py.watched_inputs
        assert self.c.calculated == self.py.calculated == {}
        self.same()

    def same(self, *others):
        want = bits(self.py.outputs, self.nan_sign)
        for c in (self.c, *others):
            assert bits(c.outputs, self.nan_sign) == want, (self.calls, self.py.outputs, c.outputs)

    def messages(self, *others):
        """Both models' messages since the last call (taken, as the FMU adapter takes them)."""
        want = list(self.py.messages)
        del self.py.messages[:]
        for c in (self.c, *others):
            got = list(c.messages)
            del c.messages[:]
            assert got == want, self.calls
        self.log += want
        return want

    def advance(self, h, inputs, *others):
        """Both (and ``others``, C instances) advanced; returns what they raised (the same), or None."""
        self.calls += 1
        want = raised(self.py.advance, h, dict(inputs))
        for c in (self.c, *others):
            assert raised(c.advance, h, dict(inputs)) == want, self.calls
        self.same(*others)
        self.messages(*others)
        return want

    def feedthrough(self, inputs, *others):
        self.calls += 1
        want = raised(self.py.feedthrough, dict(inputs))
        for c in (self.c, *others):
            assert raised(c.feedthrough, dict(inputs)) == want, self.calls
        assert want is None
        self.same(*others)

    def retune(self, name, value, *others):
        self.calls += 1
        want = raised(self.py.retune, name, value)
        for c in (self.c, *others):
            assert raised(c.retune, name, value) == want, self.calls
        return want


def closed_loop(twins, scenario, duration, plant=None, h=1e-3):
    """The scenario's loop as a Gauss-Seidel master runs it (outputs read before the step),
    the controllers fed by the Python plant, which the Python controller drives."""
    sim = PlantSimulator({**scenario.plant_parameters(), **(plant or {})}, library=None)
    source = scenario.source()
    inputs = CONTROLLER_VARIABLES.defaults("input")
    seen = {"saturated": 0, "fault": 0, "messages": []}
    for i in range(int(round(duration / h))):
        o = sim.outputs
        inputs.update(source(i * h), x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"],
                      f_loadcell=o["f_loadcell"])
        twins.feedthrough(inputs)
        command = twins.py.outputs
        sim.step(h, command["u_valve_a"], command["u_valve_b"])
        assert twins.advance(h, inputs) is None
        seen["saturated"] += twins.py.outputs["force_saturated"] != 0
        seen["fault"] = max(seen["fault"], twins.py.outputs["fault"])
    seen["messages"] = twins.log
    return seen


PAPER = [("fig4_pressure", PRESSURE, {}), ("fig5_freespace", FREESPACE, {}),
         *((f"{fig}_contact", CONTACT.with_impedance(**PAPER_SETS[fig]), {}) for fig in ("fig6", "fig7", "fig8"))]


@pytest.mark.parametrize("delay", [True, False], ids=["delay", "feedthrough"])
@pytest.mark.parametrize("name,scenario,extra", PAPER, ids=[p[0] for p in PAPER])
def test_the_paper_scenarios_in_closed_loop_are_bit_identical(library, name, scenario, extra, delay):
    params = {**scenario.controller_parameters(), "computational_delay": delay}
    closed_loop(Twins(library, params), scenario, 1.2, plant={"noise_on": True, "quantization_on": True})


CORNERS = {
    "light_soft": (dict(m=0.05, b=20.0, k=50.0), {}),
    "heavy_stiff": (dict(m=20.0, b=4000.0, k=1e5), {}),
    "stiff_wall": (dict(m=1.0, b=400.0, k=1600.0), dict(wall_stiffness=1e7)),
    "soft_wall": (dict(m=1.0, b=400.0, k=1600.0), dict(wall_stiffness=1e3)),
    "no_friction": (dict(fc_pos_est=0.0, fc_neg_est=0.0, viscous_est=0.0),
                    dict(coulomb_friction_pos=0.0, coulomb_friction_neg=0.0)),
    "paper_as_printed": (dict(reference_model=False, valve_compensation=False, pressure_observer_cutoff=0.0,
                              m=0.5, b=200.0, k=800.0), {}),
    "loadcell": (dict(mode=3), {}),
    "saturating": (dict(m=0.2, b=50.0, k=2e5, psum=1.2e6), dict(wall_position=0.022)),
    "oscillation_vents": (dict(reference_model=False, m=2.0, b=800.0, k=3200.0, valve_compensation=False,
                               vent_on_oscillation=True), {}),
    "frozen_sensor": (dict(frozen_timeout=0.005, frozen_motion=2e-4), dict(fault_x_freeze_time=0.6)),
    "x_spike": ({}, dict(fault_x_spike_time=0.7, fault_x_spike=0.5)),
    "stuck_valve": (dict(tracking_fault_pressure=5e3, tracking_fault_timeout=0.005),
                    dict(fault_valve_a_stuck_time=0.6)),
    "lost_supply": ({}, dict(fault_supply_time=0.4)),
}


@pytest.mark.parametrize("corner", list(CORNERS))
def test_envelope_corners_and_sensor_faults_in_closed_loop_are_bit_identical(library, corner):
    controller, plant = CORNERS[corner]
    scenario = CONTACT.with_settings(controller=controller)
    seen = closed_loop(Twins(library, scenario.controller_parameters()), scenario, 1.2,
                       plant={"noise_on": True, **plant})
    if corner in ("x_spike", "stuck_valve", "lost_supply"):
        assert seen["fault"] in (2, 4), seen["messages"]


def test_the_closed_loops_reach_the_monitor_and_the_saturation(library):
    """The corners above do what they are there for: a trip, a saturation (with its messages)."""
    controller, plant = CORNERS["saturating"]
    scenario = CONTACT.with_settings(controller=controller)
    seen = closed_loop(Twins(library, scenario.controller_parameters()), scenario, 1.2, plant=plant)
    assert seen["saturated"] > 0 and any("saturates" in m for m in seen["messages"])


@pytest.mark.parametrize("alive", [True, False])
def test_a_frozen_position_trips_alike(library, alive):
    """x frozen while xd ramps, the pressures changing (a force short of friction) or frozen too."""
    twins = Twins(library, dict(mode=2, frozen_timeout=0.05))
    inputs = CONTROLLER_VARIABLES.defaults("input")
    for k in range(200):
        inputs = dict(inputs, xd=0.075 + 1e-4 * k, pa_meas=2e5 + (k % 3 if alive else 0), pb_meas=2.7e5)
        twins.feedthrough(inputs)
        twins.advance(1e-3, inputs)
    assert twins.py.outputs["fault"] == 3
    assert ("not pressing beyond friction" if alive else "pressure readings frozen too") in twins.log[-1]


# --- seeded random cases --------------------------------------------------------------------

def random_value(r: random.Random, v):
    """A value of ``v`` anywhere in its declared range (log-uniform over wide positive ranges)."""
    if v.type == "Boolean":
        return r.random() < 0.5
    lo, hi = v.closed_range()
    if v.type == "Integer":
        return r.randint(int(lo), int(hi))
    if r.random() < 0.1:
        return r.choice((lo, hi))
    if lo > 0.0 and hi / lo > 100.0:
        return math.exp(r.uniform(math.log(lo), math.log(hi)))
    if lo == 0.0 and hi > 100.0 * (v.start or 1.0) and r.random() < 0.7:
        return min(hi, (v.start or 1.0) * math.exp(r.uniform(-5.0, 5.0)))
    return r.uniform(lo, hi)


def random_parameters(r: random.Random, share: float):
    """The defaults with about ``share`` of the parameters drawn anywhere in their ranges."""
    params = {v.name: random_value(r, v) for v in PARAMETERS if r.random() < share}
    params.setdefault("mode", r.randint(1, 3))
    params.setdefault("computational_delay", r.random() < 0.5)
    return params


def random_inputs(r: random.Random, params: dict, base: dict, wild: float, anything: bool = False) -> dict:
    """Inputs near a plausible operating point, with values at the edges now and then (share
    ``wild``): any value at all of the inputs the monitor watches (NaN, infinities, readings
    out of range), the ends of the declared range of the others (the FMI layer refuses
    values beyond them); with ``anything``, any value of any input."""
    p = CONTROLLER_VARIABLES.checked(params, "parameter")
    u = dict(base)
    u["x_meas"] = min(max(u["x_meas"] + r.gauss(0.0, 2e-3), -0.01), p["stroke"] + 0.01)
    for name in ("pa_meas", "pb_meas", "pa_demand", "pb_demand"):
        u[name] = min(max(u[name] + r.gauss(0.0, 2e4), 0.3 * p["p_atm"]), 1.3 * p["p_supply"])
    u["xd"] = min(max(u["xd"] + r.gauss(0.0, 1e-3), -1.0), 11.0)
    u["xd_dot"] = r.choice((0.0, r.gauss(0.0, 0.1)))
    u["xd_ddot"] = r.choice((0.0, r.gauss(0.0, 5.0)))
    u["f_loadcell"] = r.choice((0.0, abs(r.gauss(0.0, 20.0))))
    if r.random() < wild:
        watched = ("x_meas", "pa_meas", "pb_meas") if p["monitor_on"] else ()
        name = r.choice(INPUTS if anything else (watched + tuple(INPUTS)) if watched else INPUTS)
        if anything or name in watched:
            u[name] = r.choice((math.nan, math.inf, -math.inf, 1e7, -1.0, 0.0, -0.0, 5e-324, 1e300))
        else:
            u[name] = r.choice(CONTROLLER_VARIABLES[name].closed_range())
    return u


def step_sizes(ts: float):
    return (ts, ts, ts, 0.5 * ts, 0.25 * ts, 2.0 * ts, 3.0 * ts, 0.7 * ts, 1.3 * ts, ts * (1.0 + 1e-7),
            ts * (1.0 - 3e-7), 0.1 * ts, 1.0 / 3.0 * ts, 10.0 * ts)


def run_random_case(library, seed: int, n_calls: int, anything: bool = False):
    r = random.Random(seed)
    params = random_parameters(r, share=0.5 if seed % 3 else 0.15)
    if seed % 4 == 0:
        params["monitor_on"] = False
    try:
        ImpedanceController(dict(params))
    except ValueError as e:       # refused alike (check_combination and the controller's own)
        with pytest.raises(ValueError) as c_error:
            CompiledModel("controller", dict(params), library=library)
        assert str(c_error.value) == e.args[0]
        return "refused"
    twins = Twins(library, params, nan_sign=not anything)
    ts = twins.py.ts
    steps = step_sizes(ts)
    inputs = CONTROLLER_VARIABLES.defaults("input")
    wild = 0.01 if seed % 2 else 0.002
    fresh = None
    for k in range(n_calls):
        inputs = random_inputs(r, params, inputs, wild, anything)
        action = r.random()
        others = (fresh,) if fresh is not None else ()
        if action < 0.3:
            twins.feedthrough(inputs, *others)
            if r.random() < 0.1:          # a retune between the outputs read and the step
                name = r.choice(TUNABLE)
                assert twins.retune(name, random_value(r, CONTROLLER_VARIABLES[name]), *others) is None
            if r.random() < 0.5:          # the inputs change after the outputs were read: a redo
                inputs = random_inputs(r, params, inputs, wild, anything)
                if r.random() < 0.5:
                    twins.feedthrough(inputs, *others)
        elif action < 0.33:
            name = r.choice(TUNABLE)
            assert twins.retune(name, random_value(r, CONTROLLER_VARIABLES[name]), *others) is None
        elif action < 0.34 and fresh is None:
            # the state of the C instance continues in a fresh one
            fresh = CompiledModel("controller", dict(params), library=library)
            fresh.set_state(twins.c.get_state())
            continue
        h = r.choice(steps) if r.random() < 0.95 else r.uniform(0.01 * ts, 5.0 * ts)
        assert twins.advance(h, inputs, *others) is None, k
    return twins


@pytest.mark.parametrize("seed", range(40))
def test_seeded_random_cases_are_bit_identical(library, seed):
    run_random_case(library, seed, 400)


@pytest.mark.parametrize("seed", range(100, 110))
def test_values_the_fmi_layer_refuses_give_the_same_results_but_for_the_sign_of_nan(library, seed):
    """NaN and infinities in any input (the FMI layer refuses them but for the monitor's
    inputs): the same results, but that a NaN's sign may differ.  Where a NaN of one sign
    (an input's) meets one of the other (inf - inf gives -NaN on x86-64) in a sum or a
    product, the result is the first operand's, and the C compiler may swap the operands
    of + and * (both compilers may: CPython's binary operations are C too)."""
    run_random_case(library, seed, 400, anything=True)


def test_the_random_cases_reach_every_mode_trip_and_refusal(library):
    """The random cases above are not all alike: every mode, both delays, trips of the
    monitor, saturations, redone samples and refused parameter sets among them."""
    modes, delays, faults, saturated, refused = set(), set(), set(), 0, 0
    for seed in range(40):
        twins = run_random_case(library, seed, 150)
        if twins == "refused":
            refused += 1
            continue
        modes.add(twins.py.mode)
        delays.add(twins.py.delayed)
        faults.add(twins.py.outputs["fault"])
        saturated += twins.py.state.saturation_reported
    assert modes == {1, 2, 3} and delays == {True, False}
    assert len(faults) >= 3 and saturated > 0 and refused > 0


def test_a_state_moves_between_c_instances_mid_instant(library):
    """A state taken between a feedthrough and its step (a sample waiting to be redone)
    continues alike in a fresh instance, through the redo."""
    params = dict(computational_delay=False)
    twins = Twins(library, params)
    inputs = CONTROLLER_VARIABLES.defaults("input")
    for k in range(30):
        twins.feedthrough(inputs)
        twins.advance(1e-3, inputs)
    twins.feedthrough(inputs)
    fresh = CompiledModel("controller", params, library=library)
    fresh.set_state(twins.c.get_state())
    inputs = dict(inputs, x_meas=0.076, pa_meas=2e5)
    twins.feedthrough(inputs, fresh)
    for k in range(30):
        inputs = dict(inputs, x_meas=inputs["x_meas"] + 1e-4)
        twins.feedthrough(inputs, fresh)
        twins.advance(5e-4, dict(inputs, pb_meas=1.5e5 + k), fresh)


@pytest.mark.parametrize("name", TUNABLE)
def test_a_retune_between_a_feedthrough_and_its_redo_stays(library, name):
    """Each tunable parameter retuned between the outputs read and the inputs changed: the
    redone sample takes the new value, in both."""
    twins = Twins(library, dict(computational_delay=False))
    inputs = CONTROLLER_VARIABLES.defaults("input")
    var = CONTROLLER_VARIABLES[name]
    for k in range(40):
        inputs = dict(inputs, xd=0.075 + 2e-4 * k, xd_dot=0.2, x_meas=0.075 + 1e-4 * k)
        twins.feedthrough(inputs)
        if k % 10 == 5:
            assert twins.retune(name, var.start * (1.5 if k % 20 == 5 else 0.5)) is None
        twins.advance(1e-3, dict(inputs, pa_meas=1.9e5 + 1e3 * k))


def test_a_redone_sample_takes_back_its_messages(library):
    """A feedthrough on a NaN reading trips the monitor (its message queued); the inputs then
    change to a plausible reading: the redone sample does not trip, and the message goes."""
    twins = Twins(library, dict(computational_delay=False))
    inputs = CONTROLLER_VARIABLES.defaults("input")
    for k in range(5):
        twins.feedthrough(inputs)
        twins.advance(1e-3, inputs)
    twins.feedthrough(dict(inputs, x_meas=math.nan))
    assert twins.py.outputs["fault"] == 1 and len(twins.py.messages) == 1
    twins.advance(1e-3, inputs)
    assert twins.py.outputs["fault"] == 0 and not [m for m in twins.log if "implausible" in m]
    assert "set after its outputs had been read" in twins.log[-1]     # a late input, reported
    twins.feedthrough(dict(inputs, x_meas=math.inf))
    twins.advance(1e-3, dict(inputs, x_meas=math.inf))
    assert twins.py.outputs["fault"] == 1 and "x_meas = inf" in twins.log[-1]


@pytest.mark.parametrize("delay", [True, False])
def test_the_timing_messages_are_the_same(library, delay):
    """Long, off-grid and late-input steps: the same messages, once each."""
    twins = Twins(library, dict(computational_delay=delay, mode=2))
    inputs = CONTROLLER_VARIABLES.defaults("input")
    for k, h in enumerate((1e-3, 1e-3, 0.7e-3, 1.3e-3, 0.5e-3, 0.5e-3, 2e-3, 3e-3, 1e-3, 1e-3)):
        twins.feedthrough(inputs)
        inputs = dict(inputs, pa_meas=1.5e5 + 1e3 * k)
        twins.advance(h, inputs)
    for k in range(5):
        twins.feedthrough(inputs)
        inputs = dict(inputs, pa_meas=2e5 + 1e3 * k)
        twins.advance(1e-3, inputs)
    assert twins.py.state.off_grid_reported and twins.py.state.long_step_reported
    if not delay:
        assert twins.py.state.late_inputs_reported


# --- refusals -------------------------------------------------------------------------------

@pytest.mark.parametrize("h", [0.0, -0.0, -1e-3, -1e-20, math.nan, -math.inf, 1e-3 * 100_001, math.inf,
                               5e-324, 123.456, 1e-300])
def test_a_refused_step_is_refused_alike(library, h):
    for params in (dict(), dict(computational_delay=False), dict(sample_period=1.0, valve_compensation=False)):
        twins = Twins(library, params)
        inputs = CONTROLLER_VARIABLES.defaults("input")
        twins.advance(0.4e-3, inputs)
        twins.feedthrough(inputs)
        error = twins.advance(h, inputs)
        if not h > 0.0 or h / twins.py.ts > 100_000:
            assert error is not None
        elif h != 5e-324:
            assert error is None
        twins.advance(1e-3, inputs)        # and both go on alike
        twins.feedthrough(inputs)


def test_a_step_not_positive_is_named_as_python_writes_it(library):
    """The refusal's text has the step as repr() gives it (C's py_repr): the shortest digits
    that read back, positional or with an exponent where Python chooses so."""
    r = random.Random(7)
    values = [-1e-4, -1e-5, -1e16, -1e15, -123456789012345678.0, -0.1, -1.0, -2.5e-308, -5e-324,
              -1.7976931348623157e308, -100.0, -12345.678]
    values += [-r.uniform(1.0, 10.0) * 10.0 ** r.randint(-330, 308) for _ in range(300)]
    values += [-float(r.randint(1, 10**6)) for _ in range(50)]
    twins = Twins(library, {})
    inputs = CONTROLLER_VARIABLES.defaults("input")
    for h in values:
        assert twins.advance(h, inputs) == (ValueError, f"communication step {h!r} s must be positive")


def test_a_step_too_short_to_count_its_samples_fails_alike_and_both_go_on(library):
    """5e-324 s: the sample period over it is infinite, round() of it Python's OverflowError,
    after the instant's sample ran (not rolled back, in neither)."""
    for delay in (True, False):
        twins = Twins(library, dict(computational_delay=delay))
        inputs = CONTROLLER_VARIABLES.defaults("input")
        error = twins.advance(5e-324, inputs)
        assert error == (ValueError, "cannot convert float infinity to integer")
        for k in range(5):
            twins.feedthrough(inputs)
            twins.advance(1e-3, dict(inputs, pa_meas=2e5 + k))


@pytest.mark.parametrize("change", [
    dict(p_supply=1e5, p_atm=1.2e5), dict(p_supply=1e5, p_atm=1e5), dict(rod_diameter=0.02, bore=0.02),
    dict(rod_diameter=0.5, bore=0.01), dict(valve_compensation_frequency=600.0, sample_period=1e-3),
    dict(valve_compensation_frequency=50.0, sample_period=0.01),
    dict(valve_compensation_frequency=50.0, sample_period=0.01, valve_compensation=False)])
def test_inconsistent_parameters_are_refused_alike(library, change):
    try:
        ImpedanceController(dict(change))
    except ValueError as e:
        with pytest.raises(ValueError) as c_error:
            CompiledModel("controller", dict(change), library=library)
        assert str(c_error.value) == e.args[0]
    else:
        Twins(library, change)


@pytest.mark.parametrize("name", ["mass_est", "lam", "mode", "sample_period"])
def test_retuning_a_fixed_parameter_is_refused_alike(library, name):
    twins = Twins(library, {})
    error = twins.retune(name, CONTROLLER_VARIABLES[name].start)
    assert error is not None and "is not tunable; tunable: m, b, k, psum" in error[1]


def test_the_c_variable_table_is_the_declarations(library):
    lib = ctypes.CDLL(str(library))
    lib.nm_variables.restype = ctypes.POINTER(NmVariable)
    n = lib.nm_n_variables()
    table = lib.nm_variables()
    types = {"Real": 0, "Integer": 1, "Boolean": 2}
    causalities = {"parameter": 0, "calculatedParameter": 1, "input": 2, "output": 3}
    variabilities = {"fixed": 0, "tunable": 1, "discrete": 2, "continuous": 3}
    got = [(e.name.decode(), e.type, e.causality, e.variability, e.min, e.max, e.start, e.unit.decode(),
            e.range_text.decode()) for e in table[:n]]
    want = [(v.name, types[v.type], causalities[v.causality], variabilities[v.fmi_variability],
             *v.closed_range(), 0.0 if v.start is None else float(v.start), v.unit, v.range_text())
            for v in CONTROLLER_VARIABLES]
    assert got == want
