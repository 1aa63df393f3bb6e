"""Benchmark of the compiled plant step and the C stepping loop against the Python plant
step and the Python loop: prints figures, asserts nothing.

    python -m harness.bench.bench_plant [--reps 3]

One run measures both side by side (the machine is shared and noisy: read the ratios;
times are given as CPU time of this process, which another process's load hardly
changes, and as wall time): the plant's doStep alone on the contact experiment (4 s
at 1 ms, the valve commands of the closed loop with the Python controller replayed,
no FMI), the closed loop through the fmpy master in five configurations
(``CONFIGURATIONS``: the Python plant step in the Python loop, the compiled step in the
Python loop, the compiled step in the C loop; the standalone C FMUs, built into the same
temporary folder, in either loop), the time of a sweep case with each, where
a macro step of the C loop goes (its C timers, per FMU and per exchange call), the same
with the controller's law replaced by fixed commands (the most a compiled law could
save), the per-call split between the adapter and the FMI runtime, and the plant's error against the tight-tolerance
reference (scipy DOP853 at rtol 1e-11) over the whole 4 s contact run and on the
step-size test's input; both steps give the same trajectory bit for bit, which this
script checks too.
"""
from __future__ import annotations

import argparse
import contextlib
import ctypes
import json
import math
import statistics
import sys
import tempfile
import time
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..cosim.collector import collector_paused
from ..cosim.fmpy_private import raw_function
from ..cosim.master import run
from ..paper.experiment import setup_for
from ..paper.scenarios import CONTACT


CONFIGURATIONS = {"old": ("python", "python"), "compiled_python_loop": ("compiled", "python"),
                  "new": ("compiled", "c"), "native_python_loop": ("native", "python"), "native": ("native", "c")}
"""Name -> (FMUs, master's stepping loop): the Python-backed FMUs with the Python plant step in
the Python loop (before the compiled step), with the compiled step in the Python loop and in
the C loop; the standalone C FMUs (no Python) in the Python loop and in the C loop."""
LABELS = {"old": "Python plant step, Python loop", "compiled_python_loop": "compiled plant step, Python loop",
          "new": "compiled plant step, C loop", "native_python_loop": "standalone C FMUs, Python loop",
          "native": "standalone C FMUs, C loop"}


def _case(path: str) -> dict:
    """The sweep case measured, labelled with the kind of FMU its configuration runs."""
    from ..studies.sweep import labelled
    return labelled([{"controller.k": 800.0}], "c" if path == "native" else "python")[0]


def without_compiled_step(fmu: Path, dest: Path) -> Path:
    """A copy of the plant FMU without its compiled step: it runs the Python step."""
    from fmu_src.pneumatic_impedance.plant.compiled import LIBRARY
    out = Path(dest) / Path(fmu).name
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if not info.filename.endswith("/" + LIBRARY):
                dst.writestr(info, src.read(info.filename))
    return out


@collector_paused()      # as the master's runs are: like with like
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


@collector_paused()      # as the master's runs are: like with like
def controller_alone(ctrl_inputs, h: float = 1e-3) -> float:
    """CPU seconds per sample of the controller alone on recorded inputs (feedthrough, advance)."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    ctrl = ImpedanceController(CONTACT.controller_parameters())
    c0 = time.process_time()
    for u in ctrl_inputs:
        ctrl.feedthrough(u)
        ctrl.advance(h, u)
    return (time.process_time() - c0) / len(ctrl_inputs)


@collector_paused()      # as the master's runs are: like with like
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
    from .reference_solver import reference_run
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    _, y = reference_run(params, commands, hold, duration)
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
    from .reference_solver import reference_run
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


@contextlib.contextmanager
def fixed_controller():
    """Within: the controller FMUs loaded in this process skip their law (``sample`` keeps
    the outputs it has: fixed commands); FMI calls, adapter and bookkeeping stay as they are."""
    classes = [m.ImpedanceController for name, m in list(sys.modules.items())
               if name.startswith("_impedance_controller_fmu__") and name.endswith(".controller.controller")]
    kept = [(c, c.sample) for c in classes]
    for c in classes:
        c.sample = lambda self, u: self.state.outputs
    try:
        yield len(classes)
    finally:
        for c, sample in kept:
            c.sample = sample


def fmu_parts(fmus: dict, reps: int) -> dict:
    """Where a macro step of the closed loop goes in the C loop (its C timers; us per step,
    medians): each FMU's doStep, each exchange call, and the real-time factor on CPU time;
    once with the controller's law ("python law") and once with the stand-in of
    ``fixed_controller`` ("stand-in"): the difference in the controller's share is the most a
    compiled controller law could save."""
    run(setup_for(CONTACT, fmus, duration=0.01))            # the controller's modules are loaded
    runs = {"python law": [], "stand-in": []}
    for _ in range(reps):
        for kind, figures in runs.items():
            with fixed_controller() if kind == "stand-in" else contextlib.nullcontext(1) as patched:
                if not patched:
                    raise RuntimeError("no controller FMU loaded in this process to stand in for")
                c0 = time.process_time()
                r = run(replace(setup_for(CONTACT, fmus), timing=True, loop="c"))
                cpu = time.process_time() - c0
            if r.error:
                raise RuntimeError(r.error)
            n = len(r.time) - 1
            figures.append({"cpu_rtf": CONTACT.duration / cpu, "start_up_ms": (r.wall_time - r.timing["loop"]) * 1e3,
                            **{k: v / n * 1e6 for k, v in r.timing.items()}})
    out = {kind: {k: statistics.median(d[k] for d in ds) for k in ds[0]} for kind, ds in runs.items()}
    out["call_split"] = call_split(fmus)
    return out


def call_split(fmus: dict, n: int = 2000) -> dict:
    """Per exchange call of the closed loop (us, after 0.2 s of the contact run, repeated on
    unchanged inputs): the FMI call from Python through ctypes, the adapter's method alone
    (the slave called directly), and an FMI call that reaches no Python (no values: the
    loader and the runtime's entry, GIL and ctypes).  Call - method - empty call is the C
    runtime's own work (tuples, conversion, the log queue)."""
    import gc
    from ..cosim.exchange import Exchange
    from ..cosim.fmu_handle import FmuHandle
    from ..cosim.master import data_flow_order
    setup = setup_for(CONTACT, fmus)
    handles = {name: FmuHandle(name, path) for name, path in setup.fmus.items()}
    clock = time.perf_counter
    try:
        for name, hd in handles.items():
            hd.fmu.setupExperiment(startTime=0.0, stopTime=CONTACT.duration)
            hd.fmu.enterInitializationMode()
            hd.set(setup.parameters[name])
        plan = Exchange(handles, setup.sources, setup.connections, data_flow_order(handles, setup.connections),
                        "gauss-seidel", {name: hd.names("output") for name, hd in handles.items()})
        plan.exchange(0.0)
        plan.exchange(0.0)
        for hd in handles.values():
            hd.fmu.exitInitializationMode()
        for i in range(200):
            plan.exchange(i * 1e-3)
            for hd in handles.values():
                hd.step(i * 1e-3, 1e-3)
        plan.exchange(0.2)
        slaves = {o.instance_name: o for o in gc.get_objects()
                  if hasattr(type(o), "fmi2_do_step") and getattr(o, "instance_name", None) in handles}
        calls = plan.plan                # the Exchange's calls, in order
        ports = [w[0] for writes, _ in calls.steps for w in writes] + [p for _, reads in calls.steps for p in reads]
        ports += [w[0] for w in calls.late_writes]
        out = {}
        for port in ports:
            slave, vrs, values = slaves[port.handle.name], tuple(port.vr), tuple(port.values)
            method = {"fmi2GetReal": lambda: slave.fmi2_get_real(vrs),
                      "fmi2GetInteger": lambda: slave.fmi2_get_integer(vrs),
                      "fmi2SetReal": lambda: slave.fmi2_set_real(vrs, values)}[port.call_name]
            c0 = clock()
            for _ in range(n):
                port.transfer()
            c1 = clock()
            for _ in range(n):
                method()
            c2 = clock()
            from_c = repeated_from_c(port, n)
            out[f"{port.handle.name} {port.call_name} ({port.n} values)"] = {
                "fmi_call_us": (c1 - c0) / n * 1e6, "adapter_method_us": (c2 - c1) / n * 1e6,
                "fmi_call_from_c_us": from_c * 1e6}
        for name, hd in handles.items():
            fn, component = raw_function(hd.fmu, "fmi2GetReal"), hd.fmu.component
            c0 = clock()
            for _ in range(n):
                fn(component, None, 0, None)
            out[f"{name} empty fmi2GetReal (no Python reached)"] = {"fmi_call_us": (clock() - c0) / n * 1e6}
        return out
    finally:
        for hd in handles.values():
            hd.close()


def repeated_from_c(port, n: int) -> float:
    """Seconds per call of ``port``'s FMI call made ``n`` times from the C stepping loop (no
    ctypes per call, the GIL held): a plan of that one call and nothing else."""
    from ..cosim import stepping_loop as sl
    fn = raw_function(port.handle.fmu, port.call_name)
    ops = (ctypes.c_int * 2)(sl.OP_XFER, 0)
    xfers = (sl.Xfer * 1)(sl.Xfer(ctypes.cast(fn, ctypes.c_void_p).value, port.handle.fmu.component,
                                  ctypes.cast(port.vr, ctypes.POINTER(ctypes.c_uint)), port.n,
                                  ctypes.addressof(port.values)))
    plan = sl.Plan(ops, 1, None, xfers, None, 0, None, 0, None, 0, None, 0, 0.0, 1e-3, n + 1)
    times, rows, failure = (ctypes.c_double * (n + 1))(), (ctypes.c_double * 1)(), sl.Failure()
    c0 = time.perf_counter()
    sl.library().stepping_loop_run(ctypes.byref(plan), 0, n, times, rows, None, ctypes.byref(failure))
    elapsed = time.perf_counter() - c0
    if failure.what:
        raise RuntimeError(f"{port.call_name} failed with status {failure.status}")
    return elapsed / n


def print_parts(parts: dict) -> None:
    law, fixed = parts["python law"], parts["stand-in"]
    print("  per macro step in the C loop (C timers, us), with the controller's Python law and with a "
          "stand-in that keeps fixed commands:")
    for key in law:
        if key not in ("cpu_rtf", "start_up_ms"):
            print(f"    {law[key]:7.2f} {fixed.get(key, float('nan')):7.2f}  {key}")
    ctrl = sum(v for k, v in law.items() if k == "controller" or k.startswith("call ") and " controller " in k)
    ctrl_fixed = sum(v for k, v in fixed.items() if k == "controller" or k.startswith("call ") and " controller " in k)
    print(f"    controller FMU per sample (doStep and its calls): {ctrl:.1f} us with its law, {ctrl_fixed:.1f} us "
          f"with the stand-in: a compiled law could save at most {ctrl - ctrl_fixed:.1f} us per step")
    print(f"    real-time factor on CPU time {law['cpu_rtf']:.1f} with the law, {fixed['cpu_rtf']:.1f} with the "
          f"stand-in; start-up {law['start_up_ms']:.0f} ms of each run")
    print("  per exchange call, repeated on unchanged inputs (us): FMI call from Python (ctypes), "
          "from the C loop, the adapter's method alone, C runtime = from C - method")
    for key, v in parts["call_split"].items():
        if "adapter_method_us" in v:
            print(f"    {v['fmi_call_us']:6.2f} {v['fmi_call_from_c_us']:6.2f} {v['adapter_method_us']:6.2f} "
                  f"{v['fmi_call_from_c_us'] - v['adapter_method_us']:6.2f}  {key}")
        else:
            print(f"    {v['fmi_call_us']:6.2f}  {key}")


def main(reps: int = 3) -> dict:
    import build_fmu
    from fmu_src.pneumatic_impedance.plant import compiled
    from ..studies.sweep import run_case
    tmp = Path(tempfile.mkdtemp(prefix="bench_plant_"))
    fmus = build_fmu.build(tmp / "compiled")
    (tmp / "python").mkdir()
    both = {"compiled": fmus, "python": {**fmus, "plant": without_compiled_step(fmus["plant"], tmp / "python")}}
    from .bench import native_fmus
    native = native_fmus(tmp / "native")
    if isinstance(native, str):
        raise RuntimeError(native)
    both["native"] = native
    library = compiled.library_from_fmu(fmus["plant"], tmp / "lib")   # the very library the FMU runs
    if library is None:
        raise RuntimeError("the plant FMU has no compiled step (no C compiler?): nothing to compare")

    mono = {p: {"cpu_us": [], "wall_us": []} for p in ("compiled", "python")}
    outputs = {}
    for path, lib in (("compiled", library), ("python", None)):
        m = monolithic(lib)
        assert m["path"] == path
        outputs[path], commands, ctrl_inputs = m["rows"], m["commands"], m["controller_inputs"]
    identical = outputs["compiled"] == outputs["python"]
    alone = {p: {"cpu_us": [], "wall_us": []} for p in ("compiled", "python")}
    master = {c: {"rtf": [], "cpu_rtf": [], "plant_us": [], "fmi_cost_us": [], "cosim_over_mono": []}
              for c in CONFIGURATIONS}
    sweep = {c: {"cpu_s": [], "wall_s": []} for c in CONFIGURATIONS}
    controller = []
    for config, (path, loop) in CONFIGURATIONS.items():   # imports, unpacking, first loads: not measured
        run(replace(setup_for(CONTACT, both[path], duration=0.1), loop=loop))
        run_case(_case(path), "contact",
                 {role: Path(both[path][role]).read_bytes() for role in ("plant", "controller")}, 1e-3, 0.1, loop=loop)
    for _ in range(reps):
        for path, lib in (("compiled", library), ("python", None)):
            cpu, wall = replay(lib, commands)
            alone[path]["cpu_us"].append(cpu * 1e6)
            alone[path]["wall_us"].append(wall * 1e6)
            m = monolithic(lib)
            mono[path]["cpu_us"].append(m["cpu"] * 1e6)
            mono[path]["wall_us"].append(m["wall"] * 1e6)
        for config, (path, loop) in CONFIGURATIONS.items():
            c0 = time.process_time()       # untimed: a timed run has clock reads (and the plain Python loop)
            r = run(replace(setup_for(CONTACT, both[path]), loop=loop))
            cpu = time.process_time() - c0
            if r.error:
                raise RuntimeError(r.error)
            master[config]["rtf"].append(CONTACT.duration / r.wall_time)
            master[config]["cpu_rtf"].append(CONTACT.duration / cpu)
            r = run(replace(setup_for(CONTACT, both[path]), timing=True, loop=loop))
            if r.error:
                raise RuntimeError(r.error)
            n = len(r.time) - 1
            wall_mono = statistics.median(mono["python" if path == "python" else "compiled"]["wall_us"][-1:]) * 1e-6
            master[config]["plant_us"].append(r.timing["plant"] / n * 1e6)
            like = path != "native"        # the monolithic loop runs the Python controller's law
            master[config]["fmi_cost_us"].append((r.timing["loop"] / n - wall_mono) * 1e6 if like else math.nan)
            master[config]["cosim_over_mono"].append(r.timing["loop"] / n / wall_mono if like else math.nan)
        controller.append(controller_alone(ctrl_inputs) * 1e6)
        for config, (path, loop) in CONFIGURATIONS.items():
            data = {role: Path(both[path][role]).read_bytes() for role in ("plant", "controller")}
            c0, w0 = time.process_time(), time.perf_counter()
            row = run_case(_case(path), "contact", data, 1e-3, None, loop=loop)
            sweep[config]["cpu_s"].append(time.process_time() - c0)
            sweep[config]["wall_s"].append(time.perf_counter() - w0)
            if row["error"]:
                raise RuntimeError(row["error"])
    parts = fmu_parts(fmus, reps)

    hold = 1e-3
    replay_error = reference_error(CONTACT.plant_parameters(), lambda t: commands[int(round(t / hold))],
                                   hold, CONTACT.duration)
    contact_error = closed_loop_error(CONTACT.duration, hold)
    from .reference_solver import DURATION, HOLD, PLANT, commands as step_commands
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
        "master_rtf_ratio": med(master["new"]["rtf"]) / med(master["old"]["rtf"]),
        "master_cpu_rtf_ratio": med(master["new"]["cpu_rtf"]) / med(master["old"]["cpu_rtf"]),
        "master_cpu_rtf_ratio_c_loop": med(master["new"]["cpu_rtf"]) / med(master["compiled_python_loop"]["cpu_rtf"]),
        "sweep_case": medians(sweep),
        "sweep_case_ratio_cpu": med(sweep["old"]["cpu_s"]) / med(sweep["new"]["cpu_s"]),
        "sweep_case_ratio_cpu_c_loop": med(sweep["compiled_python_loop"]["cpu_s"]) / med(sweep["new"]["cpu_s"]),
        "master_cpu_rtf_ratio_native": med(master["native"]["cpu_rtf"]) / med(master["new"]["cpu_rtf"]),
        "master_cpu_rtf_ratio_native_python_loop": (med(master["native_python_loop"]["cpu_rtf"])
                                                    / med(master["compiled_python_loop"]["cpu_rtf"])),
        "sweep_case_ratio_cpu_native": med(sweep["new"]["cpu_s"]) / med(sweep["native"]["cpu_s"]),
        "per_step_c_loop_us": parts,
        "plant_error_contact_4s_closed_loop": contact_error, "plant_error_contact_4s_replay": replay_error,
        "plant_error_step_size_test": step_error}
    a, m, w, mo = (figures["plant_doStep_alone_us"], figures["master"], figures["sweep_case"],
                   figures["monolithic_per_step_us"])
    print(f"plant doStep, compiled C vs Python, {reps} repetitions in one run (medians; CPU time, wall time)")
    print(f"  plant alone (contact, 4 s at 1 ms, no FMI): compiled {a['compiled']['cpu_us']:.1f} us CPU "
          f"({a['compiled']['wall_us']:.1f} wall), Python {a['python']['cpu_us']:.1f} us CPU "
          f"({a['python']['wall_us']:.1f} wall) per step, ratio {figures['plant_doStep_alone_ratio_cpu']:.1f}; "
          f"closed-loop trajectories bit-identical: {identical}")
    for config, label in LABELS.items():
        print(f"  through the fmpy master (contact, 4 s), {label}: real-time factor {m[config]['cpu_rtf']:.1f} on "
              f"CPU time ({m[config]['rtf']:.1f} wall); plant doStep {m[config]['plant_us']:.1f} us; FMI cost "
              f"(master loop - monolithic loop, wall) {m[config]['fmi_cost_us']:.1f} us per step; co-simulation / "
              f"monolithic {m[config]['cosim_over_mono']:.2f}")
    print(f"  real-time factor ratios (CPU): new / old {figures['master_cpu_rtf_ratio']:.2f} "
          f"({figures['master_rtf_ratio']:.2f} wall), C loop / Python loop with the compiled plant "
          f"{figures['master_cpu_rtf_ratio_c_loop']:.2f}; standalone C FMUs / Python-backed FMUs (compiled plant), "
          f"C loop {figures['master_cpu_rtf_ratio_native']:.2f}, Python loop "
          f"{figures['master_cpu_rtf_ratio_native_python_loop']:.2f}")
    print(f"  controller alone: {figures['controller_alone_cpu_us_per_sample']:.1f} us CPU per sample; "
          f"monolithic loop (no FMI) per step: {mo['compiled']['cpu_us']:.1f} us CPU with the compiled plant, "
          f"{mo['python']['cpu_us']:.1f} with the Python plant")
    for config, label in LABELS.items():
        print(f"  sweep case (contact, 4 s), {label}: {w[config]['cpu_s']:.3f} s CPU ({w[config]['wall_s']:.3f} wall), "
              f"{60 / w[config]['cpu_s']:.0f} cases per CPU minute per worker")
    print(f"  sweep cases per minute, new / old {figures['sweep_case_ratio_cpu']:.2f}, "
          f"C loop / Python loop with the compiled plant {figures['sweep_case_ratio_cpu_c_loop']:.2f}, "
          f"standalone C FMUs / Python-backed FMUs in the C loop {figures['sweep_case_ratio_cpu_native']:.2f} (CPU)")
    print_parts(parts)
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
