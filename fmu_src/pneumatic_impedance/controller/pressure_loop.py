"""Inner loop: sliding-mode pressure control of one chamber, eqs. (7)-(12),
inverted through the valve flow model (13)-(17) to a signed orifice area, on the pressure
of a ``PressureObserver`` (or the reading itself where the observer is off)."""
from __future__ import annotations

from ..gas import OrificeFlow
from .filters import DifferentiatingFilter
from .pressure_observer import PressureObserver


def invert_flow(u: float, p: float, flow: OrificeFlow, p_supply: float, p_atm: float,
                area_max: float):
    """Signed effective area that passes the mass flow ``u`` into a chamber at ``p``,
    eq. (17), saturated at +-``area_max``.  Returns ``(area, saturated)``.

    Where the flow cannot be had at all (u > 0 with p >= p_supply, or u < 0 with
    p <= p_atm) the valve is closed, saturated: opening it would make the flow run the
    other way, against the demand.
    """
    if u >= 0.0:
        psi = flow.psi(p_supply, p)          # (17), A >= 0: supply -> chamber
    else:
        psi = flow.psi(p, p_atm)             # (17), A < 0: chamber -> exhaust
    if psi <= 0.0:
        return 0.0, u != 0.0
    area = u / psi
    if area > area_max:
        return area_max, True
    if area < -area_max:
        return -area_max, True
    return area, False


class SlidingModePressureLoop:
    """Tracks a pressure demand in one chamber; one instance per chamber."""

    def __init__(self, flow: OrificeFlow, p_supply: float, p_atm: float, rt: float, r_poly: float,
                 lam: float, k_switch: float, boundary_layer_pole: float, area_max: float,
                 sample_period: float, demand_rate_cutoff: float, observer_cutoff: float = 0.0,
                 command_delay: int = 1):
        self.flow, self.ps, self.patm = flow, p_supply, p_atm
        self.rt, self.r = rt, r_poly
        self.lam, self.k_switch, self.pole = lam, k_switch, boundary_layer_pole
        self.phi = 0.0  # boundary layer of the last sample (Pa), K b(V) / pole
        self.area_max, self.ts = area_max, sample_period
        self.demand_rate = DifferentiatingFilter(demand_rate_cutoff, sample_period)
        self.observer = (PressureObserver(observer_cutoff, sample_period, flow, p_supply, p_atm, command_delay)
                         if observer_cutoff > 0.0 else None)
        self.i1 = 0.0   # integral of e
        self.i2 = 0.0   # double integral of e
        self.s = 0.0

    def sat(self, s: float) -> float:
        """sgn(s), smoothed to s/phi inside the boundary layer |s| < phi (no layer, K = 0: 0)."""
        if self.phi <= 0.0:
            return 0.0
        r = s / self.phi
        return -1.0 if r < -1.0 else (1.0 if r > 1.0 else r)

    def observe(self, p_meas: float) -> float:
        """The pressure this sample feeds back: the observer's estimate from the reading
        ``p_meas``, or the reading itself where the observer is off."""
        return p_meas if self.observer is None else self.observer.update(p_meas)

    def update(self, p: float, p_demand: float, volume: float, dvolume: float, p_feedforward: float) -> float:
        """One sample: the pressure ``observe`` gave, the demand, the chamber volume and its
        rate -> signed area.  Pd' of (12) is the rate of ``p_feedforward``: the demand itself,
        or the part of it that the reference motion asks for (controller.py)."""
        lam, ts = self.lam, self.ts
        observer = self.observer
        pd_dot = self.demand_rate.update(p_feedforward)
        f = -self.r * p * dvolume / volume                 # (7) f = -r P V'/V
        b = self.r * self.rt / volume                      # (7) b = r R T / V
        # inside the layer the switching term gives s' = -(K b / phi) s: a layer scheduled with
        # the chamber volume, phi = K b / pole, keeps that pole where it is at every position
        # (b, the gain (6) gives the valve flow, varies tenfold over the stroke)
        self.phi = self.k_switch * b / self.pole
        e = p - p_demand                                   # e = P - Pd
        i1 = self.i1 + e * ts
        i2 = self.i2 + i1 * ts
        self.s = e + 2.0 * lam * i1 + lam * lam * i2       # (8)
        u = (pd_dot - f - 2.0 * lam * e - lam * lam * i1) / b - self.k_switch * self.sat(self.s)  # (12)
        area, saturated = invert_flow(u, p, self.flow, self.ps, self.patm, self.area_max)  # (17)
        if observer is not None:
            observer.commanded(area, f, b)
        # anti-windup: freeze the integrals while the valve is saturated (or closed because
        # the flow asked for cannot be had) and the error would drive it further that way
        # (e < 0 wants inflow, e > 0 outflow)
        if not (saturated and ((u > 0.0 and e < 0.0) or (u < 0.0 and e > 0.0))):
            self.i1 = i1
            # the double integral stops while the switching term is saturated (|s| beyond the
            # boundary layer) and would carry s further out: a steady flow that the switching
            # gain cannot cover (the valve's null leakage, say) is then held by i1 alone, and
            # s stays near the layer instead of growing without end (which left sgn(s) stuck
            # as a bias that takes seconds to unwind when the flow reverses)
            if not (abs(self.s) > self.phi and (i1 > 0.0) == (self.s > 0.0)):
                self.i2 = i2
        return area

    def get_state(self):
        return [self.i1, self.i2, self.s, self.demand_rate.get_state(),
                self.observer.get_state() if self.observer is not None else None]

    def set_state(self, s):
        self.i1, self.i2, self.s, rate, observer = s
        self.demand_rate.set_state(rate)
        if self.observer is not None:
            self.observer.set_state(observer)
