"""Plausibility monitor of the controller's measurements, and its safe state.

A measurement that is not finite, outside its plausible range, or a position that
stays bit-identical while the reference keeps moving (for more than
``frozen_timeout`` of moving reference and ``frozen_motion`` of travel) trips the
monitor.  So does a chamber pressure that stays more than ``tracking_fault_pressure``
from its demand for longer than ``tracking_fault_timeout``: the inner loop has lost
control of that chamber (a stuck spool, lost supply, a burst line); the controller
cannot see the spool, so this is how it notices a stuck valve.  From the position alone a frozen sensor and a piston blocked while the
reference runs on look the same, so a long stall trips it too; the paper's
contact run (0.15 s of ramp beyond the wall) stays well inside the defaults.  It latches: both
chambers are vented (the controller's safe state), and the reason is reported once as a
warning and as the output ``fault``.
"""
from __future__ import annotations

import math

OK, NOT_FINITE, OUT_OF_RANGE, FROZEN, TRACKING_LOST = 0, 1, 2, 3, 4
REASONS = {NOT_FINITE: "not finite", OUT_OF_RANGE: "outside its plausible range", FROZEN: "frozen",
           TRACKING_LOST: "pressure tracking lost"}


class MeasurementMonitor:
    def __init__(self, p: dict):
        self.on = bool(p["monitor_on"])
        margin = p["monitor_x_margin"]
        self.x_range = (-margin, p["stroke"] + margin)
        self.p_range = (0.5 * p["p_atm"], 1.2 * p["p_supply"])
        self.timeout, self.motion, self.ts = p["frozen_timeout"], p["frozen_motion"], p["sample_period"]
        self.track_dp, self.track_timeout = p["tracking_fault_pressure"], p["tracking_fault_timeout"]
        self.fault = OK
        self.message = ""
        self._last_x = self._last_xd = None
        self._frozen_for = 0.0
        self._xd_at_freeze = None
        self._off_demand_for = [0, 0]       # samples each chamber has been far from its demand

    def check(self, u: dict) -> int:
        """Update with one sample's inputs; returns the (latched) fault code."""
        if not self.on or self.fault != OK:
            return self.fault
        x, pa, pb = u["x_meas"], u["pa_meas"], u["pb_meas"]
        (x_lo, x_hi), (p_lo, p_hi) = self.x_range, self.p_range
        if not (x_lo <= x <= x_hi and p_lo <= pa <= p_hi and p_lo <= pb <= p_hi):   # NaN fails too
            return self._trip_implausible(u)
        xd = u["xd"]
        if x != self._last_x:
            self._frozen_for, self._xd_at_freeze = 0.0, xd
        elif xd != self._last_xd:        # frozen position while the reference moves
            self._frozen_for += self.ts
            travel = abs(xd - self._xd_at_freeze)
            if self._frozen_for > self.timeout and travel > self.motion:
                return self._trip(FROZEN, f"x_meas = {x:.6g} m unchanged during {self._frozen_for:.3g} s "
                                          f"of reference motion ({travel * 1e3:.3g} mm)")
        else:
            self._xd_at_freeze = xd      # reference at rest: nothing to compare with
        self._last_x, self._last_xd = x, xd
        return OK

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
        kind = "control lost" if code == TRACKING_LOST else "implausible measurement"
        self.message = f"{kind} ({REASONS[code]}): {detail}; safe state: both chambers vented (valves at 0 V), latched"
        return code

    def get_state(self):
        return [self.fault, self.message, self._last_x, self._last_xd, self._frozen_for, self._xd_at_freeze,
                list(self._off_demand_for)]

    def set_state(self, s):
        (self.fault, self.message, self._last_x, self._last_xd, self._frozen_for,
         self._xd_at_freeze, off) = s
        self._off_demand_for = list(off)
