"""Design studies on Dask from the command line: ``sweep`` (a scenario over a grid or random
cases) and ``envelope`` (which target impedances render stably); both append to a table
and skip the cases already in it."""
from __future__ import annotations

import contextlib
import sys
import time
from pathlib import Path

from ..cli_exit import EXIT_FAILED, EXIT_OK, EXIT_TRIPPED, MissingExtra
from ..cli_fmus import check_fmus, fmus_for
from ..cli_input import UsageError, check_name, check_output, check_positive, check_timing, number_list, \
    parse_settings, parse_value
from ..cli_output import Progress, fault_name
from ..cli_scenario import scenario_from
from ..paper.scenarios import split_settings


def _need_dask() -> None:
    try:
        import dask.distributed  # noqa: F401 - only whether it is installed
    except ImportError:
        raise MissingExtra("needs dask.distributed, which is not installed: "
                           "python -m pip install \".[sweep]\" "
                           "(or: python -m pip install \"dask[distributed]\")") from None


def _sweep_cases(args, scenario) -> list:
    from ..studies import sweep as sw
    if args.paper_line:
        if args.grid or args.random:
            raise UsageError("--paper-line: the paper's line is its own grid; leave out --grid and --random")
        return [{"controller.m": m, "controller.b": 400 * m, "controller.k": 1600 * m}
                for m in (0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 2.5)]
    spec = {}
    for g in args.grid:
        key, eq, text = g.partition("=")
        if not eq:
            raise UsageError(f"--grid {g!r}: write FMU.NAME=V1,V2,.. e.g. controller.m=0.5,1,2")
        fmu, name = check_name("--grid", key.strip(), scenario)
        key = f"{fmu}.{name}"
        spec[key] = [parse_value("--grid", key, v) for v in text.split(",") if v.strip()]
        if not spec[key]:
            raise UsageError(f"--grid {g!r}: no values")
    cases = sw.grid(spec) if spec else [{}]
    if args.random:
        check_positive("--samples", args.samples)
        rspec = {}
        for r in args.random:
            key, eq, text = r.partition("=")
            lo_hi = text.split(":")
            if not eq or len(lo_hi) != 2:
                raise UsageError(f"--random {r!r}: write FMU.NAME=LOW:HIGH, e.g. plant.moving_mass=0.4:1.0")
            fmu, name = check_name("--random", key.strip(), scenario)
            key = f"{fmu}.{name}"
            lo, hi = (parse_value("--random", key, v) for v in lo_hi)
            if not lo <= hi:
                raise UsageError(f"--random {r}: LOW must not exceed HIGH")
            rspec[key] = (lo, hi)
        cases = [{**c, **x} for c in cases for x in sw.random_cases(rspec, args.samples, args.seed)]
    return cases


def _table_counts(table: Path, cases: list) -> dict:
    from ..studies import sweep as sw
    ids = {sw.case_id(c) for c in cases}
    rows = [r for r in sw.read_table(table) if r["case_id"] in ids]
    failed = [r for r in rows if r["error"]]
    tripped = [r for r in rows if not r["error"] and r.get("fault_code") not in (0, 0.0)]
    unstable = [r for r in rows if not r["error"] and r.get("fault_code") in (0, 0.0) and r.get("stable") != 1.0]
    return {"rows": rows, "failed": failed, "tripped": tripped, "unstable": unstable}


def _dask_run_fmus(args, scenario=None) -> dict:
    """The last checks of a run on Dask (workers, the extra, the output folder, the FMU
    options), then the FMUs it runs."""
    if args.workers is not None:
        check_positive("--workers", args.workers)
    _need_dask()
    check_output("--out", args.out)
    check_fmus(args, scenarios=None if scenario is None else [scenario])
    return fmus_for(args)


def cmd_sweep(args) -> int:
    from ..studies import sweep as sw
    scenario, base = scenario_from(args, args.scenario)
    check_timing(args.step, scenario.duration)
    cases = sw.labelled(_sweep_cases(args, scenario), args.fmus)
    fmus = _dask_run_fmus(args, scenario)
    from ..studies.sweep_plots import TooManyPanels, heat_map, paper_line
    table = args.out / "sweep" / f"{args.name}.csv"
    bar = Progress("sweep", len(cases))
    t0 = time.perf_counter()
    with _table_checked():
        stats = sw.sweep(args.scenario, cases, table, {k: fmus[k] for k in ("plant", "controller")},
                         scheduler=args.scheduler, workers=args.workers, step=args.step, duration=args.duration,
                         base=base, coupling=args.coupling, progress=lambda k, n: bar(stats_done(k, n, len(cases))),
                         fmus_kind=args.fmus)
    wall = time.perf_counter() - t0
    counts = _table_counts(table, cases)
    rows = counts["rows"]
    plots = []
    if args.paper_line:
        plots = paper_line(rows, table.with_name(f"{args.name}_paper_line"))
    elif rows and {"controller.m", "controller.k"} <= set(rows[0]):
        try:
            plots = heat_map(rows, table.with_name(f"{args.name}_heat_map"))
        except TooManyPanels as e:
            print(f"sweep: no heat map: {e}", file=sys.stderr)
    parquet = sw.write_parquet(table)
    rate = f"; {60 * stats['ran'] / wall:.1f} cases per minute" if stats["ran"] else ""
    print(f"wrote {table}" + (f" and {parquet}" if parquet else "") + "".join(f", {p}" for p in plots[:1])
          + f": {len(cases)} cases, {stats['ran']} run now, {stats['skipped']} already in the table; "
          f"{len(counts['failed'])} failed, {len(counts['tripped'])} with a monitor trip, "
          f"{len(counts['unstable'])} unstable otherwise (the table's stable and instability columns){rate}")
    return _report_cases(counts)


@contextlib.contextmanager
def _table_checked():
    """A table written with other columns, or a scheduler that does not answer, is refused in
    one line, as bad input."""
    from ..studies.sweep import SchedulerUnreachable, TableMismatch
    try:
        yield
    except TableMismatch as e:
        raise UsageError(f"--name: {e}") from None
    except SchedulerUnreachable as e:
        raise UsageError(f"--scheduler {e}") from None


def stats_done(k: int, n: int, total: int) -> int:
    """Progress of the pending cases counted against all cases (resumed ones are done)."""
    return total - n + k


def _report_cases(counts: dict) -> int:
    for r in counts["failed"][:10]:
        print(f"  case {_case_text(r)}: failed: {r['error'][:200]}", file=sys.stderr)
    for r in counts["tripped"][:10]:
        print(f"  case {_case_text(r)}: safe state at {r['trip_time_s']:.3f} s "
              f"({fault_name(r['fault_code'])})", file=sys.stderr)
    for r in counts.get("unstable", [])[:10]:
        print(f"  case {_case_text(r)}: unstable: {r['instability']}", file=sys.stderr)
    # an unstable case is what a sweep measures, not a failure of the command
    return EXIT_FAILED if counts["failed"] else EXIT_TRIPPED if counts["tripped"] else EXIT_OK


def _case_text(row: dict) -> str:
    keys = [k for k in row if "." in k and not k.startswith("envelope.") and k != "case_id"]
    return ", ".join(f"{k} = {row[k]:g}" if isinstance(row[k], float) else f"{k} = {row[k]}" for k in keys)


def cmd_envelope(args) -> int:
    from ..paper.scenarios import CONTACT, PAPER_SETS
    from ..studies import envelope as env
    masses = number_list("--masses", args.masses, positive=True)
    stiffs = number_list("--stiffnesses", args.stiffnesses, positive=True)
    check_positive("--zeta", args.zeta)
    check_timing(args.step, args.duration)
    base = parse_settings("--set", args.settings, CONTACT)
    if any(k in base for k in ("controller.m", "controller.b", "controller.k")) or \
            any(k.startswith("reference.") or k in ("plant.wall_on", "plant.wall_position") for k in base):
        raise UsageError("--set: the envelope sets controller.m, .b, .k (--masses, --stiffnesses, --zeta), the "
                         "reference and the wall (--centres, --walls) itself")
    for key in ("controller.m", "controller.k"):
        for v in masses if key.endswith("m") else stiffs:
            parse_value("--masses" if key.endswith("m") else "--stiffnesses", key, repr(v), f"{v:g}")
    stroke = CONTACT.with_settings(*split_settings(base)).merged("plant")["stroke"]
    centres = number_list("--centres", args.centres)
    walls = number_list("--walls", args.walls)
    for option, values, lo, hi, why in (
            ("--centres", centres, env.END_MARGIN, stroke - env.END_MARGIN, "the sine stays off the end stops"),
            ("--walls", walls, env.APPROACH, stroke - env.DEPTH,
             f"the ramp starts {env.APPROACH * 1e3:g} mm before the wall and ends within the stroke")):
        for v in values:
            if not lo < v <= hi:
                raise UsageError(f"{option} {v:g}: positions lie in ({lo:g}, {hi:g}] m ({why})")
    couplings = [c.strip() for c in args.couplings.split(",") if c.strip()]
    bad = [c for c in couplings if c not in env.COUPLINGS]
    if bad or not couplings:
        raise UsageError(f"--couplings {args.couplings!r}: a list of {', '.join(env.COUPLINGS)}")
    axes = _envelope_axes(args, base)
    fmus = _dask_run_fmus(args)
    table = args.out / "envelope" / f"{args.name}.csv"
    from ..studies.sweep import labelled
    cases = labelled(env.cases(masses, stiffs, args.zeta, centres, walls, couplings, stroke, *axes), args.fmus)
    bar = Progress("envelope", len(cases))
    t0 = time.perf_counter()
    with _table_checked():
        stats = env.run_envelope({k: fmus[k] for k in ("plant", "controller")}, table, masses=masses,
                                 stiffnesses=stiffs, zeta=args.zeta, centres=centres, walls=walls,
                                 couplings=couplings, duration=args.duration, step=args.step, base=base,
                                 workers=args.workers, scheduler=args.scheduler,
                                 progress=lambda k, n: bar(stats_done(k, n, len(cases))),
                                 wall_stiffnesses=axes[0], frictions=axes[1], noises=axes[2],
                                 fmus_kind=args.fmus)
    counts = _table_counts(table, cases)
    rows = counts["rows"]
    plots = env.plot(rows, table.with_suffix(""), args.zeta, PAPER_SETS) if rows else []
    head, summary = env.summary_rows(rows)
    print(f"wrote {table}" + "".join(f", {p}" for p in plots) + f": {len(cases)} cases "
          f"({stats['ran']} run now, {time.perf_counter() - t0:.0f} s), {len(counts['failed'])} failed")
    for line in _columns(head, summary):
        print("  " + line)
    head, by_axis = env.axis_rows(rows)
    if by_axis:
        for line in _columns(head, by_axis):
            print("  " + line)
    unstable = sum(r["stable"] != 1.0 for r in rows)
    print(f"  {unstable} of {len(rows)} cases unstable (reasons in the table's 'reason' column)")
    # unstable cases are the measurement, not a failure of the command; a case that did not run is
    return EXIT_FAILED if counts["failed"] else EXIT_OK


def _envelope_axes(args, base: dict) -> tuple:
    """(wall stiffnesses, frictions, noises) of the envelope's further axes; (None,) for an
    axis left to the base settings.  An axis and a --set of the same setting conflict."""
    from ..studies import envelope as env
    axes = []
    for option, text, keys in (("--wall-stiffnesses", args.wall_stiffnesses, ("plant.wall_stiffness",)),
                               ("--frictions", args.frictions,
                                tuple(f"{f}.{n}" for f, n in env.FRICTION_SETTINGS)),
                               ("--noise", args.noise, ("plant.noise_on", "plant.quantization_on"))):
        if text.strip() == "base":
            axes.append((None,))
            continue
        clash = [k for k in keys if k in base]
        if clash:
            raise UsageError(f"{option} sets {', '.join(clash)} itself: give '{option} base' to keep --set's value")
        if option == "--wall-stiffnesses":
            values = number_list(option, text, positive=True)
            for v in values:
                parse_value(option, "plant.wall_stiffness", repr(v), f"{v:g}")
        elif option == "--frictions":
            try:
                values = env.parse_frictions(text)
            except ValueError as e:
                raise UsageError(f"--frictions {text!r}: item {e}: a list of P or P/E, multiples >= 0 of the "
                                 "default Coulomb friction (plant) and its compensation (controller)") from None
        else:
            words = [w.strip() for w in text.split(",") if w.strip()]
            if not words or any(w not in ("off", "on") for w in words):
                raise UsageError(f"--noise {text!r}: a list of off, on (or base)")
            values = [w == "on" for w in dict.fromkeys(words)]
        axes.append(tuple(values))
    return tuple(axes)


def _columns(head: list, rows: list) -> list:
    """A table as text: the header, a rule and the rows, each column as wide as its widest cell."""
    cells = [[str(c) for c in r] for r in [head, *rows]]
    w = [max(len(r[i]) for r in cells) for i in range(len(head))]
    text = ["  ".join(c.ljust(w[i]) for i, c in enumerate(r)).rstrip() for r in cells]
    return [text[0], "  ".join("-" * x for x in w), *text[1:]]
