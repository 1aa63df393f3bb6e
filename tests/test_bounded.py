"""Every call returns after bounded work, and nothing a host sends grows the FMU's memory.

Bound: a controller doStep runs at most ``MAX_SAMPLES_PER_STEP`` samples, a plant doStep at
most ``max_internal_steps`` internal steps (its declared maximum 1e6); a step beyond that is
refused at once with fmi2Discard and a message naming the step.  The tests count samples and
check the deterministic refusal; they never measure time."""
import itertools
import re
import math
import tracemalloc

import pytest

from fmu_src.pneumatic_impedance import fmi_adapter
from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.limits import MAX_SAMPLES_PER_STEP, WorkLimitExceeded
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
from harness.cosim.fmu_handle import CoSimulationError, FmuHandle

U = dict(x_meas=0.05, pa_meas=2.5e5, pb_meas=2.2e5, xd=0.06, xd_dot=0.0, xd_ddot=0.0, f_loadcell=0.0,
         pa_demand=2e5, pb_demand=2e5)


@pytest.mark.parametrize("h", [1e9, 1e30, 1e308, math.inf])
def test_a_huge_controller_step_is_refused_at_once_naming_the_step_and_changing_nothing(h):
    c = ImpedanceController()
    c.advance(1e-3, U)
    before = c.get_state()
    with pytest.raises(WorkLimitExceeded, match=rf"step of {re.escape(f'{h:g}')} s is .* samples of sample_period = "
                                                 rf"0.001 s; at most {MAX_SAMPLES_PER_STEP} per doStep"):
        c.advance(h, U)
    assert c.get_state() == before
    c.advance(1e-3, U)                       # and it goes on
    assert c.state.n_samples == 2


def test_at_the_smallest_sample_period_a_step_runs_its_samples_up_to_the_budget_and_no_more():
    ts = CONTROLLER_VARIABLES["sample_period"].min
    assert ts == 1e-5 and CONTROLLER_VARIABLES["sample_period"].closed_range()[0] == ts
    c = ImpedanceController({"sample_period": ts, "valve_compensation_frequency": 300.0})
    c.advance(1e-3, U)
    assert c.state.n_samples == 100                # 1 ms of 10 us samples, counted
    with pytest.raises(WorkLimitExceeded, match="at most 100000 per doStep"):
        c.advance(ts * (MAX_SAMPLES_PER_STEP + 2), U)
    assert c.state.n_samples == 100


@pytest.mark.parametrize("h", [1e3, 1e30, math.inf])
def test_a_huge_plant_step_is_refused_naming_the_step_not_a_stiff_plant(h):
    p = PlantSimulator()
    before = p.get_state()
    with pytest.raises(WorkLimitExceeded, match=rf"step of {re.escape(f'{h:g}')} s needs at least .* internal steps of "
                                                 r"max_internal_step = 0.001 s; at most max_internal_steps"):
        p.step(h, 6.0, 4.0)
    assert p.get_state() == before


def test_a_stiff_plant_runs_out_of_its_step_budget_and_says_it_is_stiff():
    p = PlantSimulator({"moving_mass": 1e-3, "viscous_friction": 1e5, "max_internal_steps": 500})
    with pytest.raises(FloatingPointError, match="budget ran out.*too stiff") as e:
        for k in range(5):
            p.step(1e-3, 10.0, 0.0)
    assert not isinstance(e.value, WorkLimitExceeded)      # the step itself is short enough


def test_the_declared_budget_of_internal_steps_is_bounded():
    assert PLANT_VARIABLES["max_internal_steps"].max == 1e6


def _stepping(fmus, role):
    h = FmuHandle(role, fmus[role])
    h.call("setup", h.fmu.setupExperiment, startTime=0.0)
    h.call("enter", h.fmu.enterInitializationMode)
    h.call("exit", h.fmu.exitInitializationMode)
    return h


@pytest.mark.fmu
@pytest.mark.native_runtime
@pytest.mark.parametrize("role, what", [("plant", "internal steps"), ("controller", "samples")])
def test_through_the_fmu_a_1e30_s_step_is_discarded_with_its_cause_and_the_fmu_goes_on(fmus, role, what):
    with _stepping(fmus, role) as h:
        with pytest.raises(CoSimulationError, match=rf"step of 1e\+30 s .*{what}") as e:
            h.step(0.0, 1e30)
        assert e.value.status == "discard" and "too stiff" not in str(e.value)
        h.step(0.0, 1e-3)                    # nothing changed: the FMU is still at t = 0


@pytest.mark.fmu
def test_the_reference_trajectory_takes_a_1e30_s_step_at_once(fmus):
    with _stepping(fmus, "reference") as h:
        h.step(0.0, 1e30)
        assert all(math.isfinite(v) for v in h.get(h.names("output")))


@pytest.mark.fmu
@pytest.mark.native_runtime
@pytest.mark.parametrize("role", ["reference", "plant", "controller"])
def test_a_step_must_start_at_the_fmus_time_whatever_its_size(fmus, role):
    """The tolerance is a fraction of the FMU's time, not of the step: doStep(t = 100 s,
    h = 1e12 s) on an FMU at t = 0 is refused."""
    with _stepping(fmus, role) as h:
        with pytest.raises(CoSimulationError, match="but the FMU is at t = 0 s") as e:
            h.step(100.0, 1e12)
        assert e.value.status == "error"


@pytest.mark.fmu
def test_a_master_that_adds_up_its_steps_stays_within_the_tolerance(fmus):
    with _stepping(fmus, "reference") as h:
        t = 0.0
        for k in range(1000):
            h.step(k * 1e-4, 1e-4)           # the FMU adds t + h, the master counts k h
            t += 1e-4
        h.step(t, 1e-4)                      # and the other way round


def test_the_plan_caches_drop_their_oldest_entry_beyond_their_size():
    cache = {}
    for k in range(3 * fmi_adapter.PLAN_CACHE_SIZE):
        fmi_adapter._remember(cache, (k,), k)
    assert len(cache) == fmi_adapter.PLAN_CACHE_SIZE
    assert min(cache) == (2 * fmi_adapter.PLAN_CACHE_SIZE,)     # the newest kept
    fmi_adapter._remember(cache, tuple(range(fmi_adapter.PLAN_CACHE_LENGTH + 1)), None)
    assert max(map(len, cache)) == 1                            # a long array is not kept


@pytest.mark.fmu
def test_ever_new_value_reference_arrays_do_not_grow_the_fmus_memory(fmus):
    """6,000 distinct arrays in fmi2GetReal and 1,500 in fmi2SetReal (2 to 400 long): the
    traced memory of this process (the FMU's Python runs in it) grows by less than 1 MB;
    unbounded, they grew by 4 MB here: the plans took about 0.7 kB an array of four (37 MB for 50,000)."""
    with _stepping(fmus, "plant") as h:
        reals = [v.valueReference for v in h.md.modelVariables if v.type == "Real"
                 and v.causality in ("output", "calculatedParameter")]
        inputs = [h.vr(n) for n in ("u_valve_a", "u_valve_b", "f_ext")]
        arrays = itertools.permutations(reals, 4)
        get_real, set_real = h.fmu.getReal, h.fmu.setReal
        for _ in range(2 * fmi_adapter.PLAN_CACHE_SIZE):        # caches full
            get_real(list(next(arrays)))
        tracemalloc.start()
        try:
            start = tracemalloc.get_traced_memory()[0]
            for k in range(6_000):
                get_real(list(next(arrays)))
                if k % 4 == 0:
                    set_real([inputs[k % 3], inputs[(k + 1) % 3]] * (1 + k // 4 % 200), [5.0, 5.0] * (1 + k // 4 % 200))
            grown = tracemalloc.get_traced_memory()[0] - start
        finally:
            tracemalloc.stop()
        assert grown < 1_000_000, grown
