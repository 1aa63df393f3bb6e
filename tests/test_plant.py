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
    fc_pos, fc_neg, ratio = DEFAULTS["coulomb_friction_pos"], DEFAULTS["coulomb_friction_neg"], DEFAULTS["breakaway_ratio"]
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
