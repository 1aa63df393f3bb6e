"""Outer loop: impedance laws (20) and (3)-(4), friction compensation (25)-(26)
and the pressure split (22)-(24)."""
from __future__ import annotations

from ..cylinder import Cylinder


def friction_compensation(xd_dot: float, fc_pos: float, fc_neg: float) -> float:
    """Ff~ of (25)-(26) with positive friction magnitudes.

    The paper prints Ff~ = -Fc sgn(xd'); with Fc a positive magnitude, the
    compensation must act in the direction of the desired motion to cancel the
    friction of (18), so here Ff~ = +Fcpos for xd' > 0, -Fcneg for xd' < 0, 0 at rest.
    """
    if xd_dot > 0.0:
        return fc_pos
    if xd_dot < 0.0:
        return -fc_neg
    return 0.0


def impedance_force(x, v, a, xd, xd_dot, xd_ddot, m, b, k, mass_est, viscous_est, ff_est):
    """Desired actuator force (20) from position, velocity and acceleration estimates."""
    return ((mass_est - m) * a + (viscous_est - b) * v - k * (x - xd)
            + m * xd_ddot + b * xd_dot + ff_est)                                     # (20)


def loadcell_impedance_force(x, v, xd, xd_dot, xd_ddot, fe, m, b, k, mass_est, viscous_est, ff_est):
    """Classic impedance law (3)-(4) with the measured environment force ``fe``
    (force of the environment on the actuator, so fe = -f_loadcell)."""
    q = mass_est / m * (fe - b * (v - xd_dot) - k * (x - xd) + m * xd_ddot)        # (4)
    return -fe + viscous_est * v + q + ff_est                                        # (3)


def pressure_split(fd: float, psum: float, cyl: Cylinder, p_atm: float):
    """Pressure demands (Pad, Pbd) with Pad + Pbd = Psum (22) giving force Fd (23): eq. (24)."""
    pad = (fd + psum * cyl.area_b + p_atm * cyl.area_rod) / (cyl.area_a + cyl.area_b)  # (24)
    return pad, psum - pad                                                            # (22)


def clamp_demands(pad: float, pbd: float, p_atm: float, p_supply: float):
    """Clamp both demands to [p_atm, p_supply], what the valves can reach."""
    def clamp(p):
        return p_atm if p < p_atm else (p_supply if p > p_supply else p)
    return clamp(pad), clamp(pbd)
