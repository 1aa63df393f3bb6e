"""Example: the controller FMU driving a plant that is not ours.

    python examples/controller_with_other_plant.py [--out results/example]

Builds the example plant (``spring_cylinder_fmu.py``: a 32 mm cylinder with a 2 kg
slide) and the project's controller FMU, tells the controller the other cylinder's
geometry and mass, and tracks a 0.5 Hz, +-30 mm sine about 100 mm on the fmpy master.
"""
from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

CONTROLLER = {  # what a user sets to match their actuator (see docs/integration.md, section 3)
    "bore": 0.032, "rod_diameter": 0.012, "stroke": 0.200, "dead_volume_a": 8e-6, "dead_volume_b": 8e-6,
    "p_supply": 600e3, "mass_est": 2.0, "viscous_est": 80.0, "fc_pos_est": 0.0, "fc_neg_est": 0.0,
    "r_poly": 1.0, "valve_area_max": 8e-6, "valve_frequency_est": 80.0,
    "m": 2.0, "b": 400.0, "k": 3200.0, "psum": 500e3,
}


def build(dest: Path) -> dict:
    import build_fmu
    from pythonfmu.builder import FmuBuilder
    fmus = build_fmu.build(dest)
    path_before, modules_before = list(sys.path), set(sys.modules)
    try:
        fmus["other_plant"] = Path(FmuBuilder.build_FMU(HERE / "spring_cylinder_fmu.py", dest=dest))
    finally:
        sys.path[:] = path_before
        for name in set(sys.modules) - modules_before:
            if name.startswith("spring_cylinder_fmu"):
                del sys.modules[name]
    return fmus


def run_example(duration: float = 6.0, out: Path | None = None, fmu_dir: Path | None = None):
    from harness.cosim.connections import wire
    from harness.cosim.master import Setup, run
    from harness.paper.metrics import rms, window
    fmus = build(Path(fmu_dir or tempfile.mkdtemp(prefix="example_fmus_")))

    def reference(t):
        w = 2 * math.pi * 0.5
        s = 0.0 if t < 0.5 else 0.030 * math.sin(w * (t - 0.5))
        c = 0.0 if t < 0.5 else 0.030 * w * math.cos(w * (t - 0.5))
        a = 0.0 if t < 0.5 else -0.030 * w * w * math.sin(w * (t - 0.5))
        return {"xd": 0.100 + s, "xd_dot": c, "xd_ddot": a, "pa_demand": 2e5, "pb_demand": 2e5}

    setup = Setup(
        fmus={"plant": fmus["other_plant"], "controller": fmus["controller"]},
        connections=wire("plant", "controller", "x_meas", "pa_meas", "pb_meas", "f_loadcell")
        + wire("controller", "plant", "u_valve_a", "u_valve_b")
        + wire("reference", "controller", "xd", "xd_dot", "xd_ddot", "pa_demand", "pb_demand"),
        parameters={"controller": {**CONTROLLER, "x_meas": 0.1, "xd": 0.1}},
        sources={"reference": reference}, step=1e-3, stop_time=duration,
        record={"plant": ["x_meas", "pa_meas", "pb_meas"], "controller": ["u_valve_a", "u_valve_b", "fd"],
                "reference": ["xd"]})
    result = run(setup)
    err = window(result.time, result["x_meas"] - result["xd"], 2.5) if not result.error else [float("nan")]
    if out is not None:
        from harness.cosim.results import write_csv
        write_csv(result, Path(out) / "controller_with_other_plant.csv")
    return result, rms(err)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=Path("results") / "example")
    parser.add_argument("--duration", type=float, default=6.0)
    args = parser.parse_args(argv)
    result, err = run_example(args.duration, args.out)
    print(f"tracking RMS error after 2.5 s: {err * 1e3:.2f} mm" + (f"; ERROR {result.error}" if result.error else ""))
    return 1 if result.error else 0


if __name__ == "__main__":
    sys.exit(main())
