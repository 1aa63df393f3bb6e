"""Right-hand side of the plant ODE: chambers (6), valves (13)-(14), piston (18).

State vector ``y`` (plain list of floats, index constants below): position,
velocity, both chamber pressures; the full state adds both spools (opening and
rate).  The integrator carries the first four only: the spools have a closed-form
response (``spool``) that it evaluates at each stage (``piston_chamber_rates``);
``derivatives`` is the whole ODE, for the independent reference solver.
The friction *mode* is a discrete state beside it: +1 / -1 while sliding in
+x / -x (Coulomb friction of that direction), 0 while stuck (Karnopp model:
the piston is held as long as the applied force stays inside the breakaway
band).  Within one mode the right-hand side is smooth, so the integrator only
has to locate the mode changes (see ``simulator``).
``native/dynamics.h`` mirrors this module for the compiled plant step (tests/test_plant_native.py
holds the two equal, bit for bit).
"""
from __future__ import annotations

from ..cylinder import Cylinder
from ..gas import OrificeFlow
from .spool import Spool
from .variables import ANR_DENSITY

X, V, PA, PB, ZA, ZDA, ZB, ZDB = range(8)
STATE_NOMINALS = (0.15, 1.0, 1e5, 1e5)
"""Typical magnitudes of the integrated states (x, v, pa, pb), for the absolute error scale."""
SPOOL_NOMINALS = (1.0, 600.0)
"""... and of a spool's opening and rate, for solvers of the whole ODE."""

SLIDE_POS, STUCK, SLIDE_NEG = 1, 0, -1
STICK_EDGE = 5e-324
"""N: the smallest positive double, the break-away event functions' value on the edge of
the stick band, where f_applied - fs_pos (or + fs_neg) is zero but the piston still sticks."""
RATING_SUPPLY = 701325.0
"""Pa: the valve's rating point for leakage (6 bar gauge)."""


def blocked_chamber_pressure(flow: OrificeFlow, p_supply: float, p_atm: float,
                             r_fill: float, r_exhaust: float) -> float:
    """Steady pressure of a blocked chamber fed and bled by two equal orifices: (6) with
    V' = 0 is zero where r_fill psi(Ps, P) = r_exhaust psi(P, Patm) (bisection: the left
    side falls and the right side rises with P)."""
    lo, hi = p_atm, p_supply
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        if r_fill * flow.psi(p_supply, mid) > r_exhaust * flow.psi(mid, p_atm):
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


class PlantModel:
    """Plant equations for one parameter set (a dict of ``PLANT_VARIABLES`` parameters)."""

    def __init__(self, p: dict):
        self.p = dict(p)
        self.cyl = Cylinder(p["bore"], p["rod_diameter"], p["stroke"],
                            p["dead_volume_a"], p["dead_volume_b"])
        self.flow = OrificeFlow(p["kappa"], p["gas_r"], p["gas_temperature"], p["flow_linear_ratio"])
        self.aa, self.ab, self.ar = self.cyl.area_a, self.cyl.area_b, self.cyl.area_rod
        if self.ab <= 0.0:
            raise ValueError(f"rod_diameter = {p['rod_diameter']:g} m must be smaller than "
                             f"bore = {p['bore']:g} m")
        self.rt = p["gas_r"] * p["gas_temperature"]
        self.ps, self.patm = p["p_supply"], p["p_atm"]
        self.p_max = 10.0 * p["p_supply"]
        """Pa: a chamber above this has left the physical range (ten times the supply parameter,
        also once a supply fault has dropped ``ps`` to atmospheric)."""
        if self.ps <= self.patm:
            raise ValueError(f"p_supply = {self.ps:g} Pa must exceed p_atm = {self.patm:g} Pa")
        self.area_max = p["valve_area_max"]
        self.leak_area = self.leak_area_for(p, self.flow)
        self.spool = Spool(p["valve_frequency"], p["valve_damping"])
        self.mass = p["moving_mass"]
        self.b_visc = p["viscous_friction"]
        self.fc_pos, self.fc_neg = p["coulomb_friction_pos"], p["coulomb_friction_neg"]
        self.fs_pos = p["breakaway_ratio"] * self.fc_pos
        self.fs_neg = p["breakaway_ratio"] * self.fc_neg
        self.k_stop, self.c_stop = p["end_stop_stiffness"], p["end_stop_damping"]
        self.wall_on = bool(p["wall_on"])
        self.x_wall, self.k_wall, self.c_wall = p["wall_position"], p["wall_stiffness"], p["wall_damping"]
        self.stroke = self.cyl.stroke
        self.r_fill, self.r_exhaust, self.r_volume = p["r_fill"], p["r_exhaust"], p["r_volume"]

    @staticmethod
    def leak_area_for(p: dict, flow: OrificeFlow) -> float:
        """Effective area of each of the four leak orifices of a valve (two per 3-way half).

        The catalogue leakage is the whole valve's supply consumption with its ports blocked:
        in each half, air leaks from supply into the blocked chamber and on to exhaust,
        through two equal orifices in series.  Half the whole valve's ANR leakage enters
        each half at the chamber's steady pressure, at the rating supply."""
        p_blocked = blocked_chamber_pressure(flow, RATING_SUPPLY, p["p_atm"], p["r_fill"], p["r_exhaust"])
        mass_flow_half = 0.5 * p["valve_leakage"] * ANR_DENSITY
        return mass_flow_half / flow.psi(RATING_SUPPLY, p_blocked)

    def calculated_parameters(self) -> dict:
        """Quantities derived from the parameters, exposed as calculated parameters."""
        rating_out = RATING_SUPPLY - 1e5
        return {"area_a": self.aa, "area_rod": self.ar, "area_b": self.ab,
                "flow_c1": self.flow.c1, "flow_c2": self.flow.c2, "flow_cr": self.flow.cr,
                "valve_leak_area": self.leak_area,
                "valve_nominal_flow": self.area_max * self.flow.psi(RATING_SUPPLY, rating_out) / ANR_DENSITY}

    # --- pieces -----------------------------------------------------------------------
    def chamber_rate(self, z: float, p: float, volume: float, dvolume: float):
        """(dP/dt, net mass flow in) of one chamber with spool opening ``z``, eq. (6).

        Each 3-way valve has a supply and an exhaust orifice; the spool opens one of
        them (signed area, (14)) and both leak.  Air flowing in is counted with
        ``r_fill``, air flowing out with ``r_exhaust``, the volume change with
        ``r_volume``."""
        if volume <= 0.0:
            raise FloatingPointError(f"chamber volume {volume:g} m3 is not positive")
        if z > 1.0:
            z = 1.0
        elif z < -1.0:
            z = -1.0
        area_in = (z if z > 0.0 else 0.0) * self.area_max + self.leak_area
        area_out = (-z if z < 0.0 else 0.0) * self.area_max + self.leak_area
        q_in = area_in * self.flow.psi(self.ps, p)       # (13)-(14) supply -> chamber; reverses if p > ps
        q_out = area_out * self.flow.psi(p, self.patm)   # (13)-(14) chamber -> exhaust; reverses if p < patm
        inflow = (q_in if q_in > 0.0 else 0.0) + (-q_out if q_out < 0.0 else 0.0)
        outflow = (-q_in if q_in < 0.0 else 0.0) + (q_out if q_out > 0.0 else 0.0)
        dp = (self.rt / volume) * (self.r_fill * inflow - self.r_exhaust * outflow) \
            - self.r_volume * p * dvolume / volume                          # (6)
        return dp, q_in - q_out

    def wall_force(self, x: float, v: float) -> float:
        """Fe of the built-in wall (<= 0): spring-damper that pushes, never pulls."""
        if not self.wall_on or x <= self.x_wall:
            return 0.0
        push = self.k_wall * (x - self.x_wall) + self.c_wall * v
        return -push if push > 0.0 else 0.0

    def stop_force(self, x: float, v: float) -> float:
        """Force of the end stops at 0 and at the stroke; pushes, never pulls."""
        if x < 0.0:
            push = -self.k_stop * x - self.c_stop * v
            return push if push > 0.0 else 0.0
        if x > self.stroke:
            push = self.k_stop * (x - self.stroke) + self.c_stop * v
            return -push if push > 0.0 else 0.0
        return 0.0

    def applied_force(self, y, f_ext: float) -> float:
        """All force on the piston but friction: actuator (18) + environment + f_ext."""
        x, v = y[X], y[V]
        return (self.cyl.force(y[PA], y[PB], self.patm)
                + self.wall_force(x, v) + self.stop_force(x, v) + f_ext)

    def friction(self, mode: int, v: float, f_applied: float) -> float:
        """Friction force on the piston for the given mode (N)."""
        if mode == SLIDE_POS:
            return -self.b_visc * v - self.fc_pos
        if mode == SLIDE_NEG:
            return -self.b_visc * v + self.fc_neg
        return -f_applied  # stuck: static friction balances the applied force

    def mode_from_rest(self, f_applied: float) -> int:
        """Friction mode of a piston at rest under ``f_applied`` (Karnopp stick test: it sticks
        while -fs_neg <= f_applied <= fs_pos).  Without breakaway force in either direction the
        band is the single point 0 and there is no stick phase: the piston slides, held by
        viscous friction only (both sliding modes are then the same equation)."""
        if f_applied > self.fs_pos:
            return SLIDE_POS
        if f_applied < -self.fs_neg:
            return SLIDE_NEG
        if self.fs_pos == 0.0 and self.fs_neg == 0.0:
            return SLIDE_POS
        return STUCK

    def break_away_pos(self, f_applied: float) -> float:
        """Event function of a stuck piston breaking away in +x: positive exactly where
        ``mode_from_rest`` has it slide in +x, and never zero, so that it is watched from the
        start (``ode.integrate`` takes a function that starts at zero for an event just
        located): on the edge of the band, f_applied = fs_pos, the piston still sticks."""
        d = f_applied - self.fs_pos
        return d if d != 0.0 else -STICK_EDGE

    def break_away_neg(self, f_applied: float) -> float:
        """Event function of a stuck piston breaking away in -x: negative exactly where
        ``mode_from_rest`` has it slide in -x, and never zero (as ``break_away_pos``)."""
        d = f_applied + self.fs_neg
        return d if d != 0.0 else STICK_EDGE

    # --- the right-hand side ----------------------------------------------------------
    def piston_chamber_rates(self, y, mode: int, z_a: float, z_b: float, f_ext: float):
        """(x', v', pa', pb') for state ``y`` in friction ``mode`` with spool openings
        ``z_a``, ``z_b`` and external force ``f_ext``.

        The integrator's innermost call (about 7 per millisecond): the volumes are
        written out here rather than called."""
        x = y[X]
        v = 0.0 if mode == STUCK else y[V]
        cyl = self.cyl
        va = cyl.dead_volume_a + self.aa * x
        vb = cyl.dead_volume_b + self.ab * (self.stroke - x)
        dpa = self.chamber_rate(z_a, y[PA], va, self.aa * v)[0]
        dpb = self.chamber_rate(z_b, y[PB], vb, -self.ab * v)[0]
        if mode == STUCK:
            acc = 0.0
        else:
            f_app = self.applied_force(y, f_ext)
            acc = (f_app + self.friction(mode, v, f_app)) / self.mass     # (18)
        return [v, acc, dpa, dpb]

    def derivatives(self, y, mode: int, z_cmd_a: float, z_cmd_b: float, f_ext: float):
        """dy/dt of the whole state (piston, chambers and both spools, ``ZA``.. ``ZDB``)
        with held spool commands and force: the ODE an independent solver integrates."""
        rates = self.piston_chamber_rates(y, mode, y[ZA], y[ZB], f_ext)
        return rates + [*self.spool.rates(y[ZA], y[ZDA], z_cmd_a), *self.spool.rates(y[ZB], y[ZDB], z_cmd_b)]
