"""The spool's closed-form response against an independent solver of its ODE, for
under-, critically and over-damped spools, near critical damping, and long steps."""
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fmu_src.pneumatic_impedance.plant.spool import Spool


def numerical(spool, z0, zd0, z_cmd, tau):
    sol = solve_ivp(lambda t, y: spool.rates(y[0], y[1], z_cmd), (0.0, tau), [z0, zd0],
                    method="DOP853", rtol=1e-13, atol=[1e-15, 1e-12])
    return sol.y[0, -1], sol.y[1, -1]


@pytest.mark.parametrize("damping", [0.05, 0.7, 0.999999, 1.0, 1.000001, 1.3, 10.0])
@pytest.mark.parametrize("tau", [1e-4, 1e-3, 5e-3, 3e-2])
def test_closed_form_response_equals_the_integrated_ode(damping, tau):
    spool = Spool(95.0, damping)
    for z0, zd0, z_cmd in ((0.0, 0.0, 0.6), (0.4, -150.0, -0.8), (-1.0, 300.0, 0.0)):
        z, zd = spool.response(z0, zd0, z_cmd, tau)
        z_ref, zd_ref = numerical(spool, z0, zd0, z_cmd, tau)
        assert z == pytest.approx(z_ref, abs=1e-10)
        assert zd == pytest.approx(zd_ref, abs=1e-7)


def test_the_response_starts_at_the_initial_state_and_settles_at_the_command():
    for damping in (0.3, 1.0, 4.0):
        spool = Spool(95.0, damping)
        assert spool.response(0.2, 40.0, -0.5, 0.0) == pytest.approx((0.2, 40.0), abs=1e-15)
        z, zd = spool.response(0.2, 40.0, -0.5, 1.0)          # 95 periods later
        assert z == pytest.approx(-0.5, abs=1e-12) and abs(zd) < 1e-9


def test_a_long_step_of_a_heavily_damped_spool_stays_finite():
    spool = Spool(95.0, 10.0)                                  # the range's upper end
    z, zd = spool.response(1.0, 0.0, 0.0, 100.0)
    assert math.isfinite(z) and math.isfinite(zd) and abs(z) < 1e-3


def test_the_held_coefficients_give_the_same_opening_as_the_response():
    spool = Spool(95.0, 0.7)
    z_cmd, e0, g0 = spool.held(0.3, -20.0, 0.9)
    for tau in np.linspace(0.0, 2e-3, 9):
        c, s = spool.basis(tau)
        assert z_cmd + c * e0 + s * g0 == spool.response(0.3, -20.0, 0.9, tau)[0]
