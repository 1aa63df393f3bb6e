"""Plant physics against what must be true: conservation, analytic rates, steady states."""
import math

import pytest

from fmu_src.pneumatic_impedance.plant.dynamics import PA, PB, STUCK, PlantModel
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES

DEFAULTS = PLANT_VARIABLES.defaults("parameter")
NO_LEAK = dict(valve_leakage=0.0, valve_hysteresis=0.0)


def run(sim, seconds, h=1e-3, ua=5.0, ub=5.0, f_ext=0.0):
    out = []
    for i in range(int(round(seconds / h))):
        t = i * h
        sim.step(h, ua(t) if callable(ua) else ua, ub(t) if callable(ub) else ub,
                 f_ext(t) if callable(f_ext) else f_ext)
        out.append(dict(sim.outputs, t=t + h))
    return out


def test_valves_closed_piston_held_pressures_constant():
    sim = PlantSimulator(dict(NO_LEAK, pa0=3e5, pb0=2.5e5, x0=0.07, coulomb_friction_pos=1e3,
                              coulomb_friction_neg=1e3))
    out = run(sim, 0.5)
    assert all(o["stuck"] == 1 for o in out)
    assert max(abs(o["pa"] - 3e5) for o in out) < 1e-6
    assert max(abs(o["pb"] - 2.5e5) for o in out) < 1e-6
    assert max(abs(o["x"] - 0.07) for o in out) == 0.0


def test_valves_closed_piston_moved_keeps_p_v_to_the_r_constant():
    p = dict(NO_LEAK, pa0=2e5, pb0=2e5, x0=0.075, rtol=1e-9)
    sim = PlantSimulator(p)
    model = sim.model
    r = DEFAULTS["r_volume"]
    va0, vb0 = model.cyl.volumes(0.075)
    out = run(sim, 0.6, f_ext=lambda t: 60.0 * math.sin(2 * math.pi * 2 * t))
    travel = max(o["x"] for o in out) - min(o["x"] for o in out)
    assert travel > 0.01, "the test must really move the piston"
    for o in out:
        va, vb = model.cyl.volumes(o["x"])
        assert o["pa"] * va ** r == pytest.approx(2e5 * va0 ** r, rel=1e-6)
        assert o["pb"] * vb ** r == pytest.approx(2e5 * vb0 ** r, rel=1e-6)


def test_fully_open_valve_from_atmosphere_initial_rate_is_eq6_with_choked_flow():
    p = dict(DEFAULTS, **NO_LEAK)
    model = PlantModel(p)
    x = 0.04
    y = [x, 0.0, p["p_atm"], p["p_atm"], 1.0, 0.0, 0.0, 0.0]   # spool a fully open to supply
    dy = model.derivatives(y, STUCK, 1.0, 0.0, 0.0)
    va = p["dead_volume_a"] + math.pi / 4 * p["bore"] ** 2 * x
    c1 = math.sqrt(1.4 / 287 * (2 / 2.4) ** (2.4 / 0.4))
    mdot = p["valve_area_max"] * c1 * p["p_supply"] / math.sqrt(p["gas_temperature"])  # (15) choked
    expected = p["r_fill"] * p["gas_r"] * p["gas_temperature"] / va * mdot                  # (6), V' = 0
    assert dy[PA] == pytest.approx(expected, rel=1e-12)
    assert dy[PB] == 0.0


def test_pressures_settle_at_supply_and_atmosphere():
    sim = PlantSimulator(dict(NO_LEAK, pa0=2e5, pb0=2e5, x0=0.075))
    out = run(sim, 1.5, ua=10.0, ub=0.0)
    last = out[-1]
    assert last["x"] == pytest.approx(DEFAULTS["stroke"], abs=1e-3)   # driven onto the end stop
    assert last["pa"] == pytest.approx(DEFAULTS["p_supply"], abs=50.0)
    assert last["pb"] == pytest.approx(DEFAULTS["p_atm"], abs=50.0)
    sim = PlantSimulator(dict(NO_LEAK, pa0=4e5, pb0=4e5, x0=0.075))
    out = run(sim, 1.5, ua=0.0, ub=10.0)
    assert out[-1]["x"] == pytest.approx(0.0, abs=1e-3)
    assert out[-1]["pa"] == pytest.approx(DEFAULTS["p_atm"], abs=50.0)
    assert out[-1]["pb"] == pytest.approx(DEFAULTS["p_supply"], abs=50.0)


def test_with_leakage_a_closed_valve_settles_between_atmosphere_and_supply():
    sim = PlantSimulator(dict(pa0=101325.0, pb0=6e5, x0=0.075, coulomb_friction_pos=1e4,
                              coulomb_friction_neg=1e4))
    out = run(sim, 3.0)
    for key in ("pa", "pb"):
        assert DEFAULTS["p_atm"] < out[-1][key] < DEFAULTS["p_supply"]
    assert out[-1]["pa"] == pytest.approx(out[-1]["pb"], rel=0.01)  # same leak paths, same pressure


def test_the_whole_valves_leakage_with_its_ports_blocked_is_the_catalogue_figure():
    """Each 3-way half leaks supply -> blocked chamber -> exhaust through two orifices in
    series; at the rating supply the two halves together draw ``valve_leakage`` (ANR) from
    the supply once the chamber has settled."""
    from fmu_src.pneumatic_impedance.plant.dynamics import RATING_SUPPLY
    from fmu_src.pneumatic_impedance.plant.variables import ANR_DENSITY
    p = dict(p_supply=RATING_SUPPLY, valve_hysteresis=0.0, pa0=3e5, pb0=3e5, x0=0.075,
             coulomb_friction_pos=1e4, coulomb_friction_neg=1e4)
    sim = PlantSimulator(p)
    out = run(sim, 4.0)
    assert out[-1]["stuck"] == 1 and abs(out[-1]["pa"] - out[-2]["pa"]) < 1e-3   # settled, blocked
    m = sim.model
    for key in ("pa", "pb"):
        through = m.leak_area * m.flow.psi(RATING_SUPPLY, out[-1][key])           # supply -> chamber
        out_flow = m.leak_area * m.flow.psi(out[-1][key], m.patm)                  # chamber -> exhaust
        assert m.r_fill * through == pytest.approx(m.r_exhaust * out_flow, rel=1e-6)   # (6), P' = 0
        assert 2 * through / ANR_DENSITY == pytest.approx(DEFAULTS["valve_leakage"], rel=1e-6)


def test_contact_force_is_zero_before_the_wall_and_only_pushes():
    sim = PlantSimulator(dict(NO_LEAK, wall_on=True, wall_position=0.06, x0=0.05, pa0=2e5, pb0=2e5))
    out = run(sim, 1.0, f_ext=lambda t: 80.0 if t < 0.5 else -80.0)
    touched = False
    for o in out:
        assert o["f_contact"] >= 0.0
        if o["x"] <= 0.06:
            assert o["f_contact"] == 0.0
        else:
            touched = True
    assert touched, "the piston must reach the wall"
    assert out[-1]["x"] < 0.06 and out[-1]["f_contact"] == 0.0  # pulled away: the wall lets go


def test_static_equilibrium_against_the_wall_balances_forces():
    sim = PlantSimulator(dict(NO_LEAK, wall_on=True, wall_position=0.06, x0=0.059, pa0=2e5, pb0=2e5,
                              coulomb_friction_pos=0.0, coulomb_friction_neg=0.0))
    out = run(sim, 1.0, f_ext=50.0)
    last = out[-1]
    assert abs(last["v"]) < 1e-6
    assert last["f_contact"] == pytest.approx(last["f_act"] + 50.0, abs=1e-3)


def test_stick_phase_holds_below_breakaway_and_slips_above():
    fc_pos, fc_neg = DEFAULTS["coulomb_friction_pos"], DEFAULTS["coulomb_friction_neg"]
    ratio = DEFAULTS["breakaway_ratio"]
    base = dict(NO_LEAK, x0=0.075, pa0=2e5, pb0=2e5)
    f0 = PlantModel(dict(DEFAULTS, **base)).cyl.force(2e5, 2e5, DEFAULTS["p_atm"])  # pressures' own push
    for f_ext, moves in ((ratio * fc_pos - f0 - 0.2, False), (ratio * fc_pos - f0 + 0.2, True),
                         (-ratio * fc_neg - f0 + 0.2, False), (-ratio * fc_neg - f0 - 0.2, True)):
        sim = PlantSimulator(dict(base, coulomb_friction_pos=fc_pos))
        out = run(sim, 0.2, f_ext=f_ext)
        moved = abs(out[-1]["x"] - 0.075) > 1e-9
        assert moved == moves, f"f_ext = {f_ext:.2f} N"
        if not moves:
            assert all(o["v"] == 0.0 and o["stuck"] == 1 for o in out)  # no chatter at zero velocity


def test_a_refused_step_leaves_the_state_untouched():
    sim = PlantSimulator(dict(x0=0.05))
    before = sim.get_state()
    with pytest.raises(ValueError):
        sim.step(0.0, 5.0, 5.0)
    assert sim.get_state() == before


def test_state_round_trip_is_exact():
    sim = PlantSimulator(dict(noise_on=True, wall_on=True, x0=0.05))
    run(sim, 0.05, ua=7.0, ub=3.0)
    saved = sim.get_state()
    a = run(sim, 0.05, ua=7.0, ub=3.0)
    sim.set_state(saved)
    b = run(sim, 0.05, ua=7.0, ub=3.0)
    assert a == b


def test_the_acceleration_output_is_the_right_hand_side_at_the_end_of_each_step():
    """The output ``a`` reuses the integrator's last stage; it must equal a fresh evaluation,
    through contacts and stick phases."""
    import math
    sim = PlantSimulator(dict(wall_on=True, x0=0.05))
    for i in range(400):
        sim.step(1e-3, 5 + 3 * math.sin(i * 0.02), 5 - 3 * math.sin(i * 0.02))
        assert sim.outputs["a"] == sim.rates_now()[1], i
    assert sim.n_events > 0                        # events happened on the way


def test_a_failed_step_leaves_the_state_object_it_started_from():
    from fmu_src.pneumatic_impedance.ode import TooManySteps
    sim = PlantSimulator(dict(moving_mass=1e-3, viscous_friction=1e5, max_internal_steps=500))
    with pytest.raises(TooManySteps):
        for _ in range(10):
            before, saved = sim.state, sim.get_state()
            sim.step(1e-3, 10.0, 0.0)
    assert sim.state is before and sim.get_state() == saved
    assert sim.model.ps == before.ps


def test_the_state_through_json_holds_every_field_and_continues_bit_for_bit():
    import dataclasses
    import json
    from fmu_src.pneumatic_impedance.plant.state import PlantState
    p = dict(noise_on=True, quantization_on=True, wall_on=True, x0=0.05, fault_supply_time=0.03)
    sim = PlantSimulator(p)
    run(sim, 0.04, ua=7.0, ub=3.0)
    saved = json.dumps(sim.get_state())
    assert json.loads(saved).keys() == {f.name for f in dataclasses.fields(PlantState)}
    a = run(sim, 0.03, ua=7.0, ub=3.0)
    fresh = PlantSimulator(p)
    fresh.set_state(json.loads(saved))
    assert fresh.model.ps == DEFAULTS["p_atm"]            # the supply fault is part of the state
    assert run(fresh, 0.03, ua=7.0, ub=3.0) == a


def test_the_plant_and_the_trajectory_source_are_models_the_adapter_can_drive():
    from fmu_src.pneumatic_impedance.model_protocol import Model
    from fmu_src.pneumatic_impedance.trajectory import TrajectorySource
    for model in (PlantSimulator(), TrajectorySource()):
        assert isinstance(model, Model)
    assert PlantSimulator().messages == [] and TrajectorySource().messages == () and TrajectorySource().uses_host_time


def test_after_a_supply_fault_the_physical_range_is_still_the_supply_parameters():
    """Chambers at 12 bar when a 15 bar supply fails: above ten times the (now atmospheric)
    supply, but inside the plant's physical range, which the supply parameter sets."""
    sim = PlantSimulator(dict(p_supply=1.5e6, pa0=1.2e6, pb0=1.2e6, fault_supply_time=0.0))
    for _ in range(50):
        sim.step(1e-3, 5.0, 5.0)
    assert sim.model.ps == sim.params["p_atm"] and sim.outputs["pa"] < 1.2e6   # venting through the leaks


# --- a start in exact force balance -------------------------------------------------------
def balanced_start(**params):
    """Parameters of a piston at rest mid-stroke whose applied force is exactly 0.0:
    Pa Aa - Pb Ab - Patm Ar (18) rounds to zero only for some p_atm, so the nearest such
    p_atm below the default is taken, with Pa from the balance or one of its neighbours."""
    p = dict(params, x0=0.075, pb0=3e5)
    for k in range(2000):
        p["p_atm"] = DEFAULTS["p_atm"] - k
        cyl = PlantModel(dict(DEFAULTS, **p)).cyl
        pa = (p["pb0"] * cyl.area_b + p["p_atm"] * cyl.area_rod) / cyl.area_a
        for pa0 in (pa, math.nextafter(pa, 0.0), math.nextafter(pa, math.inf)):
            if cyl.force(pa0, p["pb0"], p["p_atm"]) == 0.0:
                return dict(p, pa0=pa0)
    raise AssertionError("no exact force balance found")


def opening_at(t_open):
    """Valve commands (ua, ub) of ``run``: closed, then from ``t_open`` on a driving +x."""
    return (lambda t: 6.0 if t >= t_open - 1e-12 else 5.0), (lambda t: 4.0 if t >= t_open - 1e-12 else 5.0)


def positions(sim, h, t_open, seconds, f_ext=0.0):
    """{time in ms: x} at the communication points of ``run`` with the valve opening at ``t_open``."""
    ua, ub = opening_at(t_open)
    return {round(o["t"] * 1e3): o["x"] for o in run(sim, seconds, h, ua, ub, f_ext)}


BALANCED_CASES = {
    "no Coulomb friction": (dict(coulomb_friction_pos=0.0, coulomb_friction_neg=0.0), 0.0),
    "no Coulomb friction in +x": (dict(coulomb_friction_pos=0.0), 0.0),
    "on the breakaway edge in +x": ({}, "fs_pos"),
}
"""Balanced starts a valve opening toward +x must break away at once: (parameters, f_ext,
"fs_pos" for exactly the breakaway force of the defaults' friction)."""


def balanced_case(name):
    params, f_ext = BALANCED_CASES[name]
    p = balanced_start(**NO_LEAK, **params)
    return p, PlantModel(dict(DEFAULTS, **p)).fs_pos if f_ext == "fs_pos" else f_ext


def x_tolerance(sim):
    """m: the integrator's absolute error scale for x (rtol times its nominal 0.15 m), which
    every accepted internal step keeps its local error below.  A piston held until the next
    communication point after the valve opens is off by about a h^2 / 2: millimetres at
    h = 20 ms, and still over this at 1 ms."""
    return sim.atol[0]


def test_without_coulomb_friction_a_balanced_piston_never_sticks():
    sim = PlantSimulator(balanced_start(**NO_LEAK, coulomb_friction_pos=0.0, coulomb_friction_neg=0.0))
    assert sim.model.applied_force(sim.state.y, 0.0) == 0.0 and sim.outputs["stuck"] == 0
    out = run(sim, 0.05)
    assert all(o["stuck"] == 0 and o["x"] == 0.075 for o in out)   # no force, no motion, no stick


@pytest.mark.parametrize("case", BALANCED_CASES)
def test_a_balanced_start_breaks_away_within_the_step_the_valve_opens_in(case):
    """The valve opens at 40 ms, a communication point of both step sizes; its spool then opens
    inside the next step.  At 20 ms steps the piston must leave within that step as at 1 ms."""
    p, f_ext = balanced_case(case)
    fine, coarse = PlantSimulator(p, library=None), PlantSimulator(p, library=None)
    x_fine = positions(fine, 1e-3, 0.04, 0.12, f_ext)
    x_coarse = positions(coarse, 20e-3, 0.04, 0.12, f_ext)
    assert all(x_fine[t] == 0.075 for t in range(1, 41))          # held in balance until the valve opens
    assert x_coarse[60] - 0.075 > 1e-3                              # moving within the step after it
    tol = x_tolerance(fine)
    for t, x in x_coarse.items():
        assert x == pytest.approx(x_fine[t], abs=tol), f"t = {t} ms"


@pytest.mark.parametrize("case", ["no Coulomb friction", "no Coulomb friction in +x"])
def test_a_balanced_start_follows_the_independent_reference_solver(case):
    """The valve opens at once; the reference (scipy DOP853 at rtol 1e-11, its own event
    finder, events armed from a zero start by their direction) and the plant at 1 ms and
    20 ms steps must give the same positions at the 20 ms points."""
    from harness.bench.reference_solver import reference_run
    p, _ = balanced_case(case)
    _, ref = reference_run(p, lambda t: (6.0, 4.0), 1e-3, 0.1)
    for h in (1e-3, 20e-3):
        sim = PlantSimulator(p, library=None)
        x = positions(sim, h, 0.0, 0.1)
        for t in range(20, 101, 20):
            assert x[t] == pytest.approx(ref[t][0], abs=x_tolerance(sim)), f"h = {h} s, t = {t} ms"


@pytest.mark.parametrize("h", [1e-3, 20e-3])
def test_a_stuck_piston_holds_up_to_the_breakaway_force_on_both_edges(h):
    """Karnopp: at rest the static friction balances any applied force in [-fs_neg, fs_pos],
    the edges included; only beyond them does the piston slide."""
    p = balanced_start(**NO_LEAK)
    model = PlantModel(dict(DEFAULTS, **p))
    assert model.fs_pos > 0.0 and model.fs_neg > 0.0
    for f_ext in (model.fs_pos, 0.99 * model.fs_pos, -0.99 * model.fs_neg, -model.fs_neg):
        out = run(PlantSimulator(p, library=None), 0.1, h, f_ext=f_ext)
        assert all(o["stuck"] == 1 and o["x"] == 0.075 and o["v"] == 0.0 for o in out), f_ext
        assert all(o["f_friction"] == -f_ext for o in out), f_ext
