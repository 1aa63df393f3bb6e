"""Benchmark of the plant's compiled doStep against its Python step: prints figures,
asserts nothing.

    python -m harness.tools.bench_plant [--reps 3]

One run measures both side by side (the machine is shared and noisy: read the ratios;
times are given as CPU time of this process, which another process's load hardly
changes, and as wall time): the plant's doStep alone on the contact experiment (4 s
at 1 ms, the valve commands of the closed loop with the Python controller replayed,
no FMI), the closed loop through the fmpy master with the plant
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


def monolithic(library, duration: float = 4.0, h: float = 1e-3) -> dict:
    """The contact loop called directly (no FMI), in the master's order.  Returns CPU and
    wall seconds per step of the whole loop, the plant's outputs and the valve commands
    of every step, the controller's inputs of every step, and which step ran."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    plant = PlantSimulator(CONTACT.plant_parameters(), library=library)
    ctrl = ImpedanceController(CONTACT.controller_parameters())
    source, inputs = CONTACT.source(), CONTROLLER_VARIABLES.defaults("input")
    rows, commands, ctrl_inputs = [], [], []
    n = int(round(duration / h))
    c0, w0 = time.process_time(), time.perf_counter()
    for i in range(n):
        o = plant.outputs
        inputs.update(source(i * h), x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"],
                      f_loadcell=o["f_loadcell"])
        u = dict(inputs)
        c = ctrl.feedthrough(u)
        plant.advance(h, {"u_valve_a": c["u_valve_a"], "u_valve_b": c["u_valve_b"], "f_ext": 0.0})
        ctrl.advance(h, u)
        rows.append(dict(plant.outputs))
        commands.append((c["u_valve_a"], c["u_valve_b"]))
        ctrl_inputs.append(u)
    cpu, wall = (time.process_time() - c0) / n, (time.perf_counter() - w0) / n
    return {"cpu": cpu, "wall": wall, "rows": rows, "commands": commands, "controller_inputs": ctrl_inputs,
            "path": plant.step_path}


def controller_alone(ctrl_inputs, h: float = 1e-3) -> float:
    """CPU seconds per sample of the controller alone on recorded inputs (feedthrough, advance)."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    ctrl = ImpedanceController(CONTACT.controller_parameters())
    c0 = time.process_time()
    for u in ctrl_inputs:
        ctrl.feedthrough(u)
        ctrl.advance(h, u)
    return (time.process_time() - c0) / len(ctrl_inputs)


def replay(library, commands, h: float = 1e-3):
    """The plant alone on recorded valve commands (the same trajectory, bit for bit);
    returns (CPU seconds, wall seconds) per step."""
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    plant = PlantSimulator(CONTACT.plant_parameters(), library=library)
    c0, w0 = time.process_time(), time.perf_counter()
    for ua, ub in commands:
        plant.step(h, ua, ub, 0.0)
    return (time.process_time() - c0) / len(commands), (time.perf_counter() - w0) / len(commands)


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


def closed_loop_error(duration: float = 4.0, h: float = 1e-3) -> dict:
    """The contact loop (the Python controller at 1 ms) with the plant at its default rtol
    against the same loop with scipy's DOP853 plant at rtol 1e-11: max |dx|, |dv|, |dpa|,
    |dpb| over the whole run and the peak contact forces."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    from fmu_src.pneumatic_impedance.plant.dynamics import PlantModel
    from fmu_src.pneumatic_impedance.plant.sensors import Sensors
    from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
    from fmu_src.pneumatic_impedance.conventions import contact_force_magnitude
    root = Path(__file__).resolve().parents[2] / "tests"
    sys.path.insert(0, str(root))
    try:
        from reference_solver import reference_run
    finally:
        sys.path.remove(str(root))
    params = CONTACT.plant_parameters()
    p = PLANT_VARIABLES.checked(params, "parameter")
    model, sensors = PlantModel(p), Sensors(p)
    rng = sensors.new_generator()
    ctrl = ImpedanceController(CONTACT.controller_parameters())
    source, inputs = CONTACT.source(), CONTROLLER_VARIABLES.defaults("input")
    held = {}

    def feedback(t, y):
        if held:                                   # the sample of the step before ends now
            ctrl.advance(h, held)
        x_meas, pa_meas, pb_meas, f_cell = sensors.read(
            rng, y[0], y[2], y[3], contact_force_magnitude(model.wall_force(y[0], y[1])))
        inputs.update(source(t), x_meas=x_meas, pa_meas=pa_meas, pb_meas=pb_meas, f_loadcell=f_cell)
        held.clear()
        held.update(inputs)
        c = ctrl.feedthrough(dict(inputs))
        return c["u_valve_a"], c["u_valve_b"]

    _, y = reference_run(params, None, h, duration, rtol=1e-11, method="DOP853", feedback=feedback)
    rows = monolithic(None, duration, h)["rows"]
    got = np.array([[r[k] for k in ("x", "v", "pa", "pb")] for r in rows])
    err = np.max(np.abs(got - y[1:, :4]), axis=0)
    out = dict(zip(("max_dx_m", "max_dv_m_s", "max_dpa_Pa", "max_dpb_Pa"), map(float, err)))
    wall = np.array([contact_force_magnitude(model.wall_force(x, v)) for x, v in y[1:, :2]])
    out["peak_contact_N"] = float(max(r["f_contact"] for r in rows))
    out["peak_contact_reference_N"] = float(wall.max())
    return out


def main(reps: int = 3) -> dict:
    import build_fmu
    from fmu_src.pneumatic_impedance.plant import compiled
    from .sweep import run_case
    tmp = Path(tempfile.mkdtemp(prefix="bench_plant_"))
    fmus = build_fmu.build(tmp / "compiled")
    (tmp / "python").mkdir()
    both = {"compiled": fmus, "python": {**fmus, "plant": without_compiled_step(fmus["plant"], tmp / "python")}}
    library = compiled.library_from_fmu(fmus["plant"], tmp / "lib")   # the very library the FMU runs
    if library is None:
        raise RuntimeError("the plant FMU has no compiled step (no C compiler?): nothing to compare")

    mono = {p: {"cpu_us": [], "wall_us": []} for p in both}
    outputs = {}
    for path, lib in (("compiled", library), ("python", None)):
        m = monolithic(lib)
        assert m["path"] == path
        outputs[path], commands, ctrl_inputs = m["rows"], m["commands"], m["controller_inputs"]
    identical = outputs["compiled"] == outputs["python"]
    alone = {p: {"cpu_us": [], "wall_us": []} for p in both}
    master = {p: {"rtf": [], "cpu_rtf": [], "plant_us": [], "fmi_cost_us": [], "cosim_over_mono": []}
              for p in both}
    sweep = {p: {"cpu_s": [], "wall_s": []} for p in both}
    controller = []
    for _ in range(reps):
        for path, lib in (("compiled", library), ("python", None)):
            cpu, wall = replay(lib, commands)
            alone[path]["cpu_us"].append(cpu * 1e6)
            alone[path]["wall_us"].append(wall * 1e6)
            m = monolithic(lib)
            mono[path]["cpu_us"].append(m["cpu"] * 1e6)
            mono[path]["wall_us"].append(m["wall"] * 1e6)
            c0 = time.process_time()
            r = run(replace(setup_for(CONTACT, both[path]), timing=True))
            cpu = time.process_time() - c0
            if r.error:
                raise RuntimeError(r.error)
            n = len(r.time) - 1
            master[path]["rtf"].append(CONTACT.duration / r.wall_time)
            master[path]["cpu_rtf"].append(CONTACT.duration / cpu)
            master[path]["plant_us"].append(r.timing["plant"] / n * 1e6)
            master[path]["fmi_cost_us"].append((r.timing["loop"] / n - m["wall"]) * 1e6)
            master[path]["cosim_over_mono"].append(r.timing["loop"] / n / m["wall"])
        controller.append(controller_alone(ctrl_inputs) * 1e6)
        for path, f in both.items():
            data = {role: Path(f[role]).read_bytes() for role in ("plant", "controller")}
            c0, w0 = time.process_time(), time.perf_counter()
            row = run_case({"controller.k": 800.0}, "contact", data, 1e-3, None)
            sweep[path]["cpu_s"].append(time.process_time() - c0)
            sweep[path]["wall_s"].append(time.perf_counter() - w0)
            if row["error"]:
                raise RuntimeError(row["error"])

    hold = 1e-3
    replay_error = reference_error(CONTACT.plant_parameters(), lambda t: commands[int(round(t / hold))],
                                   hold, CONTACT.duration)
    contact_error = closed_loop_error(CONTACT.duration, hold)
    root = Path(__file__).resolve().parents[2] / "tests"
    sys.path.insert(0, str(root))
    try:
        from test_step_size import DURATION, HOLD, PLANT, commands as step_commands
    finally:
        sys.path.remove(str(root))
    step_error = reference_error(PLANT, step_commands, HOLD, DURATION)

    med = statistics.median

    def medians(d):
        return {p: {k: med(v) for k, v in kinds.items()} for p, kinds in d.items()}

    figures = {
        "plant_doStep_alone_us": medians(alone),
        "plant_doStep_alone_ratio_cpu": med(alone["python"]["cpu_us"]) / med(alone["compiled"]["cpu_us"]),
        "bit_identical_contact_run": identical,
        "controller_alone_cpu_us_per_sample": med(controller),
        "monolithic_per_step_us": medians(mono),
        "master": medians(master),
        "master_rtf_ratio": med(master["compiled"]["rtf"]) / med(master["python"]["rtf"]),
        "master_cpu_rtf_ratio": med(master["compiled"]["cpu_rtf"]) / med(master["python"]["cpu_rtf"]),
        "sweep_case": medians(sweep),
        "sweep_case_ratio_cpu": med(sweep["python"]["cpu_s"]) / med(sweep["compiled"]["cpu_s"]),
        "plant_error_contact_4s_closed_loop": contact_error, "plant_error_contact_4s_replay": replay_error,
        "plant_error_step_size_test": step_error}
    a, m, w, mo = (figures["plant_doStep_alone_us"], figures["master"], figures["sweep_case"],
                   figures["monolithic_per_step_us"])
    print(f"plant doStep, compiled C vs Python, {reps} repetitions in one run (medians; CPU time, wall time)")
    print(f"  plant alone (contact, 4 s at 1 ms, no FMI): compiled {a['compiled']['cpu_us']:.1f} us CPU "
          f"({a['compiled']['wall_us']:.1f} wall), Python {a['python']['cpu_us']:.1f} us CPU "
          f"({a['python']['wall_us']:.1f} wall) per step, ratio {figures['plant_doStep_alone_ratio_cpu']:.1f}; "
          f"closed-loop trajectories bit-identical: {identical}")
    print(f"  through the fmpy master (contact, 4 s): real-time factor compiled {m['compiled']['cpu_rtf']:.1f} "
          f"on CPU time ({m['compiled']['rtf']:.1f} wall), Python {m['python']['cpu_rtf']:.1f} "
          f"({m['python']['rtf']:.1f} wall), ratio {figures['master_cpu_rtf_ratio']:.2f} "
          f"({figures['master_rtf_ratio']:.2f} wall); plant doStep {m['compiled']['plant_us']:.1f} vs "
          f"{m['python']['plant_us']:.1f} us wall")
    print(f"  controller alone: {figures['controller_alone_cpu_us_per_sample']:.1f} us CPU per sample; "
          f"monolithic loop (no FMI) per step: {mo['compiled']['cpu_us']:.1f} us CPU with the compiled plant, "
          f"{mo['python']['cpu_us']:.1f} with the Python plant")
    print(f"  FMI cost per macro step (master loop - monolithic loop, wall): {m['compiled']['fmi_cost_us']:.1f} us "
          f"(compiled plant), {m['python']['fmi_cost_us']:.1f} us (Python plant); co-simulation / monolithic "
          f"{m['compiled']['cosim_over_mono']:.2f} and {m['python']['cosim_over_mono']:.2f}")
    print(f"  sweep case (contact, 4 s): compiled {w['compiled']['cpu_s']:.2f} s CPU ({w['compiled']['wall_s']:.2f} wall), "
          f"Python {w['python']['cpu_s']:.2f} s CPU ({w['python']['wall_s']:.2f} wall): "
          f"{60 / w['compiled']['cpu_s']:.0f} vs {60 / w['python']['cpu_s']:.0f} cases per CPU minute per worker, "
          f"ratio {figures['sweep_case_ratio_cpu']:.2f}")
    for name, e in (("whole 4 s contact run, closed loop", contact_error),
                    ("the contact run's valve commands replayed open loop", replay_error),
                    ("step-size test input (0.6 s)", step_error)):
        print(f"  plant error vs DOP853 rtol 1e-11, {name}: max |dx| {e['max_dx_m'] * 1e6:.2f} um, "
              f"|dv| {e['max_dv_m_s'] * 1e3:.3f} mm/s, |dpa| {e['max_dpa_Pa']:.2f} Pa, |dpb| {e['max_dpb_Pa']:.2f} Pa")
    print(f"  contact peak: {contact_error['peak_contact_N']:.2f} N (plant at rtol 1e-6), "
          f"{contact_error['peak_contact_reference_N']:.2f} N (DOP853 plant at rtol 1e-11)")
    print(json.dumps(figures))
    return figures


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reps", type=int, default=3, help="repetitions (default 3)")
    main(parser.parse_args().reps)
