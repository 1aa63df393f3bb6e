"""Plausibility monitor of the controller's measurements and commands, and its safe state.

A measurement that is not finite or outside its plausible range trips the monitor.  So
does a chamber pressure that stays more than ``tracking_fault_pressure`` from its demand for
longer than ``tracking_fault_timeout``: the inner loop has lost control of that chamber (a
stuck spool, lost supply, a burst line); the controller cannot see the spool, so this is
how it notices a stuck valve.

Frozen position.  A position that stays bit-identical while the reference keeps moving
(for more than ``frozen_timeout`` of moving reference and ``frozen_motion`` of travel) is a
frozen sensor only where nothing explains the stall.  A piston that stands still because
it is blocked (a wall, an end stop, a load) shows it in its pressures: the actuator force
they give, F = pa Aa - pb Ab - patm Ar (18), presses in the direction of the reference's
travel by more than the Coulomb friction the controller assumes there (``fc_pos_est`` /
``fc_neg_est``), or the force demand is saturated that way (then the supply is what is
missing, and the saturation warning says so).  A sample whose stall is explained so does
not count towards ``frozen_timeout``; a sample counts where the force does not press
beyond friction, or where the pressure readings have not changed either since the stall
began (a dead acquisition explains nothing).  The limit of this: the loop's own answer to
a frozen reading is to push harder (it sees the reference run away), so a frozen reading
of a piston that is then driven against an obstacle looks, from the measurements, like
that obstacle at the frozen position; it is caught while the force has not yet built up
beyond friction, or not at all.

Valve oscillation.  The valve commands are taken as the spool follows them (two
first-order lags at the spool's bandwidth ``valve_frequency_est``: the sample-to-sample
chatter that noisy measurements give the sliding-mode loop does not move the spool).  A
reversal is a swing of that command by more than ``oscillation_amplitude`` (peak to peak,
volts) against its last extreme; reversals of one
valve that follow each other within half of ``oscillation_time`` (an oscillation faster
than 1 / ``oscillation_time``) make a run, and a run of at least four reversals (two
periods) lasting longer than ``oscillation_time`` is a sustained oscillation: a limit cycle
of the valves (an unstable or marginal loop), not the few swings of a transient.  It is
reported once as a warning; with ``vent_on_oscillation`` it trips the monitor instead.

A trip latches: both chambers are vented (the controller's safe state), and the reason is
reported once as a warning and as the output ``fault``.
"""
from __future__ import annotations

import math

from ..cylinder import Cylinder

OK, NOT_FINITE, OUT_OF_RANGE, FROZEN, TRACKING_LOST, OSCILLATION = 0, 1, 2, 3, 4, 5
REASONS = {NOT_FINITE: "not finite", OUT_OF_RANGE: "outside its plausible range", FROZEN: "frozen",
           TRACKING_LOST: "pressure tracking lost", OSCILLATION: "valve commands oscillating"}
MIN_REVERSALS = 4
"""Reversals (two periods) an oscillation needs besides its duration."""


class MeasurementMonitor:
    def __init__(self, p: dict, messages: list | None = None):
        self.on = bool(p["monitor_on"])
        margin = p["monitor_x_margin"]
        self.x_range = (-margin, p["stroke"] + margin)
        self.p_range = (0.5 * p["p_atm"], 1.2 * p["p_supply"])
        self.timeout, self.motion, self.ts = p["frozen_timeout"], p["frozen_motion"], p["sample_period"]
        self.track_dp, self.track_timeout = p["tracking_fault_pressure"], p["tracking_fault_timeout"]
        self.cyl, self.p_atm = Cylinder.from_parameters(p), p["p_atm"]
        self.friction = (p["fc_pos_est"], p["fc_neg_est"])
        self.swing, self.swing_time = p["oscillation_amplitude"], p["oscillation_time"]
        # the commands as the spool follows them: two first-order lags at its bandwidth
        self.spool_gain = 1.0 - math.exp(-2.0 * math.pi * p["valve_frequency_est"] * self.ts)
        self._spool = [[None, None], [None, None]]
        self.vent_on_oscillation = bool(p["vent_on_oscillation"])
        self.messages = [] if messages is None else messages   # warnings that do not trip
        self.fault = OK
        self.message = ""
        self._last_x = self._last_xd = self._last_p = None
        self._frozen_for = 0.0
        self._xd_at_freeze = None
        self._p_alive = False               # a pressure reading changed since the stall began
        self._off_demand_for = [0, 0]       # samples each chamber has been far from its demand
        self._n = 0                         # samples checked
        self._valves = [[0, None, None, 0, None] for _ in range(2)]   # direction, extreme, run start,
        # reversals, and the lowest value before the first swing
        self._last_reversal = [None, None]
        self.oscillation_reported = False

    def check(self, u: dict, last: dict | None = None) -> int:
        """Update with one sample's inputs and the outputs of the sample before (``last``:
        its valve commands and force saturation); returns the (latched) fault code."""
        if not self.on or self.fault != OK:
            return self.fault
        x, pa, pb = u["x_meas"], u["pa_meas"], u["pb_meas"]
        (x_lo, x_hi), (p_lo, p_hi) = self.x_range, self.p_range
        if not (x_lo <= x <= x_hi and p_lo <= pa <= p_hi and p_lo <= pb <= p_hi):   # NaN fails too
            return self._trip_implausible(u)
        self._n += 1
        if last is not None and self._check_oscillation(last["u_valve_a"], last["u_valve_b"]):
            return self.fault
        xd = u["xd"]
        if x != self._last_x:
            self._frozen_for, self._xd_at_freeze, self._p_alive = 0.0, xd, False
        else:
            self._p_alive = self._p_alive or (pa, pb) != self._last_p
            if xd != self._last_xd:      # frozen position while the reference moves
                travel = xd - self._xd_at_freeze
                force = self.cyl.force(pa, pb, self.p_atm)
                saturation = last["force_saturated"] if last is not None else 0
                if not self._stall_explained(travel, force, saturation):
                    self._frozen_for += self.ts
                if self._frozen_for > self.timeout and abs(travel) > self.motion:
                    why = (f"actuator force {force:.3g} N not pressing beyond friction in the direction "
                           "of travel" if self._p_alive else "pressure readings frozen too")
                    return self._trip(FROZEN, f"x_meas = {x:.6g} m unchanged during {self._frozen_for:.3g} s "
                                              f"of reference motion ({abs(travel) * 1e3:.3g} mm), {why}")
            else:
                self._xd_at_freeze = xd  # reference at rest: nothing to compare with
        self._last_x, self._last_xd, self._last_p = x, xd, (pa, pb)
        return OK

    def _stall_explained(self, travel: float, force: float, saturation: int) -> bool:
        """A piston standing still while the reference moved by ``travel`` is blocked, not
        misread, if the pressures press it that way beyond friction or the demand saturates."""
        if travel == 0.0 or not self._p_alive:
            return False
        d = 1 if travel > 0.0 else -1
        if saturation == d:
            return True
        return d * force > self.friction[0 if d > 0 else 1]

    def _check_oscillation(self, ua: float, ub: float) -> bool:
        """Count the valve command reversals; True if a sustained oscillation trips the monitor.
        Once an oscillation has been reported there is nothing more to say: no more counting."""
        if self.oscillation_reported:
            return False
        g = self.spool_gain
        for i, u in enumerate((ua, ub)):
            lags = self._spool[i]
            for j in range(2):
                lags[j] = u if lags[j] is None else lags[j] + g * (u - lags[j])
                u = lags[j]
            v = self._valves[i]
            direction, extreme = v[0], v[1]
            if extreme is None:
                v[1] = v[4] = u          # until a first swing: the highest and lowest value
                continue
            if direction == 0:
                v[1], v[4] = max(extreme, u), min(v[4], u)
                if v[1] - v[4] > self.swing:   # the first swing sets the direction
                    v[0], v[1] = (1 if u == v[1] else -1), u
                continue
            if direction > 0 and u >= extreme or direction < 0 and u <= extreme:
                v[1] = u                 # further the same way: a new extreme
                continue
            if abs(u - extreme) <= self.swing:
                continue
            v[0], v[1] = -direction, u    # a reversal: the command swung back by more than the amplitude
            last = self._last_reversal[i]
            if last is None or (self._n - last) * self.ts > 0.5 * self.swing_time:
                v[2], v[3] = self._n, 0   # too long since the last one: a new run
            v[3] += 1
            self._last_reversal[i] = self._n
            lasted = (self._n - v[2]) * self.ts
            if v[3] >= MIN_REVERSALS and lasted > self.swing_time and not self.oscillation_reported:
                self.oscillation_reported = True
                detail = (f"u_valve_{'ab'[i]} reversed {v[3]} times by more than {self.swing:.3g} V within "
                          f"{lasted:.3g} s (a sustained valve oscillation: the loop is unstable or marginal)")
                if self.vent_on_oscillation:
                    self._trip(OSCILLATION, detail)
                    return True
                self.messages.append(f"{detail}; vent_on_oscillation = false: warning only, reported once")
        return False

    def _trip_implausible(self, u: dict) -> int:
        """Trip on the first measurement that is not finite or out of its range."""
        ranges = (("x_meas", self.x_range), ("pa_meas", self.p_range), ("pb_meas", self.p_range))
        for name, (lo, hi) in ranges:
            value = u[name]
            if not math.isfinite(value):
                return self._trip(NOT_FINITE, f"{name} = {value!r}")
            if not lo <= value <= hi:
                return self._trip(OUT_OF_RANGE, f"{name} = {value:.6g} outside [{lo:.6g}, {hi:.6g}]")
        raise AssertionError("a measurement outside its range was not found again")

    def check_tracking(self, pa: float, pb: float, pad: float, pbd: float) -> int:
        """Update with one sample's chamber pressures and their demands; returns the fault code."""
        if not self.on or self.fault != OK:
            return self.fault
        off, dp, ts = self._off_demand_for, self.track_dp, self.ts
        for i, p, pd in ((0, pa, pad), (1, pb, pbd)):
            off[i] = off[i] + 1 if abs(p - pd) > dp else 0
            if off[i] * ts > self.track_timeout:
                return self._trip(TRACKING_LOST, f"p{'ab'[i]}_meas = {p:.6g} Pa stayed more than "
                                  f"{dp:.6g} Pa from its demand {pd:.6g} Pa for "
                                  f"{off[i] * ts:.3g} s (stuck valve, lost supply or a leak)")
        return OK

    def _trip(self, code: int, detail: str) -> int:
        self.fault = code
        kind = {TRACKING_LOST: "control lost", OSCILLATION: "control unstable"}.get(code, "implausible measurement")
        self.message = f"{kind} ({REASONS[code]}): {detail}; safe state: both chambers vented (valves at 0 V), latched"
        return code

    def get_state(self):
        return [self.fault, self.message, self._last_x, self._last_xd, self._frozen_for, self._xd_at_freeze,
                list(self._off_demand_for), None if self._last_p is None else list(self._last_p), self._p_alive,
                self._n, [list(v) for v in self._valves], list(self._last_reversal), self.oscillation_reported,
                [list(lags) for lags in self._spool]]

    def set_state(self, s):
        (self.fault, self.message, self._last_x, self._last_xd, self._frozen_for, self._xd_at_freeze, off,
         last_p, self._p_alive, self._n, valves, last_reversal, self.oscillation_reported, spool) = s
        self._spool = [list(lags) for lags in spool]
        self._off_demand_for = list(off)
        self._last_p = None if last_p is None else tuple(last_p)
        self._valves = [list(v) for v in valves]
        self._last_reversal = list(last_reversal)
