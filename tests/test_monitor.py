"""The monitor diagnoses right: a stall the pressures explain is no frozen sensor, a
saturated demand is saturation, a sustained valve oscillation is noticed; and the
controller's timing warnings fire where the timing is what they say."""
import math
import random

import pytest

from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.monitor import FROZEN, OK, OSCILLATION, MeasurementMonitor
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.cylinder import Cylinder

DEFAULTS = CONTROLLER_VARIABLES.checked({}, "parameter")
CYL = Cylinder.from_parameters(DEFAULTS)
PATM = DEFAULTS["p_atm"]
CENTRE = {"u_valve_a": 5.0, "u_valve_b": 5.0, "force_saturated": 0}


def _pressures(force, k=0, pb=2e5):
    """Chamber pressures whose actuator force (18) is ``force``, slightly different at each k
    (a live acquisition)."""
    pb = pb + 10.0 * (k % 7)
    return (force + pb * CYL.area_b + PATM * CYL.area_rod) / CYL.area_a, pb


def _stall(monitor, force, samples=1500, saturation=0, alive=True, speed=0.01):
    """x frozen at 50 mm while xd ramps at ``speed``, pressures giving ``force``; the fault code."""
    for k in range(samples):
        pa, pb = _pressures(force, k if alive else 0)
        u = dict(x_meas=0.05, pa_meas=pa, pb_meas=pb, xd=0.05 + speed * 1e-3 * k, xd_dot=speed)
        code = monitor.check(u, dict(CENTRE, force_saturated=saturation))
        if code:
            return code
    return OK


@pytest.mark.parametrize("speed", [0.01, -0.01])
def test_a_piston_pressed_against_an_obstacle_is_not_a_frozen_sensor(speed):
    """1.5 s of 10 mm/s reference motion into a stall, the pressures pressing 6 N that way
    by 3 N more than the friction the controller assumes in that direction: no trip."""
    beyond = {1: DEFAULTS["fc_pos_est"], -1: DEFAULTS["fc_neg_est"]}[1 if speed > 0 else -1] + 3.0
    assert _stall(MeasurementMonitor(DEFAULTS), math.copysign(beyond, speed), speed=speed) == OK


def test_a_stall_the_pressures_do_not_explain_is_a_frozen_sensor():
    m = MeasurementMonitor(DEFAULTS)
    assert _stall(m, 1.0) == FROZEN                              # 1 N: less than friction
    assert "not pressing beyond friction" in m.message and "x_meas" in m.message
    m = MeasurementMonitor(DEFAULTS)
    assert _stall(m, -20.0) == FROZEN                            # pressing against the travel
    m = MeasurementMonitor(DEFAULTS)
    assert _stall(m, 20.0, speed=-0.01) == FROZEN


def test_frozen_pressures_explain_nothing():
    """The same pressing force, but every reading bit-identical: a dead acquisition."""
    m = MeasurementMonitor(DEFAULTS)
    assert _stall(m, 20.0, alive=False) == FROZEN
    assert "pressure readings frozen too" in m.message


def test_a_stall_while_the_force_demand_saturates_that_way_is_saturation_not_a_frozen_sensor():
    assert _stall(MeasurementMonitor(DEFAULTS), 1.0, saturation=1) == OK
    assert _stall(MeasurementMonitor(DEFAULTS), 1.0, saturation=-1) == FROZEN   # saturated the other way


def test_the_controller_passes_the_last_outputs_and_a_frozen_reading_without_force_still_trips():
    """Plain controller, x and pressures held (the acquisition dead), reference ramping: trips
    as frozen after frozen_timeout, with the reason in its one warning."""
    c = ImpedanceController({"tracking_fault_timeout": 1e3})
    u = dict(CONTROLLER_VARIABLES.defaults("input"), x_meas=0.05, pa_meas=2e5, pb_meas=2e5)
    for k in range(1000):
        c.sample(dict(u, xd=0.05 + 0.03e-3 * k, xd_dot=0.03))
    assert c.outputs["fault"] == FROZEN
    assert [m for m in c.messages if "frozen" in m] == c.messages[-1:] and "frozen too" in c.messages[-1]


# --- valve oscillation -----------------------------------------------------------------------
def _commands(monitor, values_a, values_b=None):
    """Feed command pairs; the first fault code or OK."""
    for i, ua in enumerate(values_a):
        ub = 5.0 if values_b is None else values_b[i]
        u = dict(x_meas=0.05 + 1e-6 * i, pa_meas=2e5, pb_meas=2e5, xd=0.05, xd_dot=0.0)
        code = monitor.check(u, dict(CENTRE, u_valve_a=ua, u_valve_b=ub))
        if code:
            return code
    return OK


def _square(volts_lo, volts_hi, hz, seconds, ts=1e-3):
    return [volts_hi if math.sin(2 * math.pi * hz * k * ts) >= 0 else volts_lo for k in range(int(seconds / ts))]


def test_a_sustained_large_valve_oscillation_is_warned_once():
    m = MeasurementMonitor(DEFAULTS)
    assert _commands(m, _square(1.0, 9.0, 25.0, 0.5) * 2) == OK
    assert len(m.messages) == 1 and "u_valve_a" in m.messages[0] and "oscillation" in m.messages[0]
    assert "\n" not in m.messages[0]


def test_with_vent_on_oscillation_it_trips_the_monitor_with_its_own_code():
    m = MeasurementMonitor(dict(DEFAULTS, vent_on_oscillation=True))
    assert _commands(m, [5.0] * 500, _square(0.5, 9.5, 30.0, 0.5)) == OSCILLATION
    assert m.fault == OSCILLATION and "valve commands oscillating" in m.message and m.messages == []
    assert CONTROLLER_VARIABLES["fault"].max >= OSCILLATION


@pytest.mark.parametrize("commands", [
    _square(1.0, 9.0, 25.0, 0.1),                       # 0.1 s only: a transient
    _square(3.5, 6.5, 25.0, 1.0),                       # 3 V peak to peak: small
    _square(1.0, 9.0, 2.0, 3.0),                        # 2 Hz: slower than 1 / oscillation_time
    [random.Random(1).uniform(0.0, 10.0) for _ in range(3000)],   # sample-to-sample chatter
    [5.0] * 300 + [9.5] * 300 + [0.5] * 300 + [5.0] * 300,        # steps
])
def test_transients_small_or_slow_swings_and_chatter_are_no_oscillation(commands):
    m = MeasurementMonitor(DEFAULTS)
    assert _commands(m, commands) == OK and m.messages == []


def test_the_oscillation_state_is_part_of_the_controller_state():
    m = MeasurementMonitor(DEFAULTS)
    _commands(m, _square(1.0, 9.0, 25.0, 0.15))
    copy = MeasurementMonitor(DEFAULTS)
    copy.set_state(m.get_state())
    rest = _square(1.0, 9.0, 25.0, 0.3)
    _commands(m, rest)
    _commands(copy, rest)
    assert m.messages == copy.messages and len(m.messages) == 1


# --- timing warnings ----------------------------------------------------------------------------
def _inputs(k):
    return dict(CONTROLLER_VARIABLES.defaults("input"), x_meas=0.05 + 1e-5 * k, pa_meas=2e5 + 50.0 * k,
                pb_meas=2e5, xd=0.05)


def _run(h, steps=40, jacobi=False, **params):
    """A master with communication step ``h``: Gauss-Seidel (inputs set, then outputs read) or
    Jacobi (outputs read with the inputs of the last point, then the new inputs set)."""
    c = ImpedanceController(params)
    u = _inputs(0)
    for k in range(steps):
        if jacobi:
            c.output_at(u)
            u = _inputs(k + 1)
        else:
            u = _inputs(k + 1)
            c.output_at(u)
        c.advance(h, u)
    return c.messages


@pytest.mark.parametrize("h", [0.7e-3, 0.8e-3, 0.9e-3, 0.4e-3, 1.5e-3])
def test_a_step_neither_multiple_nor_divisor_of_the_sample_is_warned_once_saying_what_the_loop_does(h):
    off = [m for m in _run(h) if "neither a whole multiple nor a whole divisor" in m]
    assert len(off) == 1 and "own grid" in off[0] and "inside a step" in off[0] and "old" in off[0]


@pytest.mark.parametrize("h", [1e-3, 0.5e-3, 0.25e-3, 0.1e-3, 1e-3 / 3, 2e-3, 3e-3])
def test_a_step_that_is_a_whole_multiple_or_divisor_of_the_sample_is_not(h):
    assert not [m for m in _run(h) if "neither" in m]


def test_the_long_step_warning_stays_and_says_unstable():
    long_step = [m for m in _run(2e-3) if "longer than the sample period" in m]
    assert len(long_step) == 1 and "unstable" in long_step[0]
    assert not [m for m in _run(1e-3) if "longer than" in m]


@pytest.mark.parametrize("h", [1e-3, 0.5e-3, 2e-3])
def test_delay_off_under_a_jacobi_master_is_flagged_unstable(h):
    late = [m for m in _run(h, jacobi=True, computational_delay=False) if "Jacobi" in m]
    assert len(late) == 1 and "unstable" in late[0] and "computational_delay = true" in late[0]


@pytest.mark.parametrize("h", [0.25e-3, 0.2e-3, 0.1e-3])
def test_short_jacobi_steps_read_nearly_fresh_inputs_and_are_not_flagged(h):
    """At 0.25 ms the outputs of an instant are read with the inputs set one short step
    before it, not the previous instant's; that loop is stable (18.6 N peak in the contact
    run, as Gauss-Seidel): no warning."""
    assert not [m for m in _run(h, steps=200, jacobi=True, computational_delay=False) if "Jacobi" in m]


@pytest.mark.parametrize("h", [1e-3, 0.5e-3, 0.25e-3])
def test_gauss_seidel_with_delay_off_and_jacobi_with_the_delay_are_not_flagged(h):
    assert not [m for m in _run(h, computational_delay=False) if "Jacobi" in m]
    assert not [m for m in _run(h, jacobi=True) if "Jacobi" in m]


# --- closed loop, through both FMUs -----------------------------------------------------------
def _closed_loop(fmus, duration, plant=None, controller=None, reference=None):
    from dataclasses import replace

    from harness.paper.experiment import run_scenario
    from harness.paper.scenarios import CONTACT
    logged = []
    scenario = replace(CONTACT.with_settings(plant=plant, controller=controller, reference=reference),
                       duration=duration)
    result, _ = run_scenario(scenario, fmus, log=lambda inst, status, cat, msg: logged.append(msg))
    return result, [m for m in logged if "warning" in m or "safe state" in m or "reported once" in m]


@pytest.mark.fmu
@pytest.mark.parametrize("k", [800.0, 6400.0])
def test_pressing_slowly_into_a_stiff_wall_is_no_frozen_sensor(fmus, k):
    """The ramp runs 4.4 s beyond a 3e6 N/m wall at 10 mm/s; the piston sticks on it, its
    reading bit-identical: no trip; at k = 6400 the force demand saturates, said as such."""
    result, messages = _closed_loop(fmus, 8.0, plant={"wall_stiffness": 3e6},
                                    controller={"m": 0.5, "b": 200.0, "k": k},
                                    reference={"x_end": 0.1, "speed": 0.01})
    assert result["fault"].max() == 0, messages
    assert not [m for m in messages if "frozen" in m]
    if k > 1000:
        assert [m for m in messages if "saturates" in m]


@pytest.mark.fmu
def test_the_known_oscillating_target_warns_of_a_valve_oscillation_and_the_paper_run_does_not(fmus):
    """The paper's law (20) applied directly to m = 2 kg, b = 800, k = 3200 oscillates (the
    valves swing over their whole range at about 30 Hz); with the tracking monitor's timeout
    raised (by default it vents first, at 0.62 s) the oscillation is warned, once."""
    _, messages = _closed_loop(fmus, 1.5, controller={"reference_model": False, "m": 2.0, "b": 800.0,
                                                      "k": 3200.0, "tracking_fault_timeout": 1e3})
    assert len([m for m in messages if "oscillation" in m]) == 1
    _, messages = _closed_loop(fmus, 4.0, plant={"noise_on": True, "quantization_on": True})
    assert not [m for m in messages if "oscillation" in m]
