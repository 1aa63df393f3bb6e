"""Benchmark of the plant's compiled doStep against its Python step: prints figures,
asserts nothing.

    python -m harness.tools.bench_plant [--reps 3]

One run measures both side by side (the machine is shared and noisy: read the ratios):
the plant's doStep alone on the contact experiment (4 s at 1 ms, closed loop with the
Python controller, no FMI), the closed loop through the fmpy master with the plant
FMU as built (compiled step) and the same FMU without the library (Python step), the
time of a sweep case with each, and the plant's error against the tight-tolerance
reference (scipy DOP853 at rtol 1e-11) over the whole 4 s contact run and on the
step-size test's input; both steps give the same trajectory bit for bit, which this
script checks too.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import tempfile
import time
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..cosim.master import run
from ..paper.experiment import setup_for
from ..paper.scenarios import CONTACT


def without_compiled_step(fmu: Path, dest: Path) -> Path:
    """A copy of the plant FMU without its compiled step: it runs the Python step."""
    from fmu_src.pneumatic_impedance.plant.compiled import LIBRARY
    out = Path(dest) / Path(fmu).name
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if not info.filename.endswith("/" + LIBRARY):
                dst.writestr(info, src.read(info.filename))
    return out


def plant_alone(library, duration: float = 4.0, h: float = 1e-3):
    """The contact loop without FMI; returns (seconds in plant doSteps per step, the plant's
    outputs at every step, the valve commands of every step)."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    plant = PlantSimulator(CONTACT.plant_parameters(), library=library)
    ctrl = ImpedanceController(CONTACT.controller_parameters())
    source, inputs = CONTACT.source(), CONTROLLER_VARIABLES.defaults("input")
    clock, spent, rows, commands = time.perf_counter, 0.0, [], []
    for i in range(int(round(duration / h))):
        o = plant.outputs
        inputs.update(source(i * h), x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"],
                      f_loadcell=o["f_loadcell"])
        c = ctrl.feedthrough(dict(inputs))
        u = {"u_valve_a": c["u_valve_a"], "u_valve_b": c["u_valve_b"], "f_ext": 0.0}
        t0 = clock()
        plant.advance(h, u)
        spent += clock() - t0
        ctrl.advance(h, dict(inputs))
        rows.append(tuple(plant.outputs.values()))
        commands.append((u["u_valve_a"], u["u_valve_b"]))
    return spent / len(rows), rows, commands, plant.step_path


def reference_error(params: dict, commands, hold: float, duration: float, step: float = 1e-3) -> dict:
    """The plant (either step: they agree) against scipy's DOP853 at rtol 1e-11 for valve
    commands ``commands(t)`` held ``hold`` seconds; max |dx|, |dv|, |dpa|, |dpb|."""
    root = Path(__file__).resolve().parents[2] / "tests"
    sys.path.insert(0, str(root))
    try:
        from reference_solver import reference_run
    finally:
        sys.path.remove(str(root))
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    _, y = reference_run(params, commands, hold, duration, rtol=1e-11, method="DOP853")
    sim = PlantSimulator(params, library=None)
    per = int(round(hold / step))
    got = [[sim.outputs[k] for k in ("x", "v", "pa", "pb")]]
    for i in range(int(round(duration / step))):
        sim.step(step, *commands(i * step))
        if (i + 1) % per == 0:
            got.append([sim.outputs[k] for k in ("x", "v", "pa", "pb")])
    err = np.max(np.abs(np.array(got) - y[:, :4]), axis=0)
    return dict(zip(("max_dx_m", "max_dv_m_s", "max_dpa_Pa", "max_dpb_Pa"), map(float, err)))


def main(reps: int = 3) -> dict:
    import build_fmu
    from fmu_src.pneumatic_impedance.plant import compiled
    from .sweep import run_case
    tmp = Path(tempfile.mkdtemp(prefix="bench_plant_"))
    fmus = build_fmu.build(tmp / "compiled")
    (tmp / "python").mkdir()
    both = {"compiled": fmus, "python": {**fmus, "plant": without_compiled_step(fmus["plant"], tmp / "python")}}
    library = compiled.library_in_fmu() or compiled.compile_library(tmp / "lib")

    alone, outputs = {"compiled": [], "python": []}, {}
    for _ in range(reps):
        for path, lib in (("compiled", library), ("python", None)):
            per_step, rows, commands, ran = plant_alone(lib)
            assert ran == path
            alone[path].append(per_step * 1e6)
            outputs[path] = rows
    identical = outputs["compiled"] == outputs["python"]

    master = {p: {"rtf": [], "plant_us": []} for p in both}
    for _ in range(reps):
        for path, f in both.items():
            r = run(replace(setup_for(CONTACT, f), timing=True))
            if r.error:
                raise RuntimeError(r.error)
            n = len(r.time) - 1
            master[path]["rtf"].append(CONTACT.duration / r.wall_time)
            master[path]["plant_us"].append(r.timing["plant"] / n * 1e6)

    sweep = {p: [] for p in both}
    for _ in range(reps):
        for path, f in both.items():
            data = {role: Path(f[role]).read_bytes() for role in ("plant", "controller")}
            t0 = time.perf_counter()
            row = run_case({"controller.k": 800.0}, "contact", data, 1e-3, None)
            sweep[path].append(time.perf_counter() - t0)
            if row["error"]:
                raise RuntimeError(row["error"])

    hold = 1e-3
    contact_error = reference_error(CONTACT.plant_parameters(), lambda t: commands[int(round(t / hold))],
                                    hold, CONTACT.duration)
    root = Path(__file__).resolve().parents[2] / "tests"
    sys.path.insert(0, str(root))
    try:
        from test_step_size import DURATION, HOLD, PLANT, commands as step_commands
    finally:
        sys.path.remove(str(root))
    step_error = reference_error(PLANT, step_commands, HOLD, DURATION)

    med = statistics.median
    figures = {
        "plant_doStep_alone_us": {p: med(v) for p, v in alone.items()},
        "plant_doStep_alone_ratio": med(alone["python"]) / med(alone["compiled"]),
        "bit_identical_contact_run": identical,
        "master_rtf": {p: med(v["rtf"]) for p, v in master.items()},
        "master_plant_doStep_us": {p: med(v["plant_us"]) for p, v in master.items()},
        "master_rtf_ratio": med(master["compiled"]["rtf"]) / med(master["python"]["rtf"]),
        "sweep_case_s": {p: med(v) for p, v in sweep.items()},
        "sweep_cases_per_minute_per_worker": {p: 60.0 / med(v) for p, v in sweep.items()},
        "plant_error_contact_4s": contact_error, "plant_error_step_size_test": step_error}
    print(f"plant doStep, compiled C vs Python, {reps} repetitions in one run (medians)")
    print(f"  plant alone (contact, 4 s at 1 ms, no FMI): compiled {med(alone['compiled']):.1f} us, "
          f"Python {med(alone['python']):.1f} us per step, ratio {figures['plant_doStep_alone_ratio']:.1f}; "
          f"trajectories bit-identical: {identical}")
    print(f"  through the fmpy master (contact, 4 s): real-time factor compiled {figures['master_rtf']['compiled']:.1f}, "
          f"Python {figures['master_rtf']['python']:.1f} (ratio {figures['master_rtf_ratio']:.2f}); plant doStep "
          f"{figures['master_plant_doStep_us']['compiled']:.1f} vs {figures['master_plant_doStep_us']['python']:.1f} us")
    print(f"  sweep case (contact, 4 s): compiled {figures['sweep_case_s']['compiled']:.2f} s, Python "
          f"{figures['sweep_case_s']['python']:.2f} s ({figures['sweep_cases_per_minute_per_worker']['compiled']:.0f} vs "
          f"{figures['sweep_cases_per_minute_per_worker']['python']:.0f} cases per minute per worker)")
    for name, e in (("whole 4 s contact run", contact_error), ("step-size test input (0.6 s)", step_error)):
        print(f"  plant error vs DOP853 rtol 1e-11, {name}: max |dx| {e['max_dx_m'] * 1e6:.2f} um, "
              f"|dv| {e['max_dv_m_s'] * 1e3:.3f} mm/s, |dpa| {e['max_dpa_Pa']:.2f} Pa, |dpb| {e['max_dpb_Pa']:.2f} Pa")
    print(json.dumps(figures))
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reps", type=int, default=3, help="repetitions (default 3)")
    main(parser.parse_args().reps)
