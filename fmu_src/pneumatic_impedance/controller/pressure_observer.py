"""Chamber pressure observer: the pressure the loop feeds back, from the chamber model (6)-(7)
driven by the valve flow (13)-(14) that the loop itself commanded, corrected by the
pressure sensor.

Fed back raw, the sensor's noise (3.4 kPa for a 0.25 % transducer) reaches the valve
command through the loop's gain (2 lambda + the boundary layer's pole) / b and the spool
compensation's rise above the spool frequency: volts of chatter above 50 Hz, the valves
at their limits for much of the time.  A low-pass on the reading would cut the noise but
lag the loop.  The observer predicts each sample's pressure from the flow the valve
passed in the last period, so a command's effect appears without lag, and corrects the
prediction from the sensor with two error poles at ``fo``: the noise is filtered at
``fo`` while what the model knows is not delayed.  What the model does not know (null
leakage, heat transfer, a valve that is not the one modelled) is a pressure rate ``w``
that the observer estimates too, so that its estimate has no steady error and the loop,
which regulates the estimate, regulates the pressure.
"""
from __future__ import annotations

import math

from ..gas import OrificeFlow


class PressureObserver:
    """One chamber.  ``delay`` is the number of samples from a command to the valve, 1 with
    the controller's computational delay, else 0: the area computed at sample k acts from
    sample k + ``delay`` on."""

    __slots__ = ("flow", "ps", "patm", "ts", "gain_p", "gain_w", "delay", "p", "w", "rate", "gain_b", "acting",
                 "waiting")

    def __init__(self, cutoff_hz: float, sample_period: float, flow: OrificeFlow, p_supply: float,
                 p_atm: float, delay: int):
        self.flow, self.ps, self.patm, self.ts = flow, p_supply, p_atm, sample_period
        q = math.exp(-2.0 * math.pi * cutoff_hz * sample_period)
        # error dynamics z^2 - (2 - gp - gw) z + (1 - gp): a double pole at q
        self.gain_p, self.gain_w = 1.0 - q * q, (1.0 - q) ** 2
        self.delay = delay
        self.p = None           # the estimate; None until the first reading
        self.w = 0.0            # the pressure rate the model does not know (Pa/s)
        self.rate = 0.0         # f of (7) at the last sample
        self.gain_b = 0.0       # b of (7) at the last sample
        self.acting = 0.0       # the area acting during the period to the next sample
        self.waiting = 0.0      # with a delay: the area commanded last, acting from the next sample on

    def update(self, p_meas: float) -> float:
        """The estimate at this sample, from the last one, the flow of the area acting
        during the period since, and the reading ``p_meas``."""
        if self.p is None:
            self.p = p_meas
            return self.p
        mdot = self.flow.valve_mass_flow(self.acting, self.p, self.ps, self.patm)           # (13)-(14)
        predicted = self.p + self.ts * (self.rate + self.gain_b * mdot + self.w)            # (6)
        innovation = p_meas - predicted
        self.p = predicted + self.gain_p * innovation
        self.w += self.gain_w * innovation / self.ts
        return self.p

    def commanded(self, area: float, rate: float, gain_b: float) -> None:
        """This sample's area and the chamber's f and b of (7), for the next prediction."""
        if self.delay:
            self.acting, self.waiting = self.waiting, area
        else:
            self.acting = area
        self.rate, self.gain_b = rate, gain_b

    def get_state(self):
        return [self.p, self.w, self.rate, self.gain_b, self.acting, self.waiting]

    def set_state(self, s):
        self.p, self.w, self.rate, self.gain_b, self.acting, self.waiting = s
