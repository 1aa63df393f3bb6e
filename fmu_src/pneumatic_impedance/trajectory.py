"""Reference trajectories (xd, xd', xd'') and pressure demands of the paper's experiments.

The fmpy master uses them directly as its source (``harness/paper/scenarios.py``); the
``ReferenceTrajectory`` FMU wraps the same functions for other masters (SSP, Ecos),
so the controller FMU stays a clean component either way.

Every function reads its time rounded to 1 ns (``on_the_ns_grid``): the master's time
t0 + k h and the FMU's, the last step's start plus its length (or a host's accumulated
t += h), differ in the last bit at many steps, and so would xd.  Rounded, both give the
same reference bit for bit."""
from __future__ import annotations

import math
from dataclasses import dataclass

from .model_protocol import ModelDefaults


def on_the_ns_grid(t: float) -> float:
    """``t`` rounded to 1 ns: the same double for every way of computing one instant (t0 + k h,
    a sum of steps), so the reference does not depend on the last bit of the host's clock."""
    return round(t, 9)


@dataclass(frozen=True)
class RampHold:
    """Hold ``start`` until ``t_start``, ramp at ``speed`` to ``end``, then hold (Figs. 6-8)."""

    start: float = 0.020
    end: float = 0.060
    speed: float = 0.030
    t_start: float = 0.5

    def __call__(self, t: float):
        t = on_the_ns_grid(t)
        t_ramp = abs(self.end - self.start) / self.speed
        direction = 1.0 if self.end >= self.start else -1.0
        if t <= self.t_start:
            return self.start, 0.0, 0.0
        if t >= self.t_start + t_ramp:
            return self.end, 0.0, 0.0
        return self.start + direction * self.speed * (t - self.t_start), direction * self.speed, 0.0


@dataclass(frozen=True)
class Sine:
    """``centre + amplitude sin(2 pi f (t - t_start))`` after ``t_start`` (Fig. 5)."""

    centre: float = 0.075
    amplitude: float = 0.050
    frequency: float = 1.5
    t_start: float = 0.0

    def __call__(self, t: float):
        t = on_the_ns_grid(t)
        if t < self.t_start:
            return self.centre, 0.0, 0.0
        w = 2.0 * math.pi * self.frequency
        ph = w * (t - self.t_start)
        return (self.centre + self.amplitude * math.sin(ph), self.amplitude * w * math.cos(ph),
                -self.amplitude * w * w * math.sin(ph))


@dataclass(frozen=True)
class SinePressure:
    """Pressure demands for the pressure mode: chamber a sinusoidal, chamber b constant (Fig. 4)."""

    mean: float = 300e3
    amplitude: float = 50e3
    frequency: float = 10.0
    p_b: float = 200e3

    def __call__(self, t: float):
        t = on_the_ns_grid(t)
        return self.mean + self.amplitude * math.sin(2.0 * math.pi * self.frequency * t), self.p_b


class TrajectorySource(ModelDefaults):
    """Host model of the ReferenceTrajectory FMU: outputs the reference at the master's time
    (a ``model_protocol.Model``; its whole state is the time)."""

    uses_host_time = True

    def __init__(self, params: dict | None = None):
        from .trajectory_variables import TRAJECTORY_VARIABLES, KINDS
        self.params = p = TRAJECTORY_VARIABLES.checked(params or {}, "parameter")
        if KINDS[p["kind"] - 1] == "ramp_hold":
            self.position = RampHold(p["x_start"], p["x_end"], p["speed"], p["t_start"])
        else:
            self.position = Sine(p["centre"], p["amplitude"], p["frequency"], p["t_start"])
        self.pressure = SinePressure(p["pa_mean"], p["pa_amplitude"], p["pa_frequency"], p["pb_mean"])
        self.t = 0.0
        self.calculated = {}
        self._update()

    def _update(self):
        xd, xd_dot, xd_ddot = self.position(self.t)
        pad, pbd = self.pressure(self.t)
        self.outputs = {"xd": xd, "xd_dot": xd_dot, "xd_ddot": xd_ddot, "pa_demand": pad, "pb_demand": pbd}

    def advance(self, h: float, inputs: dict, t_end: float | None = None) -> None:
        # rounded to 1 ns (as the functions round it again): masters that accumulate time
        # (t += h) then hit the ramp's corners at the same step as masters that count ticks
        self.t = on_the_ns_grid(self.t + h if t_end is None else t_end)
        self._update()

    def feedthrough(self, inputs: dict) -> dict:
        return self.outputs

    def retune(self, name, value):
        raise KeyError(f"{name}: the trajectory has no tunable parameters")

    def get_state(self) -> dict:
        return {"t": self.t}

    def set_state(self, s: dict) -> None:
        self.t = s["t"]
        self._update()
