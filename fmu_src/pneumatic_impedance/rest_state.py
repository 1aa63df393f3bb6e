"""The plant's initial state for a start without a jump, from the merged parameters.

At rest at the reference's first point the impedance law asks for Fd = 0, so the
controller's split (22)-(24) demands Pad + Pbd = Psum with zero force on its model of the
cylinder; in pressure mode it demands the first pressure demands.  Starting the chambers
at exactly those demands leaves the pressure loops nothing to correct at t = 0.  The
controller's own parameters (Psum and its model of the geometry and the gas) decide the
demands, so this reads the controller's merged parameters, never a default of its own.
"""
from __future__ import annotations

from typing import Mapping, Optional, Tuple

from .controller.impedance_loop import clamp_demands, pressure_split
from .controller.variables import CONTROLLER_VARIABLES
from .cylinder import Cylinder


def rest_state(controller: Mapping[str, object], x0: float,
               pressure_demands: Optional[Tuple[float, float]] = None) -> dict:
    """Plant parameters x0, v0, pa0, pb0: at rest at ``x0`` with the chamber pressures the
    controller demands there (``pressure_demands``: the first demands of pressure mode).

    ``controller``: the controller's parameter overrides (merged here with its declared
    defaults and range-checked)."""
    p = CONTROLLER_VARIABLES.checked(dict(controller), "parameter")
    if pressure_demands is not None:
        pad, pbd = pressure_demands
    else:
        pad, pbd = pressure_split(0.0, p["psum"], Cylinder.from_parameters(p), p["p_atm"])  # (22)-(24), Fd = 0
    pa0, pb0 = clamp_demands(pad, pbd, p["p_atm"], p["p_supply"])
    return {"x0": float(x0), "v0": 0.0, "pa0": float(pa0), "pb0": float(pb0)}
