"""The closed loop's wiring, as data: one list, also the source of the SSP file.

Connected signals carry the same name on both sides ("same name everywhere").
``reference`` is the master-side source of the desired trajectory.
"""
from __future__ import annotations

from ..cosim.connections import wire

CLOSED_LOOP = tuple(
    wire("plant", "controller", "x_meas", "pa_meas", "pb_meas", "f_loadcell")
    + wire("controller", "plant", "u_valve_a", "u_valve_b")
    + wire("reference", "controller", "xd", "xd_dot", "xd_ddot", "pa_demand", "pb_demand")
)
"""Plant sensors -> controller, controller valve commands -> plant, reference -> controller."""
