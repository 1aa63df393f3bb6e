"""Benchmark of the closed loop: prints a table of figures and writes them as JSON, asserts nothing.

    python -m harness bench [--reps 5] [--profile] [--out results]

Contact experiment (Fig. 7 set), 4 s simulated, 1 ms communication step, the plant at
its default rtol (the accuracy the step-size test states).  All figures are medians
over the repetitions, with min..max; ratios are taken within this one run, since the
machine is shared and noisy.  The master runs its C stepping loop (``Setup.loop`` "auto"),
whose timers also give each exchange call's time; the real-time factor is given for both
loops on CPU time, side by side.  The monolithic loop runs the plant's compiled step taken
from the plant FMU, the step the FMU runs, so the FMI cost compares like with like.

The same run measures the standalone C FMUs (``fmu_build.standalone``, built into a
temporary folder) beside the Python-backed ones, repetitions interleaved (``side_by_side``):
the real-time factor of both stepping loops, sweep cases per CPU minute per worker, the
controller FMU alone per sample (through fmpy, and from a C host for the C FMU), the
ratios, and the valve activity of each kind's run.
"""
from __future__ import annotations

import json
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..paper.experiment import setup_for
from ..paper.valves import valve_at_limit_fraction, valve_hf_rms
from ..cosim.collector import collector_paused
from ..cosim.master import run
from .rig_budget import budget, controller_samples
from ..paper.scenarios import CONTACT


def _stats(xs):
    return statistics.median(xs), min(xs), max(xs)


@collector_paused()      # as the master's runs are: like with like
def monolithic(setup, split: dict | None = None, library=None) -> float:
    """The same physics called directly (fmu_src, no FMI), same order; returns wall seconds.
    ``library``: the plant's compiled step (``compiled.library_from_fmu``), the one the
    plant FMU runs, so that the FMI cost compares like with like; None: the Python step.
    With ``split`` (a dict), also adds the seconds of source, controller and plant to it
    (the clock calls then cost a little themselves)."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    clock = time.perf_counter
    t0 = clock()
    plant = PlantSimulator(setup.parameters["plant"], library=library)
    ctrl = ImpedanceController(setup.parameters["controller"])
    source = setup.sources["reference"]
    h = setup.step
    n = int(round(setup.stop_time / h))
    ts = tc = tp = 0.0
    for i in range(n):
        c0 = clock() if split is not None else 0.0
        o = plant.outputs
        u = dict(source(i * h), x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"],
                 f_loadcell=o["f_loadcell"])
        c1 = clock() if split is not None else 0.0
        c = ctrl.output_at(u)
        c2 = clock() if split is not None else 0.0
        plant.advance(h, {"u_valve_a": c["u_valve_a"], "u_valve_b": c["u_valve_b"], "f_ext": 0.0})
        c3 = clock() if split is not None else 0.0
        ctrl.advance(h, u)
        if split is not None:
            c4 = clock()
            ts, tc, tp = ts + c1 - c0, tc + (c2 - c1) + (c4 - c3), tp + c3 - c2
    wall = clock() - t0
    if split is not None:
        for key, value in (("source", ts), ("controller", tc), ("plant", tp)):
            split[key] = split.get(key, 0.0) + value
    return wall


def valve_activity(result) -> dict:
    """The standard valve-activity figures (``harness.paper.metrics``) of the benchmark's
    closed-loop run: its speed figures mean little if the valves chatter."""
    u = (result["u_valve_a"], result["u_valve_b"])
    return {"valve_hf_rms_V": valve_hf_rms(result.time, *u), "valve_at_limit_fraction": valve_at_limit_fraction(*u)}


def ssp_for_masters(fmus: dict) -> Path:
    """The Fig. 7 loop as an SSP, with the controller's computational_delay on, so that a
    Jacobi master (Ecos) and the fmpy master compute the same, stable trajectory."""
    from ..interop.ssp import paper_parameter_sets, write_ssp
    sets = paper_parameter_sets()
    s = {k: dict(v) for k, v in sets["fig7_contact"].items()}
    s["controller"]["computational_delay"] = True
    return write_ssp(Path(tempfile.mkdtemp(prefix="bench_")) / "loop.ssp", fmus, parameter_sets={"fig7_delay": s})


def ecos_run(ssp: Path, duration: float) -> float | None:
    """Wall seconds of the loop from the .ssp under Ecos, or None without ecospy."""
    try:
        from ecospy import EcosSimulation
    except (ImportError, OSError):
        return None
    t0 = time.perf_counter()
    sim = EcosSimulation(ssp_path=str(ssp), step_size=1e-3)
    sim.init(parameter_set="fig7_delay")
    sim.step(int(round(duration / 1e-3)))
    sim.terminate()
    return time.perf_counter() - t0


def fmpy_ssp_run(ssp: Path, duration: float) -> float:
    from ..interop.ssp import read_ssp
    setup = replace(read_ssp(ssp, "fig7_delay", stop_time=duration), record={"plant": ["x"]})
    t0 = time.perf_counter()
    run(setup)
    return time.perf_counter() - t0


def peak_memory(fmus: dict, duration: float) -> float:
    """Peak resident memory (MB) of a fresh process running the contact loop for ``duration``."""
    paths = {k: str(v) for k, v in fmus.items()}
    code = (f"import resource, sys; sys.path[:0] = {sys.path!r}\n"
            "from harness.paper.experiment import setup_for\nfrom harness.cosim.master import run\n"
            "from harness.paper.scenarios import CONTACT\n"
            f"fmus = {paths!r}\n"
            f"r = run(setup_for(CONTACT, fmus, duration={duration}))\n"
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return float(out.stdout.strip().splitlines()[-1])


def plant_accuracy() -> dict:
    """Plant error against the independent scipy DOP853 solution (``reference_solver``) on
    the step-size test's case, at 1 ms."""
    from .reference_solver import DURATION, HOLD, PLANT, commands, reference_run
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    t, y = reference_run(PLANT, commands, HOLD, DURATION)
    sim = PlantSimulator(PLANT)
    xs, ps = [sim.outputs["x"]], [sim.outputs["pa"]]
    for i in range(int(round(DURATION / 1e-3))):
        sim.step(1e-3, *commands(i * 1e-3))
        if (i + 1) % 5 == 0:
            xs.append(sim.outputs["x"])
            ps.append(sim.outputs["pa"])
    return {"max_dx_m": float(np.max(np.abs(np.array(xs) - y[:, 0]))),
            "max_dpa_Pa": float(np.max(np.abs(np.array(ps) - y[:, 2])))}


def table(f: dict, duration: float, h: float) -> str:
    """The figures as a table: quantity, median, min..max (or the single value)."""
    def stat(triple, unit, scale=1.0, digits=2):
        med, lo, hi = (x * scale for x in triple)
        return f"{med:.{digits}f} {unit}".strip(), f"{lo:.{digits}f} .. {hi:.{digits}f}"

    loops = f["loops"]
    rows = [("whole run, fmpy master", *stat(f["wall_s"], "s")),
            ("real-time factor", *stat(f["rtf"], "", digits=1)),
            ("real-time factor on CPU time, C stepping loop", *stat(loops["c"]["cpu_rtf"], "", digits=1)),
            ("real-time factor on CPU time, Python stepping loop", *stat(loops["python"]["cpu_rtf"], "", digits=1)),
            ("C loop / Python loop (CPU time; wall time)",
             f"{loops['cpu_ratio']:.2f}; {loops['wall_ratio']:.2f}", ""),
            ("start-up (unpack, load, initialise)", *stat(f["start_up_s"], "s")),
            ("whole run, recording 2 signals", *stat(f["lean_wall_s"], "s"))]
    rows += [(f"per step: {k}", *stat(v, "us", digits=1)) for k, v in f["per_step_us"].items()]
    rows += [(f"per step, monolithic: {k}", f"{v:.1f} us", "") for k, v in f["monolithic_per_step_us"].items()]
    rows += [(f"per call, C loop: {k}", *stat(v, "us", digits=2)) for k, v in f["per_call_us"].items()]
    rows += [("plant step in the monolithic run", f["monolithic_plant_step"], ""),
             ("FMI cost per step (32 signals recorded)", *stat(f["fmi_cost_per_step_us"], "us", digits=1)),
             ("FMI cost per step (2 signals recorded)", *stat(f["fmi_cost_lean_per_step_us"], "us", digits=1)),
             ("monolithic run (no FMI)", *stat(f["monolithic_s"], "s")),
             ("co-simulation / monolithic (whole run, loop)",
              f"{f['cosim_over_monolithic']:.2f}, {f['cosim_loop_over_monolithic']:.2f}", "")]
    rig = f["controller_alone_per_sample"]
    rows += [(f"controller FMU alone per {h * 1e3:g} ms sample: median, 99 %, 99.9 %, max",
              f"{rig['median_us']:.1f}, {rig['p99_us']:.1f}, {rig['p999_us']:.1f}, {rig['max_us']:.0f} us", ""),
             ("real-time margin at 99 %, 99.9 %", f"{rig['margin_p99']:.0f}x, {rig['margin_p999']:.1f}x", "")]
    if f["ecos_s"]:
        rows += [("same SSP under Ecos (computational delay on)", *stat(f["ecos_s"], "s")),
                 ("same SSP under the fmpy master", *stat(f["fmpy_ssp_s"], "s")),
                 ("fmpy master / Ecos", f"{f['fmpy_over_ecos']:.2f}", "")]
    else:
        rows.append(("Ecos", "not usable here (needs libtbb12)", ""))
    rows += [(f"wall time of a {d:g} s run", f"{w:.2f} s", f"{w / d:.3f} s per s")
             for d, w in f["wall_vs_duration_s"].items()]
    rows += [(f"wall time with a {st * 1e3:g} ms step ({duration:g} s)", f"{w:.2f} s", "")
             for st, w in f["wall_vs_step_s"].items()]
    rows += [(f"peak memory, fresh process, {d:g} s run", f"{m:.0f} MB", "") for d, m in f["peak_memory_MB"].items()]
    acc = f["plant_accuracy"]
    rows += [("plant at 1 ms vs DOP853 rtol 1e-11: max |dx|", f"{acc['max_dx_m'] * 1e6:.2f} um", ""),
             ("plant at 1 ms vs DOP853 rtol 1e-11: max |dpa|", f"{acc['max_dpa_Pa']:.2f} Pa", "")]
    rows += [("valve commands above 50 Hz, RMS (larger valve)", f"{f['valve_hf_rms_V']:.3f} V", "the closed-loop run"),
             ("valve commands at 0 V or 10 V", f"{100 * f['valve_at_limit_fraction']:.2f} %", "of its samples")]
    w = [max(len(r[i]) for r in rows + [("quantity", "median", "range or note")]) for i in range(3)]
    lines = [f"  {'quantity':{w[0]}}  {'median':>{w[1]}}  range or note", "  " + "-" * (sum(w) + 4)]
    lines += [f"  {a:{w[0]}}  {b:>{w[1]}}  {c}" for a, b, c in rows]
    return "\n".join(lines)


PROFILE_GROUPS = (
    ("plant physics (plant/, ode, gas, cylinder)", ("/plant/", "/ode.py", "/gas.py", "/cylinder.py")),
    ("controller (controller/)", ("/controller/",)),
    ("FMU adapter (fmi_adapter, value_access, call_sequence, declarations)",
     ("/fmi_adapter.py", "/value_access.py", "/call_sequence.py", "/declarations.py")),
    ("master (harness/)", ("/harness/",)),
)


def profile(setup, top: int = 12) -> dict:
    """Where one co-simulation run's time goes (cProfile; the FMUs' Python code runs in
    this process, so it is seen too): seconds of own time per group, and the top functions.
    The rest is the C side: ctypes, the FMI runtime, numpy."""
    import cProfile
    import pstats
    prof = cProfile.Profile()
    prof.enable()
    run(setup)
    prof.disable()
    stats = pstats.Stats(prof).stats
    groups = {name: 0.0 for name, _ in PROFILE_GROUPS}
    groups["other (ctypes, FMI runtime, builtins, numpy)"] = 0.0
    total = 0.0
    for (filename, _, _), (_, _, own, _, _) in stats.items():
        total += own
        name = next((g for g, marks in PROFILE_GROUPS if any(m in filename for m in marks)),
                    "other (ctypes, FMI runtime, builtins, numpy)")
        groups[name] += own
    ranked = sorted(stats.items(), key=lambda kv: kv[1][2], reverse=True)[:top]
    print(f"profile of one run (cProfile, {total:.2f} s with its own overhead):")
    for name, own in groups.items():
        print(f"  {own / total * 100:5.1f} %  {name}")
    print("  top functions by own time:")
    for (filename, line, func), (_, calls, own, _, _) in ranked:
        print(f"    {own / total * 100:5.1f} %  {calls:8d} calls  {func} ({Path(filename).name}:{line})")
    return {name: own / total for name, own in groups.items()}


KINDS = {"python": "Python-backed FMUs", "c": "standalone C FMUs"}
"""The two kinds of FMU the benchmark sets side by side: ``python -m harness build``'s and
``fmu_build.standalone``'s (the same variables, bit-identical results)."""


def native_fmus(folder: Path | None = None):
    """The standalone C FMUs (plant and controller) built into ``folder`` (a temporary one by
    default), or a str saying why they could not be built."""
    from fmu_build.standalone import build_native
    folder = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="bench_native_"))
    try:
        built = build_native(folder, roles=("controller", "plant"), win64=False)
    except Exception as e:  # noqa: BLE001 - no compiler, a build error: the Python kind is still measured
        return f"the standalone C FMUs could not be built: {e}"
    if set(built) != {"controller", "plant"}:
        return f"the standalone C FMUs could not be built (built only {', '.join(built) or 'none'})"
    return built


def sweep_case_cpu(fmus: dict, duration: float, step: float, loop: str = "auto", kind: str = "python") -> float:
    """CPU seconds of one sweep case (``sweep.run_case``: the contact scenario with one
    setting changed, the run and its summary and verdict), as a sweep's worker spends them;
    ``kind``: which of the project's FMUs ``fmus`` are ("python" or "c")."""
    from ..studies.sweep import labelled, run_case
    data = {role: Path(fmus[role]).read_bytes() for role in ("plant", "controller")}
    case = labelled([{"controller.k": 800.0}], kind)[0]
    c0 = time.process_time()
    row = run_case(case, "contact", data, step, duration, loop=loop)
    cpu = time.process_time() - c0
    if row["error"]:
        raise RuntimeError(row["error"])
    return cpu


def side_by_side(kinds: dict, reps: int, duration: float = 4.0, h: float = 1e-3) -> dict:
    """Both kinds of FMU in one run, repetitions interleaved: the real-time factor on CPU time
    of the whole ``run()`` with the C and the Python stepping loop, the sweep cases per CPU
    minute per worker, the controller FMU alone per sample (through fmpy; and from a C host,
    ``rig_budget.controller_samples_c``, for the kind that needs no Python), the ratios C /
    Python kind, and whether both kinds record the same run bit for bit."""
    from .rig_budget import controller_samples_c
    figures: dict = {k: {"cpu_rtf": {"c": [], "python": []}, "sweep_cpu_s": []} for k in kinds}
    setups = {k: setup_for(CONTACT, f, duration=duration, step=h) for k, f in kinds.items()}
    for k, s in setups.items():             # imports, unpacking, first loads: not measured
        for loop in ("c", "python"):
            run(replace(s, loop=loop, stop_time=0.1))
        sweep_case_cpu(kinds[k], 0.1, h, kind=k)
    for _ in range(reps):
        for k, s in setups.items():
            for loop in ("c", "python"):
                c0 = time.process_time()
                r = run(replace(s, loop=loop))
                cpu = time.process_time() - c0
                if r.error:
                    raise RuntimeError(r.error)
                figures[k]["cpu_rtf"][loop].append(duration / cpu)
            figures[k]["sweep_cpu_s"].append(sweep_case_cpu(kinds[k], duration, h, kind=k))
    records = {k: run(s) for k, s in setups.items()}
    for k, f in figures.items():
        f["cpu_rtf"] = {loop: _stats(v) for loop, v in f["cpu_rtf"].items()}
        f["sweep_cases_per_cpu_minute"] = _stats([60.0 / c for c in f["sweep_cpu_s"]])
        f["sweep_cpu_s"] = _stats(f["sweep_cpu_s"])
        rec, params = records[k], setups[k].parameters["controller"]
        samples = np.concatenate([controller_samples(kinds[k]["controller"], rec, params, h)[0]
                                  for _ in range(max(1, reps // 2))])
        f["controller_per_sample_fmpy"] = budget(samples, h)
        if k == "c":
            samples = np.concatenate([controller_samples_c(kinds[k]["controller"], rec, params, h)[0]
                                      for _ in range(max(1, reps // 2))])
            f["controller_per_sample_c_host"] = budget(samples, h)
        f.update(valve_activity(rec))
    out = {"kinds": figures}
    if set(kinds) == set(KINDS):
        py, c = figures["python"], figures["c"]
        out["ratios_c_over_python"] = {
            "cpu_rtf_c_loop": c["cpu_rtf"]["c"][0] / py["cpu_rtf"]["c"][0],
            "cpu_rtf_python_loop": c["cpu_rtf"]["python"][0] / py["cpu_rtf"]["python"][0],
            "sweep_cases_per_cpu_minute": c["sweep_cases_per_cpu_minute"][0] / py["sweep_cases_per_cpu_minute"][0],
            "controller_median_fmpy": py["controller_per_sample_fmpy"]["median_us"]
            / c["controller_per_sample_fmpy"]["median_us"]}
        out["same_record"] = all(np.array_equal(records["python"][n], records["c"][n], equal_nan=True)
                                 for n in records["python"].columns)
    return out


def side_by_side_table(f: dict, h: float) -> str:
    """The side-by-side figures as a table: a row per figure, a column per kind."""
    kinds = [k for k in KINDS if k in f["kinds"]]
    per = f["kinds"]

    def rig(b):
        return f"{b['median_us']:.2f} / {b['p999_us']:.1f} us" if b else "-"
    rows = [("real-time factor on CPU time, C stepping loop",
             *[f"{per[k]['cpu_rtf']['c'][0]:.1f}" for k in kinds]),
            ("real-time factor on CPU time, Python stepping loop",
             *[f"{per[k]['cpu_rtf']['python'][0]:.1f}" for k in kinds]),
            ("sweep cases (contact, 4 s) per CPU minute per worker",
             *[f"{per[k]['sweep_cases_per_cpu_minute'][0]:.0f}" for k in kinds]),
            (f"controller FMU alone per {h * 1e3:g} ms sample via fmpy: median / 99.9 %",
             *[rig(per[k]["controller_per_sample_fmpy"]) for k in kinds]),
            (f"controller FMU alone per {h * 1e3:g} ms sample, C host: median / 99.9 %",
             *[rig(per[k].get("controller_per_sample_c_host")) for k in kinds]),
            ("valve commands above 50 Hz, RMS (larger valve)", *[f"{per[k]['valve_hf_rms_V']:.3f} V" for k in kinds]),
            ("valve commands at 0 V or 10 V", *[f"{100 * per[k]['valve_at_limit_fraction']:.2f} %" for k in kinds])]
    header = ("quantity (medians)", *[KINDS[k] for k in kinds])
    if "ratios_c_over_python" in f:
        r = f["ratios_c_over_python"]
        header += ("C / Python",)
        rows = [row + (ratio,) for row, ratio in zip(rows, (
            f"{r['cpu_rtf_c_loop']:.2f}", f"{r['cpu_rtf_python_loop']:.2f}", f"{r['sweep_cases_per_cpu_minute']:.2f}",
            f"{1 / r['controller_median_fmpy']:.2f}", "", "", ""))]
    w = [max(len(row[i]) for row in rows + [header]) for i in range(len(header))]
    lines = ["  " + "  ".join(f"{c:{w[i]}}" if i == 0 else f"{c:>{w[i]}}" for i, c in enumerate(header)),
             "  " + "-" * (sum(w) + 2 * (len(w) - 1))]
    lines += ["  " + "  ".join(f"{c:{w[i]}}" if i == 0 else f"{c:>{w[i]}}" for i, c in enumerate(row)) for row in rows]
    if "same_record" in f:
        lines.append(f"  both kinds record the same contact run bit for bit: {f['same_record']}")
    return "\n".join(lines)


STAGES = ("repetitions", "Python and C FMUs side by side", "controller alone", "other masters", "duration and step",
          "memory", "accuracy")


def main(reps: int = 5, fmus: dict | None = None, with_profile: bool = False, progress=None,
         out: Path | None = None, native: dict | None = None) -> dict:
    """Run the benchmark on ``fmus`` (the Python-backed FMUs, built into a temporary folder if
    None) and, side by side, on ``native`` (the standalone C FMUs, built into a temporary
    folder if None); print a table; write the figures to ``out`` (JSON) if given.
    ``progress(n, stage)`` after each stage, with ``progress.total`` set to the number of stages."""
    if fmus is None:
        import build_fmu
        fmus = build_fmu.build(Path(tempfile.mkdtemp(prefix="bench_fmus_")))
    if native is None:
        native = native_fmus()
    if progress is not None:
        progress.total = len(STAGES)

    def stage(name):
        if progress is not None:
            progress(STAGES.index(name) + 1, name)
    duration, h = 4.0, 1e-3
    n = int(round(duration / h))
    from fmu_src.pneumatic_impedance.plant import compiled
    library = compiled.library_from_fmu(fmus["plant"], tempfile.mkdtemp(prefix="bench_lib_"))
    base = replace(setup_for(CONTACT, fmus, duration=duration), timing=True)
    lean = replace(base, record={"plant": ["x", "f_contact"]})
    walls, lean_walls, loops, lean_loops, mono, per_step, per_call = [], [], [], [], [], {}, {}
    by_loop = {k: {"cpu_rtf": [], "rtf": []} for k in ("c", "python")}
    for kind in by_loop:                     # imports and first loads out of the figures
        run(replace(base, timing=False, loop=kind, stop_time=0.1))
    for _ in range(reps):
        for kind in by_loop:                 # the same run with either stepping loop, untimed
            c0 = time.process_time()
            r = run(replace(base, timing=False, loop=kind))
            cpu = time.process_time() - c0
            if r.error:
                raise RuntimeError(r.error)
            by_loop[kind]["cpu_rtf"].append(duration / cpu)
            by_loop[kind]["rtf"].append(duration / r.wall_time)
        for setup, wall_list, loop_list in ((base, walls, loops), (lean, lean_walls, lean_loops)):
            r = run(setup)
            if r.error:
                raise RuntimeError(r.error)
            wall_list.append(r.wall_time)
            loop_list.append(r.timing["loop"])
            if setup is base:
                recorded = r
                t = r.timing
                other = t["loop"] - t["plant"] - t["controller"] - t["exchange"] - t["record"]
                for key, value in (("plant doStep", t["plant"]), ("controller doStep", t["controller"]),
                                   ("exchange (sets, gets)", t["exchange"]), ("recording", t["record"]),
                                   ("master loop, rest", other)):
                    per_step.setdefault(key, []).append(value / n * 1e6)
                for key, value in t.items():
                    if key.startswith("call "):
                        per_call.setdefault(key[5:], []).append(value / n * 1e6)
        mono.append(monolithic(base, library=library))
    stage("repetitions")
    if isinstance(native, str):
        print(f"note: {native}; the side-by-side figures have the Python-backed FMUs only")
        kinds = side_by_side({"python": fmus}, reps, duration, h)
        kinds["c_fmus"] = native
    else:
        kinds = side_by_side({"python": fmus, "c": native}, reps, duration, h)
    stage("Python and C FMUs side by side")
    split: dict = {}
    monolithic(base, split, library=library)
    mono_split = {k: v / n * 1e6 for k, v in split.items()}
    fmi_cost = [(lp - m) / n * 1e6 for lp, m in zip(loops, mono)]
    lean_fmi_cost = [(lp - m) / n * 1e6 for lp, m in zip(lean_loops, mono)]
    rig = budget(np.concatenate([controller_samples(fmus["controller"], recorded, base.parameters["controller"], h)[0]
                                 for _ in range(max(1, reps // 2))]), h)
    stage("controller alone")
    ssp = ssp_for_masters(fmus)
    ecos = [e for e in (ecos_run(ssp, duration) for _ in range(max(1, reps // 2))) if e is not None]
    fmpy_ssp = [fmpy_ssp_run(ssp, duration) for _ in range(max(1, reps // 2))] if ecos else []
    stage("other masters")
    scaling = {d: _stats([run(setup_for(CONTACT, fmus, duration=d)).wall_time for _ in range(2)])[0]
               for d in (1.0, 4.0, 16.0)}
    steps = {}
    for s in (1e-4, 1e-3, 5e-3):   # the controller samples at 1 ms throughout
        res = [run(setup_for(CONTACT, fmus, step=s, duration=duration)) for _ in range(2)]
        if any(r.error for r in res):
            raise RuntimeError(res[0].error)
        steps[s] = _stats([r.wall_time for r in res])[0]
    stage("duration and step")
    mem = {d: peak_memory(fmus, d) for d in (15.0, 60.0)}
    stage("memory")
    acc = plant_accuracy()
    stage("accuracy")
    activity = valve_activity(recorded)
    figures = {
        **activity,
        "wall_s": _stats(walls), "rtf": _stats([duration / w for w in walls]),
        "lean_wall_s": _stats(lean_walls), "lean_rtf": _stats([duration / w for w in lean_walls]),
        "loop_s": _stats(loops), "start_up_s": _stats([w - lp for w, lp in zip(walls, loops)]),
        "per_step_us": {k: _stats(v) for k, v in per_step.items()},
        "per_call_us": {k: _stats(v) for k, v in per_call.items()},
        "loops": {**{k: {q: _stats(v) for q, v in d.items()} for k, d in by_loop.items()},
                  "cpu_ratio": (statistics.median(by_loop["c"]["cpu_rtf"])
                                / statistics.median(by_loop["python"]["cpu_rtf"])),
                  "wall_ratio": statistics.median(by_loop["c"]["rtf"]) / statistics.median(by_loop["python"]["rtf"])},
        "monolithic_plant_step": "compiled" if library is not None else "python",
        "monolithic_per_step_us": mono_split,
        "fmi_cost_per_step_us": _stats(fmi_cost), "fmi_cost_lean_per_step_us": _stats(lean_fmi_cost),
        "monolithic_s": _stats(mono),
        "cosim_over_monolithic": statistics.median(walls) / statistics.median(mono),
        "cosim_loop_over_monolithic": statistics.median(loops) / statistics.median(mono),
        "ecos_s": _stats(ecos) if ecos else None,
        "fmpy_ssp_s": _stats(fmpy_ssp) if fmpy_ssp else None,
        "fmpy_over_ecos": statistics.median(fmpy_ssp) / statistics.median(ecos) if ecos else None,
        "controller_alone_per_sample": rig, "wall_vs_duration_s": scaling, "wall_vs_step_s": steps,
        "peak_memory_MB": mem, "plant_accuracy": acc, "side_by_side": kinds}
    print(f"contact experiment (Fig. 7 set), {duration:g} s simulated, step {h * 1e3:g} ms, {reps} repetitions")
    print(table(figures, duration, h))
    print(f"Python-backed and standalone C FMUs side by side (CPU time of the whole run; {reps} repetitions "
          "interleaved; read the ratios)")
    print(side_by_side_table(kinds, h))
    if with_profile:
        figures["profile_shares"] = profile(lean)
    if out is not None:
        out = Path(out)
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(figures, indent=2, default=str) + "\n")
        print(f"wrote {out}")
    return figures
