"""The controller on plants that are not ours (plain Python, no FMI): stiff walls without the
static friction that hides a limit cycle, the plant's own sensor noise, targets lighter than
the estimated mass, friction the compensation does not know; judged by the runs' own
stability verdict (``harness.paper.verdict``) and by the loop linearised at rest."""
import math

import numpy as np
import pytest

from fmu_src.pneumatic_impedance.controller.pressure_observer import PressureObserver
from fmu_src.pneumatic_impedance.gas import OrificeFlow
from fmu_src.pneumatic_impedance.trajectory import RampHold, Sine
from harness.paper import verdict
from harness.paper.metrics import contact_force_target
from harness.paper.valves import valve_at_limit_fraction, valve_hf_rms
from harness.studies.deadband import HF_BOUND, LIMIT_BOUND
from harness.studies.linearise import noise_gains, radius
from tests.test_controller_envelope import PLANT, closed_loop, paper_line

NO_FRICTION = {"coulomb_friction_pos": 0.0, "coulomb_friction_neg": 0.0}
NO_COMPENSATION = {"fc_pos_est": 0.0, "fc_neg_est": 0.0}
NOISY = {"noise_on": True, "quantization_on": True}
WALL, DEPTH = 0.0556, 0.0044


def contact(target, plant, duration=3.0, wall=WALL, stiffness=3e5):
    """The contact scenario (ramp at 30 mm/s to DEPTH behind the wall, hold) and its verdict."""
    end = wall + DEPTH
    rec, messages = closed_loop(RampHold(wall - 0.015, end, 0.03, 0.1), target,
                                {"wall_on": True, "wall_position": wall, "wall_stiffness": stiffness, **plant},
                                duration)
    stop = 0.1 + (end - (wall - 0.015)) / 0.03
    v = verdict.judge(rec["t"], rec, k=target["k"], wall=wall, reference_stop_s=stop)
    return rec, messages, v


@pytest.mark.parametrize("m", [0.25, 4.0])
@pytest.mark.parametrize("stiffness", [1e3, 1e5, 3e5, 1e7])
def test_the_loop_linearised_without_friction_is_stable_on_walls_from_1e3_to_1e7(m, stiffness):
    """The piston on a stiff wall is a lightly damped resonance (65 Hz on 1e5 N/m, 112 Hz on
    3e5 N/m); the velocity feedback, lagged by the delay, the spool and the pressure loops,
    must not undamp it."""
    r, f = radius(WALL, paper_line(m), {"wall_on": True, "wall_position": WALL, "wall_stiffness": stiffness},
                  xd=WALL + 0.005)
    assert r < 1.0, (r, f)


@pytest.mark.parametrize("controller", [NO_COMPENSATION, {}], ids=["compensation-told-truth", "told-default"])
def test_without_coulomb_friction_contact_settles_to_k_dx(controller):
    """No static friction to stop a limit cycle: the contact force settles within the spec's
    band, and the steady actuator force is k dx."""
    target = paper_line(1.0)
    rec, messages, v = contact({**target, **controller}, NO_FRICTION)
    assert v.stable, v.instability
    assert v.contact_force_pp_N <= 1.0 + 0.05 * abs(v.k_dx_N)
    assert abs(v.force_error_N) <= 0.5 + 0.03 * abs(v.k_dx_N)
    assert rec["fault"].max() == 0


@pytest.mark.parametrize("stiffness, friction", [(1e5, {}), (1e7, {}), (1e5, NO_FRICTION)],
                         ids=["1e5", "1e7", "1e5-no-friction"])
def test_targets_down_to_a_quarter_of_the_estimated_mass_settle_on_a_stiff_wall(stiffness, friction):
    """Lighter than the moving mass (m = 0.15 kg, mass_est / 4): the force estimate's loop has
    the gain mass_est / m, and its cut-off scales with m / mass_est to keep it in bounds.
    Without Coulomb friction on 1e7 N/m it rings at 29 Hz (0.5 mm), and m = mass_est / 8 at
    9 Hz: docs/modelling.md."""
    rec, messages, v = contact(paper_line(0.15), friction, stiffness=stiffness)
    assert v.stable, v.instability
    assert rec["fault"].max() == 0


@pytest.mark.parametrize("m, b", [(0.25, 100.0), (4.0, 400.0)])
@pytest.mark.parametrize("stiffness", [1e5, 1e7])
def test_a_light_press_without_friction_rests_on_the_wall(m, b, stiffness):
    """k = 400 N/m at zeta = 5, 4.4 mm behind the wall: a press of 1.8 N with no Coulomb
    friction and the compensation telling the default, the corners where a heavy target
    used to bounce at 41 Hz: at rest on the wall, the force k dx."""
    rec, messages, v = contact({"m": m, "b": b, "k": 400.0}, NO_FRICTION, duration=4.0, stiffness=stiffness)
    rest = rec["t"] >= v.window_s[0]
    assert v.stable, v.instability
    assert rec["f_contact"][rest].min() > 0.0


def test_on_the_plants_default_sensor_noise_contact_is_kept_and_the_valves_stay_off_their_limits():
    """The plant's default noise and quantisation (15 um, 3.4 kPa): the piston stays on the wall
    at rest, the peak is that of the noise-free run within 25 %, the valves are at a limit in
    fewer than 2 % of the samples."""
    target = paper_line(1.0)
    clean, _, _ = contact(target, {})
    rec, messages, v = contact(target, NOISY)
    rest = rec["t"] >= v.window_s[0]
    assert v.stable, v.instability
    assert rec["f_contact"][rest].min() > 0.0                        # contact never lost at rest
    assert abs(rec["f_contact"].max() - clean["f_contact"].max()) <= 0.25 * clean["f_contact"].max()
    assert valve_at_limit_fraction(rec["u_valve_a"], rec["u_valve_b"]) < LIMIT_BOUND
    assert valve_hf_rms(rec["t"], rec["u_valve_a"], rec["u_valve_b"]) <= HF_BOUND      # quiet valves


def test_free_motion_on_noisy_sensors_tracks_within_a_millimetre():
    rec, messages = closed_loop(Sine(0.075, 0.050, 1.0, 0.2), paper_line(0.5), NOISY, 2.5)
    late = rec["t"] > 1.2
    assert np.sqrt(np.mean((rec["x"] - rec["xd"])[late] ** 2)) <= 1e-3
    assert valve_at_limit_fraction(rec["u_valve_a"][late], rec["u_valve_b"][late]) < LIMIT_BOUND
    assert valve_hf_rms(rec["t"][late], rec["u_valve_a"][late], rec["u_valve_b"][late]) <= HF_BOUND


def test_the_pressure_observers_cut_the_pressure_sensors_noise_gain():
    """The sensor -> valve noise gains of the loop at rest: observed pressures pass less of the
    pressure sensors' noise than the readings fed back as they are."""
    observed = noise_gains(0.075, paper_line(1.0))
    raw = noise_gains(0.075, {**paper_line(1.0), "pressure_observer_cutoff": 0.0})
    for sensor in ("pa_meas", "pb_meas"):
        assert observed[sensor] < 0.5 * raw[sensor], sensor
    assert math.isclose(observed["x_meas"], raw["x_meas"], rel_tol=0.5)     # position noise: another path


def test_the_pressure_observer_has_no_steady_error_where_its_model_misses_a_leak():
    """A chamber filling from a flow the model does not know (a leak of 1e5 Pa/s): the
    estimate's rate state takes it, and the estimate meets the pressure."""
    flow = OrificeFlow(PLANT["kappa"], PLANT["gas_r"], PLANT["gas_temperature"], PLANT["flow_linear_ratio"])
    obs = PressureObserver(30.0, 1e-3, flow, PLANT["p_supply"], PLANT["p_atm"], 1)
    p, rate = 2e5, 1e5
    for _ in range(2000):
        obs.update(p)
        obs.commanded(0.0, 0.0, 1e9)          # a closed valve: the model predicts no change
        p += rate * 1e-3
    assert abs(obs.update(p) - p) < 1.0                    # Pa, after 2 s
    assert obs.w == pytest.approx(rate, rel=1e-3)


def test_the_friction_deadband_is_the_static_friction_band():
    """What a load-cell-free law cannot know: on a wall, the contact force ends anywhere in the
    band the static friction leaves around the target's force; without friction, at it."""
    target = paper_line(1.0)
    goal = contact_force_target(target["k"], 3e5, DEPTH)
    band = PLANT["breakaway_ratio"] * max(PLANT["coulomb_friction_pos"], PLANT["coulomb_friction_neg"])
    steady = {}
    for name, plant in (("friction", {}), ("none", NO_FRICTION)):
        rec, _, v = contact(target, plant)
        assert v.stable, (name, v.instability)
        steady[name] = rec["f_contact"][rec["t"] >= v.window_s[0]].mean()
    assert abs(steady["none"] - goal) <= 0.5 + 0.03 * goal
    assert abs(steady["friction"] - goal) <= band
