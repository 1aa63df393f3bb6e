"""Command line: ``python -m harness [build|contact|freespace|all] ...``."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .scenarios import PAPER_PEAK_FORCE, PAPER_SETS, SCENARIOS

EPILOG = """\
examples:
  python -m harness contact                      build both FMUs, run the contact experiment
                                                 (m = 1 kg, b = 400 N s/m, k = 1600 N/m), write results/
  python -m harness all                          every experiment of the paper, comparisons, sensitivity:
                                                 results/report.md and .html, figures/, data/
  python -m harness contact --m 2 --b 800 --k 3200 --wall-stiffness 1e6
  python -m harness freespace --step 0.005       1.5 Hz, +-50 mm sine with a 5 ms communication step
  python -m harness build --fmu-dir build/fmus   only build the FMUs
  python -m harness ssp                          write results/loop.ssp (FMUs, wiring, parameter sets)
  python -m harness bench --reps 5               speed, overhead, memory and accuracy figures

Units are SI (m, s, N, Pa).  Positive x extends the rod toward the wall.
"""


def _progress(label: str):
    if not sys.stderr.isatty():
        return None

    def show(i: int, n: int) -> None:
        width = 30
        done = int(width * i / max(n, 1))
        sys.stderr.write(f"\r{label} [{'#' * done}{'.' * (width - done)}] {100 * i // max(n, 1):3d}%")
        if i >= n:
            sys.stderr.write("\n")
        sys.stderr.flush()
    return show


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m harness", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Co-simulate Zhu & Barth's pneumatic impedance controller (FMU) with the "
                    "pneumatic cylinder plant (FMU) on an fmpy master.", epilog=EPILOG)
    parser.add_argument("what", choices=["build", "ssp", "bench", *SCENARIOS, "all"],
                        help="what to run: build the FMUs, write the SSP archive, one experiment, or all")
    parser.add_argument("--m", type=float, help="target inertia m (kg)")
    parser.add_argument("--b", type=float, help="target damping b (N s/m)")
    parser.add_argument("--k", type=float, help="target stiffness k (N/m)")
    parser.add_argument("--wall-position", type=float, help="true wall position (m), default 0.0556")
    parser.add_argument("--wall-stiffness", type=float, help="wall stiffness (N/m), default 3e5")
    parser.add_argument("--step", type=float, default=1e-3,
                        help="communication step (s), a whole multiple of the 1 ms controller period")
    parser.add_argument("--duration", type=float, help="simulated time (s), default per scenario")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results)")
    parser.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus",
                        help="where the FMUs are built (default: build/fmus)")
    parser.add_argument("--reps", type=int, default=5, help="bench: repetitions (default 5)")
    args = parser.parse_args(argv)

    if args.what == "bench":
        from .bench import main as bench
        bench(args.reps, args.fmu_dir)
        return 0

    import build_fmu
    fmus = build_fmu.build(args.fmu_dir)
    for role, path in fmus.items():
        print(f"built {role} FMU: {path}")
    if args.what == "build":
        return 0
    if args.what == "ssp":
        from .ssp import write_ssp
        path = write_ssp(args.out / "loop.ssp", fmus)
        print(f"wrote {path} (parameter sets fig4_pressure, fig5_freespace, fig6/7/8_contact)")
        return 0

    if args.what == "all":
        from .study import run_study
        runs = run_study(fmus, args.out, step=args.step, progress=lambda key: print(f"running {key} ...", flush=True))
        failed = [k for k, r in runs.items() if r["result"].error]
        print(f"wrote {args.out / 'report.md'}, {args.out / 'report.html'}, figures/ and data/ "
              f"({len(runs)} runs, {len(failed)} failed)")
        return 1 if failed else 0

    from .experiment import run_scenario
    from . import figures
    names = [args.what]
    status = 0
    for name in names:
        scenario = SCENARIOS[name]
        imp = {k: getattr(args, k) for k in ("m", "b", "k") if getattr(args, k) is not None}
        if imp:
            base = {**scenario.controller}
            scenario = scenario.with_impedance(imp.get("m", base["m"]), imp.get("b", base["b"]),
                                               imp.get("k", base["k"]))
        plant = {}
        if args.wall_position is not None:
            plant["wall_position"] = args.wall_position
        if args.wall_stiffness is not None:
            plant["wall_stiffness"] = args.wall_stiffness
        result, summary = run_scenario(scenario, fmus, args.out, step=args.step, duration=args.duration,
                                       plant=plant, progress=_progress(name))
        if not result.error:
            if name == "pressure":
                figures.pressure_figure(result, args.out / name)
            elif name == "freespace":
                figures.position_figure(result, args.out / name, scenario.description[:60])
            else:
                c = scenario.controller
                figures.contact_figure(result, args.out / name, f"contact: m = {c['m']:g}, b = {c['b']:g}, "
                                       f"k = {c['k']:g}", plant.get("wall_position", scenario.plant["wall_position"]))
        print(f"{name}: {scenario.description}")
        print(f"  wrote {args.out / (name + '.csv')}, .json, .png and .svg; wall time {result.wall_time:.2f} s")
        print("  " + json.dumps(summary))
        if result.error:
            print(f"  ERROR: {result.error}", file=sys.stderr)
            status = 1
    return status
