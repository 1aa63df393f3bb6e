"""The sampled closed loop linearised at rest: how stable the controller is, and where.

    python -m harness.studies.linearise [--masses 0.25,0.5,1,2,4] [--positions 0.01,0.075,0.14]
    python -m harness.studies.linearise --noise      sensor noise -> valve command gains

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

    def step(self, noise: dict | None = None) -> None:
        """One sample; ``noise`` adds to the readings (sensor name -> offset) in this sample only."""
        o = self.plant.outputs
        u = dict(xd=self.xd, xd_dot=0.0, xd_ddot=0.0, pa_demand=2e5, pb_demand=2e5, f_loadcell=0.0,
                 x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"])
        for name, offset in (noise or {}).items():
            u[name] += offset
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


SETTLE = 8000
"""Samples the loop is settled for before it is linearised: slow targets on soft walls need
more than 4000 to come to rest (linearised short of rest, the map is not the loop's)."""
SENSORS = ("x_meas", "pa_meas", "pb_meas")
COMMANDS = (("controller", "own", "outputs", "u_valve_a"), ("controller", "own", "outputs", "u_valve_b"))
"""The valve commands, in the state: with the computational delay they wait a sample."""


def linearised(x0: float, controller: dict, plant: dict | None = None, xd: float | None = None,
               settle: int = SETTLE) -> tuple:
    """(A, B, paths) of the one-sample map at rest: state(k+1) = A state(k) + B n(k), with
    n the offsets added to the readings ``SENSORS`` in sample k; ``paths`` names the states."""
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
        paths += [q for q in COMMANDS if q not in paths]

    def after(s, noise=None):
        loop.set(s)
        loop.step(noise)
        return np.array([_get(loop.state(), q) for q in paths])

    f0 = after(rest)
    jac = np.empty((len(paths), len(paths)))
    for j, q in enumerate(paths):
        d = 1e-7 * max(abs(_get(rest, q)), 1.0)
        s = copy.deepcopy(rest)
        _put(s, q, _get(rest, q) + d)
        jac[:, j] = (after(s) - f0) / d
    gains = np.empty((len(paths), len(SENSORS)))
    for j, name in enumerate(SENSORS):
        d = 1e-9 if name == "x_meas" else 1e-3
        gains[:, j] = (after(rest, {name: d}) - f0) / d
    return jac, gains, paths


def spectrum(x0: float, controller: dict, plant: dict | None = None, xd: float | None = None,
             settle: int = SETTLE) -> list:
    """Eigenvalues of the one-sample map at rest, largest first, the neutral ones (exactly 1:
    states that feed nothing back) left out."""
    jac, _, _ = linearised(x0, controller, plant, xd, settle)
    ev = np.linalg.eigvals(jac)
    return sorted((z for z in ev if abs(z - 1.0) > 1e-6), key=abs, reverse=True)


HF_FROM = 50.0
"""Valve activity counts above this frequency (Hz): beyond the loops' own bandwidths."""


def noise_gains(x0: float, controller: dict, plant: dict | None = None, xd: float | None = None,
                step: float = 1e-3, points: int = 2000) -> dict:
    """Sensor -> valve command gains of the loop at rest, for white sensor noise: for each
    sensor, the RMS above ``HF_FROM`` of the larger valve command per unit noise standard
    deviation (V per m or V per Pa), from the frequency response of the linearised loop."""
    jac, gains, paths = linearised(x0, controller, plant, xd)
    rows = [paths.index(q) for q in COMMANDS]
    f = np.linspace(HF_FROM, 0.5 / step, points)
    z = np.exp(2j * np.pi * f * step)
    eye = np.eye(len(paths))
    out = {}
    for j, name in enumerate(SENSORS):
        power = np.zeros(len(rows))
        for zk in z:          # commands are states: H(z) = C (zI - A)^-1 B
            h = np.linalg.solve(zk * eye - jac, gains[:, j])[rows]
            power += np.abs(h) ** 2
        # white noise of unit variance has the density 2 step over [0, 1/(2 step)] Hz
        band = f[-1] - f[0]
        out[name] = float(np.sqrt(np.max(power) / len(z) * band * 2.0 * step))
    return out


def radius(x0: float, controller: dict, plant: dict | None = None, xd: float | None = None,
           step: float = 1e-3) -> tuple:
    """(spectral radius, frequency in Hz of its eigenvalue) of the loop at rest."""
    z = spectrum(x0, controller, plant, xd)[0]
    return float(abs(z)), float(abs(np.angle(z)) / (2.0 * math.pi * step))


WALLS = (1e3, 3e3, 1e4, 3e4, 1e5, 3e5, 1e6, 3e6, 1e7)
"""Wall stiffnesses of the default grid (N/m): 1e3-1e7, two points a decade."""


def _print_noise(masses, positions, walls) -> int:
    p = PLANT_VARIABLES.defaults("parameter")
    sigma = {"x_meas": p["x_noise_std"], "pa_meas": p["p_noise_std"], "pb_meas": p["p_noise_std"]}
    print(f"valve command RMS above {HF_FROM:g} Hz (V) from each sensor's default noise "
          f"(x {sigma['x_meas'] * 1e6:g} um, p {sigma['pa_meas']:g} Pa), and all together")
    print(f"{'case':<34} {'x_meas':>8} {'pa_meas':>8} {'pb_meas':>8} {'all':>8}")
    for x0 in positions:
        for wall in [None] + walls:
            for m in masses:
                ctrl = dict(m=m, b=400.0 * m, k=1600.0 * m)
                plant = None if wall is None else {"wall_on": True, "wall_position": x0, "wall_stiffness": wall}
                g = noise_gains(x0, ctrl, plant, None if wall is None else x0 + 0.005)
                v = {n: g[n] * sigma[n] for n in SENSORS}
                case = (f"x = {x0 * 1e3:g} mm " + ("free" if wall is None else f"wall {wall:g} N/m")
                        + f", m = {m:g}")
                print(f"{case:<34} " + " ".join(f"{v[n]:8.3f}" for n in SENSORS)
                      + f" {math.sqrt(sum(z * z for z in v.values())):8.3f}", flush=True)
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m harness.studies.linearise", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--masses", default="0.25,0.5,1,2,4",
                        help="target inertias m (kg) on the paper's line b = 400 m, k = 1600 m (default: %(default)s)")
    parser.add_argument("--positions", default="0.01,0.075,0.14", help="rest positions (m) (default: %(default)s)")
    parser.add_argument("--walls", default=",".join(f"{w:g}" for w in WALLS),
                        help="wall stiffnesses (N/m) (default: %(default)s)")
    parser.add_argument("--realisations", choices=("reference-model", "both"), default="both",
                        help="the reference model only, or also the law (20) applied directly (default: %(default)s)")
    parser.add_argument("--noise", action="store_true",
                        help="print the sensor -> valve command noise gains at the plant's default noise instead")
    args = parser.parse_args(argv)
    masses = [float(v) for v in args.masses.split(",")]
    positions = [float(v) for v in args.positions.split(",")]
    walls = [float(v) for v in args.walls.split(",")] if args.walls else []
    if args.noise:
        return _print_noise(masses, positions, walls)
    print("spectral radius of the sampled loop at rest (< 1 stable; the frequency of the slowest-decaying mode)")
    print(f"{'realisation':<28} {'delay':<6} {'case':<26} " + " ".join(f"m = {m:<9g}" for m in masses))
    for reference_model in (True, False) if args.realisations == "both" else (True,):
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
