"""The controller over its envelope, closed with the plant model directly (no FMI): light and
heavy targets along the paper's line (zeta = 5, wn = 40 rad/s), free motion and walls at both
ends of the stroke, soft and stiff; full force; the safe state; long communication steps."""

import numpy as np
import pytest

from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.impedance_loop import force_range, pressure_split
from fmu_src.pneumatic_impedance.controller.pressure_loop import SlidingModePressureLoop
from fmu_src.pneumatic_impedance.cylinder import Cylinder
from fmu_src.pneumatic_impedance.gas import OrificeFlow
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
from fmu_src.pneumatic_impedance.trajectory import RampHold, Sine
from harness.paper.verdict import CONTACT_PP_ABS, CONTACT_PP_REL

PLANT = PLANT_VARIABLES.defaults("parameter")
CYLINDER = Cylinder(*(PLANT[n] for n in ("bore", "rod_diameter", "stroke", "dead_volume_a", "dead_volume_b")))
BAND = PLANT["breakaway_ratio"] * min(PLANT["coulomb_friction_pos"], PLANT["coulomb_friction_neg"])
"""The narrowest static-friction band: an actuator force below it cannot move the piston."""


def closed_loop(reference, controller, plant, duration, step=1e-3):
    """Plant and controller exchanged at every ``step`` (the controller's outputs read after the
    plant's, as any master does with the default timing); returns the recorded arrays and the
    controller's messages."""
    pa0, pb0 = pressure_split(0.0, controller.get("psum", 400e3), CYLINDER, PLANT["p_atm"])
    p = PlantSimulator({"x0": reference(0.0)[0], "pa0": pa0, "pb0": pb0, **plant})
    c = ImpedanceController(controller)
    n = int(round(duration / step))
    rec = {k: np.empty(n + 1) for k in ("t", "x", "xd", "f_act", "f_contact", "pa", "pb", "fault",
                                        "force_saturated", "u_valve_a", "u_valve_b")}
    for i in range(n + 1):
        t = i * step
        xd, xd_dot, xd_ddot = reference(t)
        o = p.outputs
        u = dict(x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"], xd=xd, xd_dot=xd_dot,
                 xd_ddot=xd_ddot, f_loadcell=o["f_loadcell"], pa_demand=2e5, pb_demand=2e5)
        out = c.output_at(u)
        for key, value in (("t", t), ("x", o["x"]), ("xd", xd), ("f_act", o["f_act"]),
                           ("f_contact", o["f_contact"]), ("pa", o["pa"]), ("pb", o["pb"]),
                           ("fault", out["fault"]), ("force_saturated", out["force_saturated"]),
                           ("u_valve_a", out["u_valve_a"]), ("u_valve_b", out["u_valve_b"])):
            rec[key][i] = value
        if i == n:
            break
        p.advance(step, {"u_valve_a": out["u_valve_a"], "u_valve_b": out["u_valve_b"], "f_ext": 0.0})
        c.advance(step, u)
    return rec, c.messages


def paper_line(m):
    """The paper's impedance line: damping ratio 5, natural frequency 40 rad/s."""
    return {"m": m, "b": 400.0 * m, "k": 1600.0 * m}


@pytest.mark.parametrize("m", [0.25, 4.0])
def test_free_motion_over_the_whole_stroke_tracks_without_trip_or_oscillation(m):
    rec, messages = closed_loop(Sine(0.075, 0.070, 3.0, 0.2), paper_line(m), {}, 1.2)
    last = rec["t"] > 0.7
    err = (rec["x"] - rec["xd"])[last]
    # the sine starts with a jump of 1.3 m/s in xd': the first samples ask for more force
    # than there is, and say so; nothing else is reported
    assert rec["fault"].max() == 0 and all("saturates" in m for m in messages)
    assert rec["force_saturated"][last].max() == 0
    # 3 Hz, +-70 mm (5 .. 145 mm, 1.3 m/s): the motion loop's 8 Hz shows at this speed as a
    # smooth error
    assert np.sqrt(np.mean(err ** 2)) < 2.5e-3
    # what rides on it is small: the pressure loops follow the motion loop's correction by
    # feedback, not by its rate (which would carry the position noise), and each of the
    # friction's reversals at 1.3 m/s leaves a 20 Hz ripple behind (0.36-0.48 mm RMS)
    smooth = np.convolve(err, np.ones(25) / 25, mode="same")
    assert np.sqrt(np.mean((err - smooth)[25:-25] ** 2)) < 0.6e-3


@pytest.mark.parametrize("m", [0.25, 4.0])
@pytest.mark.parametrize("wall, stiffness", [(0.02, 3e4), (0.13, 3e6)])
def test_on_a_wall_anywhere_the_steady_actuator_force_is_k_dx(m, wall, stiffness):
    target = paper_line(m)
    end = wall + 0.0044                      # the reference ends 4.4 mm behind the wall (Figs. 6-8)
    rec, messages = closed_loop(RampHold(wall - 0.015, end, 0.03, 0.1), target,
                                {"wall_on": True, "wall_position": wall, "wall_stiffness": stiffness}, 2.5)
    last = rec["t"] > 2.2          # the target's slow pole k / b = 4 rad/s: 1.7 s after contact
    kdx = target["k"] * (end - rec["x"][-1])
    f_act = rec["f_act"][last]
    assert rec["fault"].max() == 0 and messages == []
    assert abs(f_act.mean() - kdx) <= 0.5 + 0.03 * kdx
    # settled, no sustained oscillation (the verdict's bound on the contact force, 1 N + 5 %):
    # the spool's 0.4 % hysteresis keeps a slow cycle of up to 0.8 N in the lightest target's
    # force on a soft wall (none without the hysteresis)
    assert np.ptp(f_act) <= CONTACT_PP_ABS + CONTACT_PP_REL * kdx


def test_the_paper_law_applied_directly_is_what_oscillates_with_a_sample_of_delay():
    """The cause, shown by contrast: the same Fig. 8 set in free motion mid-stroke through (20)
    as printed rings and trips; through the reference model it tracks."""
    ref = Sine(0.075, 0.02, 0.5, 0.2)
    direct, _ = closed_loop(ref, {**paper_line(2.0), "reference_model": False}, {}, 1.5)
    realised, _ = closed_loop(ref, paper_line(2.0), {}, 1.5)

    def err(rec):
        return np.sqrt(np.mean(((rec["x"] - rec["xd"])[rec["t"] > 0.5]) ** 2))
    assert direct["fault"].max() > 0 or err(direct) > 5e-3
    assert realised["fault"].max() == 0 and err(realised) < 0.5e-3


def test_the_force_split_gives_k_dx_up_to_90_percent_of_what_supply_and_areas_allow():
    f_max = force_range(CYLINDER, PLANT["p_atm"], PLANT["p_supply"])[1]
    wall, dx = 0.0556, 0.007
    k = 0.9 * f_max / dx                     # k dx at 90 % of the force the chambers can give
    rec, messages = closed_loop(RampHold(0.04, wall + dx, 0.03, 0.1), {**paper_line(1.0), "k": k},
                                {"wall_on": True, "wall_position": wall, "wall_stiffness": 3e6}, 2.0)
    kdx = k * (wall + dx - rec["x"][-1])
    assert abs(rec["f_act"][rec["t"] > 1.7].mean() - kdx) <= 0.5 + 0.03 * kdx
    assert rec["force_saturated"].max() == 0 and messages == []


def test_beyond_what_the_chambers_can_give_the_force_saturates_and_says_so_once():
    f_max = force_range(CYLINDER, PLANT["p_atm"], PLANT["p_supply"])[1]
    wall, dx = 0.0556, 0.007
    rec, messages = closed_loop(RampHold(0.04, wall + dx, 0.03, 0.1), {**paper_line(1.0), "k": 1.3 * f_max / dx},
                                {"wall_on": True, "wall_position": wall, "wall_stiffness": 3e6}, 2.0)
    assert rec["force_saturated"][-1] == 1 and rec["fault"].max() == 0
    assert rec["f_act"][-1] >= 0.97 * f_max                      # as much as there is
    assert [m for m in messages if "saturates" in m] == messages and len(messages) == 1


@pytest.mark.parametrize("plant", [{}, {"valve_hysteresis": 0.02, "valve_leakage": 5 * 20 / 60e3}])
def test_after_a_trip_the_actuator_force_falls_below_the_friction_band_and_stays(plant):
    """A position spike trips the monitor while the piston presses on the wall; whatever the
    spool's play and leakage (here also 5x the catalogue's), the vented chambers leave no
    actuator force that could move the piston."""
    rec, messages = closed_loop(RampHold(0.02, 0.06, 0.03, 0.3), paper_line(1.0),
                                {"wall_on": True, "wall_position": 0.0556, "fault_x_spike_time": 2.0, **plant}, 3.5)
    trip = int(np.argmax(rec["fault"] > 0))
    assert rec["fault"][trip] == 2 and abs(rec["f_act"][trip - 1]) > BAND   # it was pushing
    after = rec["t"] >= rec["t"][trip] + 0.2
    assert np.abs(rec["f_act"][after]).max() < BAND
    assert any("safe state" in m for m in messages)


def test_a_communication_step_longer_than_the_sample_period_is_reported_once():
    u = dict(x_meas=0.05, pa_meas=2e5, pb_meas=2e5, xd=0.05, xd_dot=0.0, xd_ddot=0.0, f_loadcell=0.0,
             pa_demand=2e5, pb_demand=2e5)
    fine, coarse = ImpedanceController(), ImpedanceController()
    for k in range(5):
        fine.advance(1e-3, u)
        coarse.advance(2e-3, u)
    assert fine.messages == []
    assert len(coarse.messages) == 1 and "stale" in coarse.messages[0] and "0.001 s" in coarse.messages[0]


@pytest.mark.parametrize("volume", [5e-6, 2e-5, 5e-5])
def test_the_boundary_layer_keeps_its_pole_at_every_chamber_volume(volume):
    """Inside the layer the switching term of (12) gives s' = -(K b / phi) s with b = r R T / V
    (7): the scheduled layer makes K b / phi the declared pole whatever the volume."""
    loop = SlidingModePressureLoop(OrificeFlow(1.4, 287.0, 293.15, 0.995), 620e3, 101325.0, 287.0 * 293.15, 1.2, 40.0,
                                   1e-3, 200.0, 6.3e-6, 1e-3, 300.0)
    loop.update(3e5, 3e5, volume, 0.0, 3e5)
    b = 1.2 * 287.0 * 293.15 / volume
    assert loop.k_switch * b / loop.phi == pytest.approx(200.0, rel=1e-12)


@pytest.mark.parametrize("psum", [150e3, 400e3, 1.5e6])
def test_the_split_gives_every_force_the_chambers_allow_and_saturates_beyond(psum):
    """(22)-(24) with the demands inside [Patm, Ps]: any force in the range exactly, holding
    Psum where both demands fit; beyond the range the chambers' extreme and the sign."""
    from fmu_src.pneumatic_impedance.controller.impedance_loop import split_within_limits
    p_atm, p_supply = PLANT["p_atm"], PLANT["p_supply"]
    f_min, f_max = force_range(CYLINDER, p_atm, p_supply)
    for fd in np.linspace(f_min - 50.0, f_max + 50.0, 61):
        pa, pb, saturation = split_within_limits(fd, psum, CYLINDER, p_atm, p_supply)
        assert p_atm <= pa <= p_supply and p_atm <= pb <= p_supply
        if f_min <= fd <= f_max:
            assert saturation == 0 and CYLINDER.force(pa, pb, p_atm) == pytest.approx(fd, abs=1e-9)   # (23)
            fits = pressure_split(fd, psum, CYLINDER, p_atm)
            if all(p_atm <= p <= p_supply for p in fits):
                assert (pa, pb) == fits                                                           # (24)
        else:
            assert saturation == (1 if fd > f_max else -1)
            assert CYLINDER.force(pa, pb, p_atm) == pytest.approx(f_max if fd > 0 else f_min)
