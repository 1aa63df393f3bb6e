"""Outer loop: impedance laws (20) and (3)-(4), friction compensation (25)-(26), the
environment force from (18), and the pressure split (22)-(24) within what supply and
atmosphere allow."""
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


def model_force(a, v, mass_est, viscous_est, ff_est):
    """The force (18) asks for to move the estimated plant with acceleration ``a`` and
    velocity ``v`` in free space."""
    return mass_est * a + viscous_est * v + ff_est                                   # (18)


def environment_force(a, v, f_actuator, mass_est, viscous_est, ff_est):
    """Fe~ from the plant model (18), M~ x'' + B~ x' + Ff~ = F + Fe, with the actuator force
    F the chamber pressures give: no load cell."""
    return model_force(a, v, mass_est, viscous_est, ff_est) - f_actuator            # (18)


def split_within_limits(fd: float, psum: float, cyl: Cylinder, p_atm: float, p_supply: float):
    """Pressure demands for the force ``fd`` inside [p_atm, p_supply]: the split (24) where it
    fits; where one demand leaves the range it is held at its limit and the other is solved
    from (23) alone (Psum (22) gives way, the force does not); where both are at a limit the
    force saturates.  Returns (pad, pbd, saturation), saturation +1 / -1 when ``fd`` exceeds
    what the chambers can give in +x / -x, else 0."""
    pad, pbd = pressure_split(fd, psum, cyl, p_atm)                                   # (24)
    lo, hi = p_atm, p_supply
    if lo <= pad <= hi and lo <= pbd <= hi:
        return pad, pbd, 0
    aa, ab, ar = cyl.area_a, cyl.area_b, cyl.area_rod

    def clamp(p):
        return lo if p < lo else (hi if p > hi else p)
    if not lo <= pbd <= hi:      # hold pbd at its limit, pad from (23)
        pa, pb = (fd + clamp(pbd) * ab + p_atm * ar) / aa, clamp(pbd)                     # (23)
        if lo <= pa <= hi:
            return pa, pb, 0
    if not lo <= pad <= hi:      # hold pad at its limit, pbd from (23)
        pa, pb = clamp(pad), (clamp(pad) * aa - p_atm * ar - fd) / ab                     # (23)
        if lo <= pb <= hi:
            return pa, pb, 0
    pa, pb = (hi, lo) if fd > 0.0 else (lo, hi)    # the force the chambers can give at most
    return pa, pb, (1 if fd > 0.0 else -1)


def force_range(cyl: Cylinder, p_atm: float, p_supply: float):
    """(F_min, F_max): the actuator force (18) with both chambers inside [p_atm, p_supply]."""
    return cyl.force(p_atm, p_supply, p_atm), cyl.force(p_supply, p_atm, p_atm)         # (18)


def clamp_demands(pad: float, pbd: float, p_atm: float, p_supply: float):
    """Clamp both demands to [p_atm, p_supply], what the valves can reach."""
    def clamp(p):
        return p_atm if p < p_atm else (p_supply if p > p_supply else p)
    return clamp(pad), clamp(pbd)
