"""The motion observer (controller/motion_observer.py) against what must be true of it: its
error poles where its bandwidth puts them, exact tracking of a plant its model describes,
no velocity where a piston stands still under a changing force, and stability however
large the viscous estimate."""
import math

import numpy as np
import pytest

from fmu_src.pneumatic_impedance.controller.motion_observer import MotionObserver

TS = 1e-3


def error_map(obs: MotionObserver) -> np.ndarray:
    """The observer's one-sample error map, column by column: the estimate's error after a
    sample, for a unit error of each state before it, with the plant exactly at rest."""
    columns = []
    for i in range(4):
        o = MotionObserver(1.0, TS, 1.0, 0.0)
        o.l_x, o.l_v, o.l_d, o.l_j = obs.l_x, obs.l_v, obs.l_d, obs.l_j
        o.x, o.v, o.d, o.j = (1.0 if i == k else 0.0 for k in range(4))
        o.drive = 0.0
        o.update(0.0)                       # the plant: at 0, still, no force
        columns.append([o.x, o.v, o.d, o.j])
    return np.array(columns).T


@pytest.mark.parametrize("bandwidth", [5.0, 20.0, 80.0])
def test_the_error_has_a_fourfold_pole_at_the_bandwidth(bandwidth):
    obs = MotionObserver(bandwidth, TS, 0.6, 0.0)
    q = math.exp(-2.0 * math.pi * bandwidth * TS)
    poly = np.poly(error_map(obs))                       # characteristic polynomial
    assert poly == pytest.approx(np.poly([q] * 4), abs=1e-9)


def test_a_plant_the_model_describes_is_tracked_exactly():
    """A 0.6 kg slide with 30 N s/m, driven by a known force, pushed by an unknown constant
    20 N: velocity and environment force converge to the truth."""
    m, b, fe = 0.6, 30.0, 20.0
    obs = MotionObserver(20.0, TS, m, b)
    x, v = 0.05, 0.0
    for k in range(3000):
        f = 5.0 * math.sin(2 * math.pi * 2.0 * k * TS)
        obs.update(x)
        obs.drive_with(f, 0.0)
        # the plant, integrated as the observer predicts it (B v implicit, x trapezoidal)
        v_new = (v + TS * (f + fe) / m) / (1.0 + TS * b / m)
        x, v = x + 0.5 * TS * (v + v_new), v_new
    obs.update(x)
    assert obs.v == pytest.approx(v, abs=1e-9)
    assert obs.environment_force() == pytest.approx(fe, rel=1e-6)


def test_a_piston_held_still_under_a_ramping_force_shows_no_velocity():
    """On a wall (or in static friction) the demand ramps at 200 N/s and the piston does not
    move: with the ramp in its unknown input the observer settles to (almost) no velocity:
    a thousandth of the 3 r / (M~ w^2) that a constant unknown input would leave, and reads
    the held force as environment force."""
    rate, mass, w = 200.0, 0.6, 2 * math.pi * 20.0
    obs = MotionObserver(20.0, TS, mass, 30.0)
    for k in range(2000):
        obs.update(0.05)
        obs.drive_with(rate * k * TS, 0.0)
    assert abs(obs.v) < 1e-3 * 3.0 * rate / (mass * w * w)
    assert obs.environment_force() == pytest.approx(-200.0 * 1999 * TS, rel=1e-3)


@pytest.mark.parametrize("viscous", [0.0, 30.0, 1e5])
def test_the_estimate_stays_bounded_for_any_viscous_estimate(viscous):
    """B~ T / M~ up to 1.7e5: the viscous term is taken implicitly, so the estimate of a
    piston at rest with a noisy reading stays within the reading's range."""
    obs = MotionObserver(20.0, TS, 0.6, viscous)
    rng = np.random.default_rng(1)
    for _ in range(5000):
        obs.update(0.05 + 15e-6 * rng.standard_normal())
        obs.drive_with(0.0, 0.0)
    assert abs(obs.x - 0.05) < 1e-4 and abs(obs.v) < 0.05
