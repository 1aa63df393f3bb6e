"""Declarations of the ReferenceTrajectory FMU's variables."""
from __future__ import annotations

from .declarations import Declarations, Var

P, O = "parameter", "output"
KINDS = ("ramp_hold", "sine")

TRAJECTORY_VARIABLES = Declarations((
    Var("kind", P, "1", "1 = ramp_hold: hold x_start, ramp at speed to x_end from t_start (Figs. 6-8); "
        "2 = sine: centre + amplitude sin(2 pi frequency (t - t_start)) (Fig. 5)", 1, type="Integer", labels=KINDS),
    Var("x_start", P, "m", "Ramp: start position", 0.020, -1.0, 11.0),
    Var("x_end", P, "m", "Ramp: end position", 0.060, -1.0, 11.0),
    Var("speed", P, "m/s", "Ramp: speed", 0.030, 0.0, 100.0, strict_min=True),
    Var("t_start", P, "s", "Time the motion starts", 0.5, 0.0, 1e6),
    Var("centre", P, "m", "Sine: centre", 0.075, -1.0, 11.0),
    Var("amplitude", P, "m", "Sine: amplitude", 0.050, 0.0, 10.0),
    Var("frequency", P, "Hz", "Sine: frequency", 1.5, 0.0, 1e4),
    Var("pa_mean", P, "Pa", "Pressure demand of chamber a: mean (controller's pressure mode)", 200e3, 0.0, 1e7),
    Var("pa_amplitude", P, "Pa", "Pressure demand of chamber a: amplitude", 0.0, 0.0, 1e7),
    Var("pa_frequency", P, "Hz", "Pressure demand of chamber a: frequency", 10.0, 0.0, 1e4),
    Var("pb_mean", P, "Pa", "Pressure demand of chamber b (constant)", 200e3, 0.0, 1e7),
    Var("xd", O, "m", "Desired position"),
    Var("xd_dot", O, "m/s", "Desired velocity"),
    Var("xd_ddot", O, "m/s2", "Desired acceleration"),
    Var("pa_demand", O, "Pa", "Pressure demand of chamber a, absolute", nominal=1e5),
    Var("pb_demand", O, "Pa", "Pressure demand of chamber b, absolute", nominal=1e5),
))
