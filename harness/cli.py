"""Command line: ``python -m harness [build|contact|freespace|all] ...``."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .paper.scenarios import SCENARIOS

EPILOG = """\
examples:
  python -m harness contact                      build both FMUs, run the contact experiment
                                                 (m = 1 kg, b = 400 N s/m, k = 1600 N/m), write results/
  python -m harness all                          every experiment of the paper, comparisons, sensitivity:
                                                 results/report.md and .html, figures/, data/
  python -m harness contact --m 2 --b 800 --k 3200 --wall-stiffness 1e6
  python -m harness freespace --step 0.005       1.5 Hz, +-50 mm sine with a 5 ms communication step
  python -m harness build --fmu-dir build/fmus   only build the FMUs
  python -m harness ssp                          write results/loop.ssp and results/cross-check/
  python -m harness bench --reps 5 --profile     speed, overhead, memory and accuracy figures
  python -m harness faults                       the contact experiment with one physical fault each
  python -m harness sweep --grid controller.m=0.5,1,2 --grid controller.k=800,1600,3200
                                                 contact experiment over an m x k grid on a dask
                                                 LocalCluster; results/sweep/sweep.csv and a heat map
  python -m harness sweep --paper-line --name line    peak force along zeta = 5, wn = 40
  python -m harness sweep --random controller.mass_est=0.48:0.72 --samples 50 --scheduler tcp://host:8786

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


def _sweep(args, fmus) -> int:
    import time
    from .tools import sweep as sw
    from .tools.sweep_plots import heat_map, paper_line
    if args.paper_line:
        cases = [{"controller.m": m, "controller.b": 400 * m, "controller.k": 1600 * m}
                 for m in (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5)]
    else:
        spec = {k: [float(x) for x in v.split(",")] for k, v in (g.split("=", 1) for g in args.grid)}
        cases = sw.grid(spec) if spec else [{}]
        if args.random:
            rspec = {k: tuple(float(x) for x in v.split(":")) for k, v in (r.split("=", 1) for r in args.random)}
            cases = [{**c, **r} for c in cases for r in sw.random_cases(rspec, args.samples, args.seed)]
    table = args.out / "sweep" / f"{args.name}.csv"
    t0 = time.perf_counter()
    stats = sw.sweep(args.scenario, cases, table, {k: fmus[k] for k in ("plant", "controller")},
                     scheduler=args.scheduler, workers=args.workers, step=args.step, duration=args.duration,
                     progress=_progress("sweep") or (lambda k, n: print(f"  {k}/{n} cases done", flush=True)))
    wall = time.perf_counter() - t0
    rows = sw.read_table(table)
    if args.paper_line:
        paper_line(rows, table.with_name(f"{args.name}_paper_line"))
    elif {"controller.m", "controller.k"} <= set(rows[0]):
        heat_map(rows, table.with_name(f"{args.name}_heat_map"))
    parquet = sw.write_parquet(table)
    print(f"wrote {table}" + (f" and {parquet}" if parquet else "") + f": {stats['ran']} cases run "
          f"({stats['failed']} failed), {stats['skipped']} already done; "
          f"{60 * stats['ran'] / wall:.1f} cases per minute" if stats["ran"] else f"wrote {table}: nothing to run")
    return 0


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m harness", formatter_class=argparse.RawDescriptionHelpFormatter,
        description="Co-simulate Zhu & Barth's pneumatic impedance controller (FMU) with the "
                    "pneumatic cylinder plant (FMU) on an fmpy master.", epilog=EPILOG)
    parser.add_argument("what", choices=["build", "ssp", "bench", "sweep", "faults", *SCENARIOS, "all"],
                        help="what to run: build the FMUs, write the SSP archive, one experiment, or all")
    parser.add_argument("--m", type=float, help="target inertia m (kg)")
    parser.add_argument("--b", type=float, help="target damping b (N s/m)")
    parser.add_argument("--k", type=float, help="target stiffness k (N/m)")
    parser.add_argument("--wall-position", type=float, help="true wall position (m), default 0.0556")
    parser.add_argument("--wall-stiffness", type=float, help="wall stiffness (N/m), default 3e5")
    parser.add_argument("--step", type=float, default=1e-3,
                        help="communication step (s); the controller samples on its own 1 ms grid")
    parser.add_argument("--duration", type=float, help="simulated time (s), default per scenario")
    parser.add_argument("--out", type=Path, default=Path("results"), help="output folder (default: results)")
    parser.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus",
                        help="where the FMUs are built (default: build/fmus)")
    parser.add_argument("--retry-discard", type=int, default=0, metavar="N",
                        help="on fmi2Discard restore all FMUs and redo the step in up to 2**N sub-steps")
    parser.add_argument("--reps", type=int, default=5, help="bench: repetitions (default 5)")
    parser.add_argument("--profile", action="store_true",
                        help="bench: also print where one run's time goes (cProfile, by module)")
    sw = parser.add_argument_group("sweep", "design studies on dask.distributed")
    sw.add_argument("--scenario", default="contact", choices=list(SCENARIOS), help="scenario to sweep")
    sw.add_argument("--grid", action="append", default=[], metavar="FMU.NAME=V1,V2,..",
                    help="grid values of one parameter, e.g. controller.m=0.5,1,2 (repeatable)")
    sw.add_argument("--random", action="append", default=[], metavar="FMU.NAME=LOW:HIGH",
                    help="uniform random range of one parameter (repeatable), with --samples and --seed")
    sw.add_argument("--samples", type=int, default=20, help="random cases (default 20)")
    sw.add_argument("--seed", type=int, default=1, help="random seed (default 1)")
    sw.add_argument("--paper-line", action="store_true",
                    help="m from 0.25 to 2.5 kg with b = 400 m, k = 1600 m (zeta 5, wn 40), as in Figs. 6-8")
    sw.add_argument("--workers", type=int, help="LocalCluster workers (default: the machine's cores)")
    sw.add_argument("--scheduler", help="address of an existing dask scheduler, e.g. tcp://host:8786")
    sw.add_argument("--name", default="sweep", help="table name: <out>/sweep/<name>.csv (default sweep)")
    args = parser.parse_args(argv)

    if args.what == "bench":
        from .tools.bench import main as bench
        bench(args.reps, args.fmu_dir, with_profile=args.profile)
        return 0

    import build_fmu
    fmus = build_fmu.build(args.fmu_dir)
    for role, path in fmus.items():
        print(f"built {role} FMU: {path}")
    if args.what == "sweep":
        return _sweep(args, fmus)
    if args.what == "faults":
        from .paper.faults import run_faults
        rows = run_faults(fmus, args.out)
        print(f"wrote {args.out / 'faults.md'}: {sum(r['completed'] for r in rows)}/{len(rows)} fault runs completed")
        return 0
    if args.what == "build":
        return 0
    if args.what == "ssp":
        from .tools.crosscheck import write_cross_check
        from .tools.ssp import write_ssp
        path = write_ssp(args.out / "loop.ssp", fmus)
        print(f"wrote {path} (SystemStructure.ssd: the Fig. 7 contact experiment; variants "
              "fig4_pressure.ssd, fig5_freespace.ssd, fig6_contact.ssd, fig8_contact.ssd)")
        for folder in write_cross_check(fmus, args.out / "cross-check").values():
            print(f"wrote {folder} (FMI cross-check files: _in.csv, _ref.csv, _ref.opt)")
        return 0

    if args.what == "all":
        from .paper.study import run_study
        runs = run_study(fmus, args.out, step=args.step, progress=lambda key: print(f"running {key} ...", flush=True))
        failed = [k for k, r in runs.items() if r["result"].error]
        print(f"wrote {args.out / 'report.md'}, {args.out / 'report.html'}, figures/ and data/ "
              f"({len(runs)} runs, {len(failed)} failed)")
        return 1 if failed else 0

    from .paper.experiment import run_scenario
    from .paper import figures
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
                                       plant=plant, progress=_progress(name), retry_discard=args.retry_discard)
        for t, fmu, n in result.retries:
            print(f"  retried the step at t = {t:.6g} s with {fmu} in {n} sub-steps after fmi2Discard")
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
