"""Controller laws against their defining equations."""
import math

import numpy as np
import pytest

from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.filters import DifferentiatingFilter
from fmu_src.pneumatic_impedance.controller.impedance_loop import (
    clamp_demands, friction_compensation, impedance_force, loadcell_impedance_force, pressure_split)
from fmu_src.pneumatic_impedance.controller.pressure_loop import invert_flow
from fmu_src.pneumatic_impedance.controller.spool_compensation import SpoolCompensator
from fmu_src.pneumatic_impedance.cylinder import Cylinder
from fmu_src.pneumatic_impedance.gas import OrificeFlow
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES

CYL = Cylinder.from_parameters(PLANT_VARIABLES.defaults("parameter"))
PATM, PS = 101325.0, 620e3


@pytest.mark.parametrize("fd", [-60.0, -5.0, 0.0, 7.04, 44.0])
@pytest.mark.parametrize("psum", [300e3, 400e3, 600e3])
def test_split_24_reproduces_fd_and_psum(fd, psum):
    pad, pbd = pressure_split(fd, psum, CYL, PATM)
    assert pad + pbd == pytest.approx(psum, rel=1e-15)                    # (22)
    assert CYL.force(pad, pbd, PATM) == pytest.approx(fd, abs=1e-9)       # (23)


def test_demands_are_clamped_to_what_supply_and_atmosphere_allow():
    assert clamp_demands(50e3, 700e3, PATM, PS) == (PATM, PS)
    assert clamp_demands(2e5, 3e5, PATM, PS) == (2e5, 3e5)


@pytest.mark.parametrize("p", [1.2e5, 2.5e5, 4e5, 5.8e5])
@pytest.mark.parametrize("u", [-3e-3, -1e-4, 1e-4, 3e-3])
def test_inversion_17_then_13_returns_the_demanded_flow(p, u):
    flow = OrificeFlow.from_parameters(PLANT_VARIABLES.defaults("parameter"))
    area, saturated = invert_flow(u, p, flow, PS, PATM, area_max=1.0)
    assert not saturated
    assert flow.valve_mass_flow(area, p, PS, PATM) == pytest.approx(u, rel=1e-12)   # (13)


def test_inversion_saturates_at_the_valve_limit():
    flow = OrificeFlow.from_parameters(PLANT_VARIABLES.defaults("parameter"))
    area, saturated = invert_flow(1.0, 3e5, flow, PS, PATM, area_max=6.3e-6)
    assert saturated and area == 6.3e-6
    area, saturated = invert_flow(-1.0, 3e5, flow, PS, PATM, area_max=6.3e-6)
    assert saturated and area == -6.3e-6


@pytest.mark.parametrize("u, p", [(1e-3, PS), (1e-3, PS + 5e4), (-1e-3, PATM), (-1e-3, 0.9 * PATM)])
def test_a_flow_that_cannot_be_had_closes_the_valve_rather_than_reverse_it(u, p):
    """Inflow into a chamber at or above supply, outflow from one at or below atmosphere:
    any opening would pass flow the other way, against the demand."""
    flow = OrificeFlow.from_parameters(PLANT_VARIABLES.defaults("parameter"))
    area, saturated = invert_flow(u, p, flow, PS, PATM, area_max=6.3e-6)
    assert area == 0.0 and saturated
    for opening in (6.3e-6, -6.3e-6):     # what either opening would do: never the asked sign
        assert flow.valve_mass_flow(opening, p, PS, PATM) * u <= 0.0


def test_friction_compensation_acts_in_the_direction_of_desired_motion():
    assert friction_compensation(0.03, 3.0, 8.0) == 3.0
    assert friction_compensation(-0.03, 3.0, 8.0) == -8.0
    assert friction_compensation(0.0, 3.0, 8.0) == 0.0


def test_law_20_with_exact_estimates_gives_the_target_impedance_19():
    rng = np.random.default_rng(1)
    M, B, Ff = 0.6, 30.0, 3.0
    for _ in range(20):
        x, v, a, xd, vd, ad, fe = rng.normal(size=7)
        m, b, k = 0.5 + rng.random(), 100 * rng.random(), 1000 * rng.random()
        fd = impedance_force(x, v, a, xd, vd, ad, m, b, k, M, B, Ff)
        # plant (18) with F = Fd: M a + B v + Ff = Fd + Fe must then mean (19)
        residual_18 = M * a + B * v + Ff - fd - fe
        target_19 = m * (a - ad) + b * (v - vd) + k * (x - xd) - fe
        assert residual_18 == pytest.approx(target_19, abs=1e-9)  # (18) holds exactly when (19) does


def test_law_3_4_with_exact_estimates_enforces_the_target_impedance_2():
    M, B = 0.6, 30.0
    x, v, xd, vd, ad, fe, m, b, k = 0.01, 0.02, 0.012, 0.03, 0.1, -7.0, 1.0, 400.0, 1600.0
    f = loadcell_impedance_force(x, v, xd, vd, ad, fe, m, b, k, M, B, 0.0)
    a = (f + fe - B * v) / M                                              # plant (1)
    assert m * (a - ad) + b * (v - vd) + k * (x - xd) == pytest.approx(fe, abs=1e-9)   # (2)


def test_differentiating_filter_follows_a_ramp_exactly_and_has_the_analytic_response():
    ts = 1e-3
    f = DifferentiatingFilter(100.0, ts)
    out = [f.update(0.03 * k * ts) for k in range(200)]
    assert out[0] == 0.0 and out[-1] == pytest.approx(0.03, rel=1e-12)
    # steady sine response matches H(z) of the discretisation, and H(s) well below Nyquist
    f = DifferentiatingFilter(100.0, ts)
    freq = 5.0
    t = np.arange(4000) * ts
    y = np.array([f.update(math.sin(2 * math.pi * freq * tk)) for tk in t])
    h = f.frequency_response(freq, ts)
    expected = abs(h) * np.sin(2 * math.pi * freq * t + np.angle(h))
    assert np.max(np.abs(y[2000:] - expected[2000:])) < 1e-9
    wc, w = 2 * math.pi * 100, 2 * math.pi * freq
    h_s = 1j * w * wc / (1j * w + wc)
    assert abs(h / h_s - 1) < 0.02


def test_spool_compensation_times_the_spool_gives_the_faster_valve():
    ts = 1e-3
    c = SpoolCompensator(95.0, 0.7, 300.0, ts)
    wn, wf = 2 * math.pi * 95, 2 * math.pi * 300
    for f_hz in (1.0, 10.0, 30.0, 60.0):
        s = 2j * math.pi * f_hz
        spool = wn * wn / (s * s + 2 * 0.7 * wn * s + wn * wn)
        target = wf * wf / (s * s + 2 * 0.7 * wf * s + wf * wf)
        assert abs(c.frequency_response(f_hz, ts) * spool / target - 1) < 0.03
    assert c.frequency_response(0.0, ts) == pytest.approx(1.0)


def _held_inputs(k):
    """Inputs that change at every 1.5 ms communication point k (a moving measurement)."""
    return dict(x_meas=0.05 + 1e-4 * k, pa_meas=2e5 + 500.0 * k, pb_meas=2.1e5, xd=0.06, xd_dot=0.0,
                xd_ddot=0.0, f_loadcell=0.0, pa_demand=2e5, pb_demand=2e5)


def test_samples_fall_on_the_sample_grid_however_the_master_cuts_time():
    """A 1.5 ms master and a 0.5 ms master that hold the same inputs over each 1.5 ms see
    the same samples (at 0, 1, 2, ... ms): equal outputs and state at the common points
    (but for the warning that the coarse master's steps are longer than a sample)."""
    direct = {"computational_delay": False}
    coarse, fine = ImpedanceController(direct), ImpedanceController(direct)
    for k in range(40):                               # 60 ms
        u = _held_inputs(k)
        out_coarse = dict(coarse.output_at(u))
        out_fine = dict(fine.output_at(u))
        assert out_coarse == out_fine, k
        coarse.advance(1.5e-3, u)
        for _ in range(3):
            fine.output_at(u)
            fine.advance(0.5e-3, u)
        assert _without_reports(coarse.get_state()) == _without_reports(fine.get_state()), k
    assert coarse.state.long_step_reported and not fine.state.long_step_reported
    assert coarse.state.n_samples == 60               # 0 .. 59 ms: one sample per period


def _without_reports(state):
    """The state but for the flags that a warning was given and the note of how long the
    master's last step to an instant was (both about the master's timing, not the loop)."""
    return dict(state, own={k: v for k, v in state["own"].items()
                            if not k.endswith("_reported") and k != "stale_inputs"})


def test_between_sample_instants_the_outputs_hold_the_last_sample():
    c = ImpedanceController({"computational_delay": False})
    u = _held_inputs(0)
    first = dict(c.output_at(u))
    c.advance(0.4e-3, u)                              # t = 0.4 ms: no sample instant
    assert c.output_at(_held_inputs(7)) == first and c.state.n_samples == 1
    c.advance(0.6e-3, u)                              # t = 1 ms: an instant again
    assert c.output_at(_held_inputs(7)) != first and c.state.n_samples == 2


def test_outputs_at_an_instant_are_recomputed_when_the_inputs_change():
    inputs = dict(x_meas=0.05, pa_meas=2e5, pb_meas=2e5, xd=0.05, xd_dot=0.0, xd_ddot=0.0,
                  f_loadcell=0.0, pa_demand=2e5, pb_demand=2e5)
    a, b = ImpedanceController({"computational_delay": False}), ImpedanceController({"computational_delay": False})
    a.output_at(dict(inputs, pa_meas=3e5))
    first = dict(a.output_at(inputs))
    assert first == b.output_at(inputs)
    a.advance(1e-3, inputs)
    b.advance(1e-3, inputs)
    assert a.get_state() == b.get_state()


def test_pressure_mode_tracks_constant_demands_on_a_held_piston():
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    plant = PlantSimulator(dict(x0=0.075, pa0=2e5, pb0=2e5, coulomb_friction_pos=1e4, coulomb_friction_neg=1e4))
    ctrl = ImpedanceController({"mode": 2})
    for _ in range(1500):
        o = plant.outputs
        u = dict(x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"], xd=0.0,
                 xd_dot=0.0, xd_ddot=0.0, f_loadcell=0.0, pa_demand=3.5e5, pb_demand=1.5e5)
        c = ctrl.output_at(u)
        plant.step(1e-3, c["u_valve_a"], c["u_valve_b"])
        ctrl.advance(1e-3, u)
    assert plant.outputs["pa"] == pytest.approx(3.5e5, abs=2e3)
    assert plant.outputs["pb"] == pytest.approx(1.5e5, abs=2e3)


def test_a_late_input_redoes_the_instant_and_the_delay_option_removes_feedthrough():
    base = dict(x_meas=0.05, pa_meas=2e5, pb_meas=2e5, xd=0.05, xd_dot=0.0, xd_ddot=0.0,
                f_loadcell=0.0, pa_demand=2e5, pb_demand=2e5)
    late, direct = (ImpedanceController({"computational_delay": False}),
                    ImpedanceController({"computational_delay": False}))
    for c in (late, direct):                  # past the start (a redo at the first instant is
        c.output_at(base)                     # part of a master's initialisation)
        c.advance(1e-3, base)
    late.output_at(base)                      # outputs read before the instant's input came
    late.advance(1e-3, dict(base, x_meas=0.051))
    direct.output_at(dict(base, x_meas=0.051))
    direct.advance(1e-3, dict(base, x_meas=0.051))
    assert _without_reports(late.get_state()) == _without_reports(direct.get_state())   # each measurement once
    assert len(late.messages) == 1 and "Jacobi" in late.messages[0] and direct.messages == []
    delayed = ImpedanceController({"computational_delay": True})
    before = dict(delayed.output_at(base))
    assert delayed.output_at(dict(base, x_meas=0.06)) == before   # no feedthrough
    delayed.advance(1e-3, dict(base, x_meas=0.06))
    assert delayed.outputs != before


def _inputs(**kw):
    return dict(dict(x_meas=0.05, pa_meas=2e5, pb_meas=2e5, xd=0.05, xd_dot=0.0, xd_ddot=0.0,
                     f_loadcell=0.0, pa_demand=2e5, pb_demand=2e5), **kw)


@pytest.mark.parametrize("bad, code", [(dict(x_meas=float("nan")), 1), (dict(pa_meas=5e6), 2),
                                       (dict(x_meas=0.3), 2)])
def test_an_implausible_measurement_vents_both_chambers(bad, code):
    c = ImpedanceController({"computational_delay": False})
    c.output_at(_inputs(pa_meas=1.5e5))
    c.advance(1e-3, _inputs(pa_meas=1.5e5))
    out = c.output_at(_inputs(**bad))
    assert out["fault"] == code and out["u_valve_a"] == 0.0 and out["u_valve_b"] == 0.0
    assert len(c.messages) == 1 and "safe state" in c.messages[0]
    c.advance(1e-3, _inputs(**bad))
    assert c.output_at(_inputs())["fault"] == code      # latched


def test_a_frozen_position_during_a_ramp_trips_the_monitor_but_a_reference_at_rest_does_not():
    c = ImpedanceController({"tracking_fault_timeout": 1e3})   # held pressures: only the position counts
    for k in range(2000):                               # 2 s at rest, x constant: fine
        c.output_at(_inputs())
        c.advance(1e-3, _inputs())
    assert c.outputs["fault"] == 0
    for k in range(1000):                               # the reference ramps at 30 mm/s, x frozen
        u = _inputs(xd=0.05 + 0.03e-3 * k, xd_dot=0.03)
        c.output_at(u)
        c.advance(1e-3, u)
    assert c.outputs["fault"] == 3 and c.outputs["u_valve_a"] == 0.0


def test_the_monitor_trips_when_a_chamber_pressure_stays_far_from_its_demand():
    """Pressure mode with a chamber that never follows its demand (a stuck valve, seen
    from the controller): safe state after tracking_fault_timeout, not before."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES, MODES
    ctrl = ImpedanceController({"mode": MODES.index("pressure") + 1, "tracking_fault_pressure": 50e3,
                                "tracking_fault_timeout": 0.1})
    u = {**CONTROLLER_VARIABLES.defaults("input"), "pa_demand": 400e3, "pb_demand": 200e3,
         "pa_meas": 340e3, "pb_meas": 200e3, "x_meas": 0.05}
    faults = [ctrl.sample(u)["fault"] for _ in range(150)]
    first = faults.index(4)
    assert 100 <= first <= 101                          # 0.1 s of 1 ms samples
    assert ctrl.outputs["u_valve_a"] == ctrl.outputs["u_valve_b"] == 0.0
    assert "pa_meas" in ctrl.messages[0] and "stuck valve" in ctrl.messages[0]
    ctrl2 = ImpedanceController({"mode": MODES.index("pressure") + 1})
    u_ok = dict(u, pa_meas=360e3)                       # 40 kPa off: within the threshold
    assert all(ctrl2.sample(u_ok)["fault"] == 0 for _ in range(500))
    # 60 kPa off for 90 samples, back for one, off again for 90: the count starts again
    u_b = dict(u, pa_meas=400e3, pb_meas=140e3)         # chamber b this time
    ctrl3 = ImpedanceController({"mode": MODES.index("pressure") + 1})
    faults = [ctrl3.sample(u_b)["fault"] for _ in range(90)] + [ctrl3.sample(dict(u_b, pb_meas=2e5))["fault"]]
    faults += [ctrl3.sample(u_b)["fault"] for _ in range(90)]
    assert max(faults) == 0
    assert [ctrl3.sample(u_b)["fault"] for _ in range(20)][-1] == 4      # 110 samples in a row
    assert "pb_meas" in ctrl3.messages[0]


def test_a_redone_sample_reports_only_its_own_trip():
    """Inputs of one instant corrected after a read: a trip of the first reading is undone
    with its warning; a failed sensor read again (NaN) is no new reading."""
    c = ImpedanceController({"computational_delay": False})
    good = _held_inputs(0)
    assert c.output_at(dict(good, x_meas=0.3))["fault"] == 2 and len(c.messages) == 1
    assert c.output_at(good)["fault"] == 0 and c.messages == []
    c.advance(1e-3, good)
    nan = dict(good, x_meas=float("nan"))
    for _ in range(3):
        assert c.output_at(nan)["fault"] == 1
    assert len(c.messages) == 1


def test_computational_delay_is_one_sample_whatever_the_communication_step():
    """Delayed outputs appear at the next sample instant: a 0.25 ms master sees at every
    point the outputs a 1 ms master sees at the instant before it."""
    p = {"computational_delay": True}
    fine, coarse = ImpedanceController(p), ImpedanceController(p)
    seen = []
    for k in range(30):                           # inputs change every 1 ms
        u = _held_inputs(k)
        for j in range(4):
            seen.append((k, j, dict(fine.output_at(u))))
            fine.advance(0.25e-3, u)
        ref = dict(coarse.output_at(u))
        coarse.advance(1e-3, u)
        assert all(out == ref for kk, _, out in seen if kk == k), k
    assert seen[0][2] != seen[-1][2]              # the outputs did move


def test_a_retune_between_a_read_and_a_redo_of_the_instant_is_kept():
    """Outputs read, k retuned, then the instant's inputs corrected: the redone sample uses
    the new k, not the one saved with the state it restores."""
    c = ImpedanceController({"computational_delay": False})
    c.output_at(_held_inputs(0))
    c.retune("k", 5000.0)
    redone = dict(c.output_at(_held_inputs(3)))
    fresh = ImpedanceController({"k": 5000.0, "computational_delay": False})
    assert c.params["k"] == 5000.0 and redone == fresh.output_at(_held_inputs(3))
