"""The sampled closed loop linearised at rest: how stable the controller is, and where.

    python -m harness.tools.linearise [--masses 0.25,0.5,1,2,4] [--positions 0.01,0.075,0.14]

Plant and controller (the plain-Python models, no FMI) are coupled sample by sample as any
master couples the FMUs with the controller's default timing.  The loop is settled at rest
at a position (in free motion, or pressed 5 mm into a wall) with a heavy viscous friction
(the rest state does not depend on it), then linearised with the plant's own friction but
no Coulomb friction (stiction would hide a small-signal instability: the worst case): the
Jacobian of the one-sample map of the whole state, plant and controller, by finite
differences.  Its spectral radius below 1 means the loop returns to rest after any small
disturbance; above 1 it oscillates at the frequency of the eigenvalue's angle.
"""
from __future__ import annotations

import argparse
import copy
import math

import numpy as np

from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.impedance_loop import pressure_split
from fmu_src.pneumatic_impedance.cylinder import Cylinder
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES

NOT_STATE = ("t", "h", "h_last", "last_rates", "rng", "outputs", "before_sample", "sample_inputs",
             "phase", "tunable", "n_samples", "n_events", "ps", "pending")
"""Entries of the models' states that are bookkeeping, not dynamics."""


class SampledLoop:
    """Plant and controller at rest at ``x0`` with the reference held at ``xd``."""

    def __init__(self, x0: float, xd: float, plant: dict, controller: dict, step: float = 1e-3):
        p = {**PLANT_VARIABLES.defaults("parameter"), **plant}
        cyl = Cylinder(p["bore"], p["rod_diameter"], p["stroke"], p["dead_volume_a"], p["dead_volume_b"])
        pa0, pb0 = pressure_split(0.0, controller.get("psum", 400e3), cyl, p["p_atm"])
        self.plant = PlantSimulator({**plant, "x0": x0, "pa0": pa0, "pb0": pb0})
        self.controller = ImpedanceController(controller)
        self.xd, self.step_size = xd, step

    def step(self) -> None:
        o = self.plant.outputs
        u = dict(xd=self.xd, xd_dot=0.0, xd_ddot=0.0, pa_demand=2e5, pb_demand=2e5, f_loadcell=0.0,
                 x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"])
        c = self.controller.output_at(u)
        self.plant.advance(self.step_size, {"u_valve_a": c["u_valve_a"], "u_valve_b": c["u_valve_b"], "f_ext": 0.0})
        self.controller.advance(self.step_size, u)

    def state(self) -> dict:
        return {"plant": self.plant.get_state(), "controller": self.controller.get_state()}

    def set(self, s: dict) -> None:
        s = copy.deepcopy(s)
        s["plant"]["last_rates"] = None        # outputs and rates from the state itself
        self.plant.set_state(s["plant"])
        self.plant._measure()
        self.controller.set_state(s["controller"])


def _leaves(obj, path=()):
    """Paths of every float in a nested state, bookkeeping left out."""
    if isinstance(obj, dict):
        return [q for k in sorted(obj) if k not in NOT_STATE for q in _leaves(obj[k], path + (k,))]
    if isinstance(obj, (list, tuple)):
        return [q for i, v in enumerate(obj) for q in _leaves(v, path + (i,))]
    return [path] if isinstance(obj, float) else []


def _get(obj, path):
    for key in path:
        obj = obj[key]
    return obj


def _put(obj, path, value):
    for key in path[:-1]:
        obj = obj[key]
    obj[path[-1]] = value


def spectrum(x0: float, controller: dict, plant: dict | None = None, xd: float | None = None,
             settle: int = 4000) -> list:
    """Eigenvalues of the one-sample map at rest, largest first, the neutral ones (exactly 1:
    states that feed nothing back) left out."""
    plant = {"coulomb_friction_pos": 0.0, "coulomb_friction_neg": 0.0, "valve_hysteresis": 0.0,
             "rtol": 1e-10, **(plant or {})}
    controller = {"fc_pos_est": 0.0, "fc_neg_est": 0.0, "monitor_on": False, **controller}
    xd = x0 if xd is None else xd
    settling = SampledLoop(x0, xd, {**plant, "viscous_friction": 5000.0}, controller)
    for _ in range(settle):
        settling.step()
    rest = settling.state()
    loop = SampledLoop(x0, xd, plant, controller)
    paths = _leaves(rest)
    if controller.get("computational_delay", True):   # the commands on their way are state too
        paths += [("controller", "own", "outputs", "u_valve_a"), ("controller", "own", "outputs", "u_valve_b")]

    def after(s):
        loop.set(s)
        loop.step()
        return np.array([_get(loop.state(), q) for q in paths])

    f0 = after(rest)
    jac = np.empty((len(paths), len(paths)))
    for j, q in enumerate(paths):
        d = 1e-7 * max(abs(_get(rest, q)), 1.0)
        s = copy.deepcopy(rest)
        _put(s, q, _get(rest, q) + d)
        jac[:, j] = (after(s) - f0) / d
    ev = np.linalg.eigvals(jac)
    return sorted((z for z in ev if abs(z - 1.0) > 1e-6), key=abs, reverse=True)


def radius(x0: float, controller: dict, plant: dict | None = None, xd: float | None = None,
           step: float = 1e-3) -> tuple:
    """(spectral radius, frequency in Hz of its eigenvalue) of the loop at rest."""
    z = spectrum(x0, controller, plant, xd)[0]
    return float(abs(z)), float(abs(np.angle(z)) / (2.0 * math.pi * step))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m harness.tools.linearise", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--masses", default="0.25,0.5,1,2,4",
                        help="target inertias m (kg) on the paper's line b = 400 m, k = 1600 m (default: %(default)s)")
    parser.add_argument("--positions", default="0.01,0.075,0.14", help="rest positions (m) (default: %(default)s)")
    parser.add_argument("--walls", default="3e4,3e6", help="wall stiffnesses (N/m) (default: %(default)s)")
    args = parser.parse_args(argv)
    masses = [float(v) for v in args.masses.split(",")]
    positions = [float(v) for v in args.positions.split(",")]
    walls = [float(v) for v in args.walls.split(",")] if args.walls else []
    print("spectral radius of the sampled loop at rest (< 1 stable; the frequency of the slowest-decaying mode)")
    print(f"{'realisation':<28} {'delay':<6} {'case':<26} " + " ".join(f"m = {m:<9g}" for m in masses))
    for reference_model in (True, False):
        for delay in (True, False):
            name = "reference model + motion loop" if reference_model else "law (20) applied directly"
            for x0 in positions:
                for wall in [None] + walls:
                    cells = []
                    for m in masses:
                        ctrl = dict(m=m, b=400.0 * m, k=1600.0 * m, reference_model=reference_model,
                                    computational_delay=delay)
                        plant = None if wall is None else {"wall_on": True, "wall_position": x0, "wall_stiffness": wall}
                        r, f = radius(x0, ctrl, plant, None if wall is None else x0 + 0.005)
                        cells.append(f"{r:.4f}@{f:3.0f}Hz" + ("!" if r >= 1.0 else " "))
                    case = f"x = {x0 * 1e3:g} mm " + ("free" if wall is None else f"wall {wall:g} N/m")
                    print(f"{name:<28} {str(delay):<6} {case:<26} " + " ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
