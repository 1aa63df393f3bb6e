"""Command line: ``python -m harness COMMAND [options]`` (``python -m harness COMMAND --help``).

Every command has its own options; an option a command does not use is an error.  Input is
checked before anything is built or simulated: a mistake gets one line naming the option,
the value and what is allowed, and exit code 2.  Exit codes: 0 done, 1 a run failed,
2 bad input, 3 the controller went to its safe state (a monitor trip) where no trip was
expected, 4 an optional dependency is missing, 5 a run completed but is unstable (its
verdict, ``harness.paper.verdict``: a sustained oscillation, the force saturated at the
end, or a steady force off k dx; ``sweep`` and ``envelope`` report unstable cases in their
tables and still exit 0).
"""
from __future__ import annotations

import argparse
import contextlib
import sys
import time
from dataclasses import replace
from pathlib import Path

from . import STARTED
from .cli_input import (FMU_KINDS, UsageError, declarations_of, number_list, check_fmu_file, check_name,
                        check_output, check_positive, check_scenario, check_timing, check_wall, parse_settings,
                        parse_value)
from .cli_output import Progress, fault_name, run_progress, log_printer, print_summary, retries_text
from .paper.scenarios import SCENARIOS, split_settings

EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_TRIPPED, EXIT_MISSING, EXIT_UNSTABLE = 0, 1, 2, 3, 4, 5
EXIT_SIGNAL = 128
"""Stopped by a signal: 128 + its number (130 Ctrl-C, 143 SIGTERM), as shells report it."""
SHORTHANDS = {"m": "controller.m", "b": "controller.b", "k": "controller.k",
              "wall_position": "plant.wall_position", "wall_stiffness": "plant.wall_stiffness"}
"""``run``'s short options and the setting each stands for."""

EPILOG = """\
examples:
  python -m harness run contact                  the contact experiment (m = 1 kg, b = 400 N s/m,
                                                 k = 1600 N/m); writes results/contact.*
  python -m harness contact                      the same (a scenario name alone means run SCENARIO)
  python -m harness run contact --set controller.psum=5e5 --set plant.p_supply=7e5
  python -m harness run freespace --m 2 --b 800 --k 3200 --coupling jacobi
  python -m harness params controller            every controller parameter: unit, range, default
  python -m harness all                          every experiment: results/report.md and .html
  python -m harness sweep --grid controller.m=0.5,1,2 --grid controller.k=800,1600,3200
  python -m harness envelope                     which impedances render stably (both masters)
  python -m harness faults                       the contact experiment with one fault each
  python -m harness bench --reps 3               speed figures; results/bench.json
  python -m harness ssp                          results/loop.ssp for SSP masters, results/cross-check/
  python -m harness fuzz --fmus c                random FMI call sequences on the C FMUs
  python -m harness run contact --fmus c         the same with the standalone C FMUs (no Python inside)
  python -m harness build                        (re)build the FMUs: Python ones into build/fmus, C ones
                                                 into build/fmus/c

Units are SI (m, s, N, Pa).  Positive x extends the rod toward the wall.
"""


# --- parsing ------------------------------------------------------------------------------
class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Help with each option's default where it has one worth showing."""

    def _get_help_string(self, action):
        text = action.help or ""
        d = action.default
        if "default" in text or d in (None, False, [], argparse.SUPPRESS) or not action.option_strings:
            return text
        return f"{text} (default: {d})"


def _version() -> str:
    try:
        from importlib.metadata import version
        return version("pneumatic-impedance-fmu")
    except Exception:  # noqa: BLE001 - not installed: the package's own
        from fmu_src.pneumatic_impedance import __version__
        return __version__


def _parents() -> dict:
    fmu = argparse.ArgumentParser(add_help=False)
    g = fmu.add_argument_group("FMUs")
    g.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus",
                   help="where the project's FMUs are built and reused while their sources are unchanged")
    g.add_argument("--rebuild", action="store_true", help="build the FMUs even if the sources are unchanged")
    _fmus_option(g)
    g.add_argument("--plant", type=Path, metavar="FMU", help="run this plant FMU instead of the project's")
    g.add_argument("--controller", type=Path, metavar="FMU", help="run this controller FMU instead of the project's")
    sim = argparse.ArgumentParser(add_help=False)
    g = sim.add_argument_group("simulation")
    g.add_argument("--set", action="append", default=[], metavar="FMU.NAME=VALUE", dest="settings",
                   help="any declared parameter, e.g. plant.p_supply=7e5 or controller.psum=5e5 or "
                        "reference.speed=0.05 (repeatable; `params` lists them)")
    g.add_argument("--step", type=float, default=1e-3,
                   help="communication step (s); the controller samples on its own grid")
    g.add_argument("--coupling", choices=("gauss-seidel", "jacobi"), default="gauss-seidel",
                   help="master kind: outputs in data-flow order, or all outputs of the last point (as Ecos)")
    out = argparse.ArgumentParser(add_help=False)
    out.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    dur = argparse.ArgumentParser(add_help=False)
    dur.add_argument("--duration", type=float, help="simulated time (s); default: the scenario's")
    dask = argparse.ArgumentParser(add_help=False)
    g = dask.add_argument_group("dask")
    g.add_argument("--workers", type=int, help="LocalCluster workers (default: the machine's cores)")
    g.add_argument("--scheduler", help="address of an existing dask scheduler, e.g. tcp://host:8786")
    return {"fmu": fmu, "sim": sim, "out": out, "dur": dur, "dask": dask}


FMU_SETS = ("python", "c")
"""``--fmus``: which of the project's FMUs run."""


def _fmus_option(group) -> None:
    group.add_argument("--fmus", choices=FMU_SETS, default="python",
                       help="which of the project's FMUs run: python, the Python-backed FMUs in FMU_DIR (the "
                            "reference: the C ones mirror them), or c, the standalone C FMUs (no Python "
                            "inside) in FMU_DIR/c; both give the same results bit for bit "
                            "(default: python)")


def build_parser() -> argparse.ArgumentParser:
    p = _parents()
    parser = argparse.ArgumentParser(
        prog="python -m harness", formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
        description="Co-simulate Zhu & Barth's pneumatic impedance controller (FMU) with the pneumatic "
                    "cylinder plant (FMU) on an fmpy master: the paper's experiments, sweeps, the "
                    "stability envelope, faults, benchmarks.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    def add(name, help_, parents=(), **kw):
        return sub.add_parser(name, help=help_, description=help_, parents=[p[x] for x in parents],
                              formatter_class=_Formatter, **kw)

    r = add("run", "run one experiment: write <out>/SCENARIO.csv, .json and its figure",
            ("sim", "dur", "out", "fmu"))
    r.add_argument("scenario", choices=list(SCENARIOS), help="the experiment")
    g = r.add_argument_group("short forms of --set")
    g.add_argument("--m", type=float, help="target inertia m (kg) = --set controller.m=")
    g.add_argument("--b", type=float, help="target damping b (N s/m) = --set controller.b=")
    g.add_argument("--k", type=float, help="target stiffness k (N/m) = --set controller.k=")
    g.add_argument("--wall-position", type=float, help="wall position (m) = --set plant.wall_position=")
    g.add_argument("--wall-stiffness", type=float, help="wall stiffness (N/m) = --set plant.wall_stiffness=")
    r.add_argument("--no-figures", action="store_true", help="write the data only, no figure (nor matplotlib)")
    r.add_argument("--retry-discard", type=int, default=0, metavar="N",
                   help="on fmi2Discard restore all FMUs and redo the step in up to 2**N sub-steps")
    r.set_defaults(func=cmd_run)

    a = add("all", "every experiment of the paper, comparisons and sensitivity: <out>/report.md and .html",
            ("out", "fmu"))
    a.add_argument("--step", type=float, default=1e-3, help="communication step (s)")
    a.add_argument("--no-sensitivity", action="store_true", help="leave out the sensitivity runs")
    a.add_argument("--no-figures", action="store_true", help="data and report only, no figures (nor matplotlib)")
    a.add_argument("--envelope-table", type=Path, metavar="CSV",
                   help="envelope table to include in the report (default: <out>/envelope/envelope.csv if present)")
    a.set_defaults(func=cmd_all)

    s = add("sweep", "a scenario over a grid or random cases on dask: <out>/sweep/NAME.csv and a plot",
            ("sim", "dur", "out", "fmu", "dask"))
    s.add_argument("--scenario", default="contact", choices=list(SCENARIOS), help="scenario to sweep")
    s.add_argument("--grid", action="append", default=[], metavar="FMU.NAME=V1,V2,..",
                   help="grid values of one parameter, e.g. controller.m=0.5,1,2 (repeatable)")
    s.add_argument("--random", action="append", default=[], metavar="FMU.NAME=LOW:HIGH",
                   help="uniform random range of one parameter (repeatable), with --samples and --seed")
    s.add_argument("--samples", type=int, default=20, help="random cases")
    s.add_argument("--seed", type=int, default=1, help="random seed")
    s.add_argument("--paper-line", action="store_true",
                   help="m from 0.25 to 2.5 kg with b = 400 m, k = 1600 m (zeta 5, wn 40), as in Figs. 6-8")
    s.add_argument("--name", default="sweep", help="table name: <out>/sweep/<name>.csv")
    s.set_defaults(func=cmd_sweep)

    e = add("envelope", "which target impedances render stably: m x k at a fixed damping ratio, "
            "free motion and contact at several positions, both master kinds, on dask",
            ("out", "fmu", "dask"))
    e.add_argument("--set", action="append", default=[], metavar="FMU.NAME=VALUE", dest="settings",
                   help="a parameter every case starts from (repeatable)")
    e.add_argument("--masses", default="0.25,1,4", metavar="M1,M2,..", help="target inertias m (kg)")
    e.add_argument("--stiffnesses", default="400,1600,6400", metavar="K1,K2,..", help="target stiffnesses k (N/m)")
    e.add_argument("--zeta", type=float, default=5.0, help="damping ratio: b = 2 zeta sqrt(k m)")
    e.add_argument("--centres", default="0.03,0.12", metavar="X1,X2,..",
                   help="free motion: positions (m) the piston moves to and holds")
    e.add_argument("--walls", default="0.03,0.12", metavar="X1,X2,..", help="contact: wall positions (m)")
    e.add_argument("--wall-stiffnesses", default="1e3,1e5,1e7", metavar="K1,K2,..",
                   help="contact: wall stiffnesses (N/m); 'base' leaves the plant's (or --set's)")
    e.add_argument("--frictions", default="0,0/1,1,2", metavar="P[/E],..",
                   help="plant Coulomb friction P and the controller's compensation E as multiples of their "
                        "defaults (E = P where not given); 'base' leaves them")
    e.add_argument("--noise", default="off,on", metavar="off,on",
                   help="sensor noise and quantisation of the plant (its defaults); 'base' leaves them")
    e.add_argument("--couplings", default="gauss-seidel,jacobi", metavar="KIND,..", help="master kinds")
    e.add_argument("--duration", type=float, default=2.5, help="simulated time of each case (s)")
    e.add_argument("--step", type=float, default=1e-3, help="communication step (s)")
    e.add_argument("--name", default="envelope", help="table name: <out>/envelope/<name>.csv")
    e.set_defaults(func=cmd_envelope)

    f = add("faults", "the contact experiment with one physical fault each: <out>/faults.md",
            ("out", "fmu"))
    f.add_argument("--duration", type=float, default=4.0, help="simulated time of each run (s)")
    f.add_argument("--step", type=float, default=1e-3, help="communication step (s)")
    f.set_defaults(func=cmd_faults)

    b = add("bench", "speed, overhead, memory and accuracy figures: a table, and <out>/bench.json", ("out",))
    b.add_argument("--reps", type=int, default=5, help="repetitions")
    b.add_argument("--profile", action="store_true", help="also print where one run's time goes (cProfile)")
    g = b.add_argument_group("FMUs")
    g.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus", help="where the FMUs are built")
    g.add_argument("--rebuild", action="store_true", help="build the FMUs even if the sources are unchanged")
    _fmus_option(g)
    b.set_defaults(func=cmd_bench)

    x = add("ssp", "write <out>/loop.ssp (the three FMUs, the wiring, one SSD per experiment) and <out>/cross-check/",
            ("out",))
    g = x.add_argument_group("FMUs")
    g.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus", help="where the FMUs are built")
    g.add_argument("--rebuild", action="store_true", help="build the FMUs even if the sources are unchanged")
    _fmus_option(g)
    x.set_defaults(func=cmd_ssp)

    fz = add("fuzz", "random FMI call sequences on the project's FMUs' binaries, all three roles, checked "
             "against what the FMUs promise (harness/interop/fuzz.py): crashes, hangs, contradictions")
    fz.add_argument("--seed", type=int, default=1, help="random seed")
    fz.add_argument("--sequences", type=int, default=200, help="call sequences")
    fz.add_argument("--batch", type=int, default=50, help="sequences per child process")
    fz.add_argument("--length", type=int, default=120, help="calls per sequence (about)")
    fz.add_argument("--timeout", type=float, default=300.0, help="seconds a batch may take")
    fz.add_argument("--no-foreign-states", action="store_true",
                    help="leave out states of other instances and of other FMUs")
    g = fz.add_argument_group("FMUs")
    g.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus", help="where the FMUs are built")
    g.add_argument("--rebuild", action="store_true", help="build the FMUs even if the sources are unchanged")
    _fmus_option(g)
    fz.set_defaults(func=cmd_fuzz)

    bd = add("build", "build both kinds of the project's FMUs, the Python-backed ones into FMU_DIR and the "
             "standalone C ones into FMU_DIR/c (always; other commands reuse them while the sources are "
             "unchanged); without a C compiler the C ones are skipped")
    bd.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus", help="where the FMUs are built")
    bd.add_argument("--runtime", choices=("auto", "native", "pythonfmu"), default="auto",
                    help="the Python FMUs' FMI binary: the project's (native), pythonfmu's, or native where a C "
                         "compiler is found")
    bd.set_defaults(func=cmd_build)

    pa = add("params", "list the parameters --set takes: name, unit, range, default, description")
    pa.add_argument("fmu", nargs="?", choices=FMU_KINDS, help="only this FMU's (default: all three)")
    pa.set_defaults(func=cmd_params)
    return parser


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in SCENARIOS:       # `python -m harness contact` = `run contact`
        argv = ["run"] + argv
    parser = build_parser()
    misspelt = _misspelt(parser, argv)
    if misspelt:
        print(misspelt, file=sys.stderr)
        return EXIT_USAGE
    args, unknown = parser.parse_known_args(argv)
    if unknown:
        print(f"python -m harness {args.command}: error: {' '.join(unknown)}: not an option of "
              f"{args.command} (python -m harness {args.command} --help lists its options)", file=sys.stderr)
        return EXIT_USAGE
    try:
        return args.func(args)
    except BrokenPipeError:                 # the reader went away (| head): not an error of ours
        sys.stdout = None
        return EXIT_OK
    except KeyboardInterrupt as e:          # Ctrl-C, or SIGTERM (results.Terminated)
        name = "SIGTERM" if type(e).__name__ == "Terminated" else "SIGINT"
        w = getattr(e, "written", None)
        if getattr(e, "sweep", None) is not None:
            print(f"python -m harness {args.command}: stopped by {name}, the {args.command} was interrupted "
                  f"(not an FMU's fault); {sweep_stopped_text(e.sweep, args.command)}", file=sys.stderr)
            return EXIT_SIGNAL + (15 if name == "SIGTERM" else 2)
        if w and w["rows"]:
            what = (f"wrote {w['csv']} ({w['rows']} rows, up to t = {w['until']:.6g} s) and {w['json']}, "
                    "which says \"complete\": false")
        elif w:
            what = f"wrote {w['json']}, which says \"complete\": false (no rows of data yet)"
        else:
            what = "what was written so far says \"complete\": false in its JSON"
        print(f"python -m harness {args.command}: stopped by {name}, the run was interrupted (not an FMU's "
              f"fault); {what}", file=sys.stderr)
        return EXIT_SIGNAL + (15 if name == "SIGTERM" else 2)
    except UsageError as e:
        print(f"python -m harness {args.command}: error: {e}", file=sys.stderr)
        return EXIT_USAGE
    except MissingExtra as e:
        print(f"python -m harness {args.command}: {e}", file=sys.stderr)
        return EXIT_MISSING


def sweep_stopped_text(s: dict, command: str) -> str:
    """What an interrupted sweep or envelope left: the rows of the cases that had finished
    (the table is appended to as each case finishes, and a rerun skips the cases in it)."""
    table, done = s["table"], s["skipped"] + s["ran"]
    drawn = "no plot or Parquet copy was made" if command == "sweep" else "no figure was drawn"
    if not Path(table).is_file():
        return f"no case had finished and nothing was written ({table} not made)"
    if not done:
        return (f"no case had finished: {table} has its header and no rows; {drawn}; the same command "
                f"runs the {s['cases']} cases")
    before = f", {s['skipped']} from before" if s["skipped"] else ""
    return (f"{table} keeps the rows of the {done} of {s['cases']} cases that finished ({s['ran']} now{before}); "
            f"{drawn}; the same command runs the {s['remaining']} others and skips those in the table")


def _misspelt(parser, argv) -> str:
    """One line for a command (or run's scenario) that is not one, with the nearest names;
    "" if the words are right (argparse then reports anything else)."""
    import difflib
    commands = list(next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices)
    words = [w for w in argv[:2]]
    if not words or words[0].startswith("-"):
        return ""
    if words[0] not in commands:
        close = difflib.get_close_matches(words[0], commands + list(SCENARIOS), 3, 0.6)
        hint = f"; did you mean {' or '.join(close)}?" if close else \
            f"; the commands are {', '.join(commands)} (python -m harness --help)"
        return f"python -m harness: error: {words[0]!r} is not a command{hint}"
    if words[0] == "run" and len(words) > 1 and not words[1].startswith("-") and words[1] not in SCENARIOS:
        close = difflib.get_close_matches(words[1], list(SCENARIOS), 3, 0.6)
        hint = f"did you mean {' or '.join(close)}?" if close else f"the scenarios are {', '.join(SCENARIOS)}"
        return f"python -m harness run: error: {words[1]!r} is not a scenario; {hint}"
    return ""


def _setting_text(key: str, value) -> str:
    """``FMU.NAME = value`` as the declarations show it: an enumeration by its label."""
    fmu, _, name = key.partition(".")
    var = declarations_of(fmu).by_name.get(name)
    if var is not None and var.labels and not isinstance(value, bool):
        return f"{key} = {var.label(int(value))}"
    return f"{key} = {value:g}" if isinstance(value, float) else f"{key} = {value}"


def scenario_from(args, name: str):
    """The scenario of ``name`` with every setting of the command line merged in, checked."""
    scenario = SCENARIOS[name]
    settings = parse_settings("--set", getattr(args, "settings", []), scenario)
    for short, key in SHORTHANDS.items():
        value = getattr(args, short, None)
        if value is not None:
            settings[key] = parse_value(f"--{short.replace('_', '-')}", key, repr(value), f"{value:g}")
    plant, controller, reference = split_settings(settings)
    scenario = scenario.with_settings(plant, controller, reference)
    _unused_shorthands(args, scenario)
    if getattr(args, "duration", None) is not None:
        scenario = replace(scenario, duration=args.duration)
    check_wall(scenario)
    check_models(scenario)
    return scenario, settings


def check_models(scenario) -> None:
    """Settings each in range but inconsistent together (x0 beyond the stroke, a rod as wide as
    the bore, a supply not above atmosphere): refused now, as the models would refuse them in
    the FMUs once the run had started."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    for option, build, params in (("--set plant.*", PlantSimulator, scenario.plant_parameters()),
                                  ("--set controller.*", ImpedanceController, scenario.controller_parameters())):
        try:
            build(params)
        except ValueError as e:              # RangeError included
            raise UsageError(f"{option}: {e}") from None


def _unused_shorthands(args, scenario) -> None:
    """A short option the scenario would not use is an error, not silently ignored."""
    from fmu_src.pneumatic_impedance.controller.variables import MODES
    mode = MODES[int(scenario.merged("controller")["mode"]) - 1]
    for short in ("m", "b", "k"):
        if getattr(args, short, None) is not None and mode == "pressure":
            raise UsageError(f"--{short}: the {scenario.name} scenario runs the controller in pressure mode, "
                             "which has no target impedance")
    for short in ("wall_position", "wall_stiffness"):
        if getattr(args, short, None) is not None and scenario.wall_position() is None:
            raise UsageError(f"--{short.replace('_', '-')}: the {scenario.name} scenario has no wall "
                             "(add --set plant.wall_on=true for one)")


def _fmu_checks(args, need_fmu_dir: bool = True, scenarios=None) -> None:
    """The user's FMUs (--plant, --controller) are FMUs, load on this platform and offer
    what the loop needs of their role (``paper.interface``) for ``scenarios`` (default:
    every experiment of the paper)."""
    from .paper.interface import InterfaceError, check_fmu
    for option in ("plant", "controller"):
        path = getattr(args, option, None)
        if path is not None:
            check_fmu_file(f"--{option}", path)
            try:
                check_fmu(option, path, scenarios)
            except InterfaceError as e:
                raise UsageError(f"--{option} {path}: {e}") from None
    user_all = getattr(args, "plant", None) is not None and getattr(args, "controller", None) is not None
    if need_fmu_dir and not user_all:         # with both FMUs the user's, nothing is built
        check_output("--fmu-dir", args.fmu_dir)


def fmus_for(args, roles=("plant", "controller")) -> dict:
    """The FMUs to run: the user's (--plant, --controller) where given, else the project's of
    the kind --fmus names (the Python FMUs in --fmu-dir, the standalone C ones in
    --fmu-dir/c), reused while their sources are unchanged."""
    import build_fmu
    user = {r: getattr(args, r, None) for r in roles if getattr(args, r, None) is not None}
    if len(user) == len(roles):
        return {r: Path(p) for r, p in user.items()}
    kind = getattr(args, "fmus", "python")
    folder = args.fmu_dir / "c" if kind == "c" else args.fmu_dir
    try:
        built, fresh = build_fmu.current_kind(args.fmu_dir, kind, rebuild=getattr(args, "rebuild", False))
    except build_fmu.ForeignFileError as e:
        raise UsageError(f"--fmu-dir: {e}") from None
    except build_fmu.NoCompiler as e:
        raise MissingExtra(f"--fmus c: the standalone C FMUs are built here and need a C compiler: {e} "
                           "(--fmus python runs the Python FMUs)") from None
    what = "standalone C FMUs" if kind == "c" else "Python FMUs"
    print(f"{'built' if fresh else 'reusing'} the {what} in {folder}"
          + ("" if fresh else " (sources unchanged; --rebuild to build anyway)"), file=sys.stderr)
    return {**{r: built[r] for r in built}, **{r: Path(p) for r, p in user.items()}}


def _kinds_text(fmus: dict) -> str:
    """Which kind of FMU each of plant and controller is: "c", "python" or "plant c, controller other"."""
    from fmu_build.standalone import kind_of
    kinds = {r: kind_of(fmus[r]) for r in ("plant", "controller")}
    return kinds["plant"] if len(set(kinds.values())) == 1 else ", ".join(f"{r} {k}" for r, k in kinds.items())


# --- commands -----------------------------------------------------------------------------------
def cmd_run(args) -> int:
    scenario, settings = scenario_from(args, args.scenario)
    check_timing(args.step, scenario.duration)
    if args.retry_discard < 0:
        raise UsageError(f"--retry-discard {args.retry_discard}: must be >= 0")
    check_output("--out", args.out)
    warnings = check_scenario(scenario)
    _fmu_checks(args, scenarios=[scenario])
    fmus = fmus_for(args)
    from .paper import figures
    from .paper.experiment import run_scenario
    name = scenario.name
    for text in warnings:
        print(f"{name}: warning: {text}", file=sys.stderr)
    print(f"{name}: {scenario.description}")
    if settings:
        print("  settings: " + ", ".join(_setting_text(k, v) for k, v in settings.items()))
    print(f"  step {args.step:g} s, {args.coupling} master; FMUs ({_kinds_text(fmus)}): {fmus['plant']}, "
          f"{fmus['controller']}")
    figure = args.out / name
    figures.remove_figures(figure)          # never leave a previous run's figure beside this run's data
    log = log_printer()
    try:
        result, summary = run_scenario(scenario, fmus, args.out, step=args.step, progress=run_progress(name),
                                       retry_discard=args.retry_discard, coupling=args.coupling, log=log)
    finally:
        log.close()
    for line in retries_text(result.retries):
        print(line)
    wrote = [args.out / f"{name}.csv", args.out / f"{name}.json"]
    if len(result.time) > 1 and not args.no_figures:
        wrote += figures.scenario_figure(scenario, result, figure)
    print("  wrote " + ", ".join(str(w) for w in wrote) + f"; time: loop {result.loop_time:.2f} s, "
          f"whole command {time.perf_counter() - STARTED:.2f} s")
    print_summary(summary)
    if result.error:
        print(f"{name}: run failed at t = {summary['simulated_s']:.4g} s: {result.error}", file=sys.stderr)
        return EXIT_FAILED
    if summary.get("fault_code"):
        print(f"{name}: the controller went to its safe state at t = {summary['trip_time_s']:.4f} s "
              f"({fault_name(summary['fault_code'])})", file=sys.stderr)
        return EXIT_TRIPPED
    if not summary.get("stable", True):
        print(f"{name}: unstable: {summary['instability']}", file=sys.stderr)
        return EXIT_UNSTABLE
    return EXIT_OK


def cmd_all(args) -> int:
    check_positive("--step", args.step)
    for s in SCENARIOS.values():
        check_timing(args.step, s.duration)
    check_output("--out", args.out)
    _fmu_checks(args)
    table = args.envelope_table or args.out / "envelope" / "envelope.csv"
    if args.envelope_table is not None and not args.envelope_table.is_file():
        raise UsageError(f"--envelope-table {args.envelope_table}: no such file")
    fmus = fmus_for(args)
    from .paper.study import EXPECTED_UNSTABLE, run_study, study_plan
    from .studies.envelope import report_summary
    bar = Progress("all", len(study_plan(not args.no_sensitivity)))
    log = log_printer()
    try:
        runs = run_study(fmus, args.out, step=args.step, sensitivity=not args.no_sensitivity,
                         progress=lambda key, n, total: bar(n, key), envelope=report_summary(table), log=log,
                         draw=not args.no_figures)
    finally:
        log.close()
    failed = [k for k, r in runs.items() if r["result"].error]
    tripped = [k for k, r in runs.items() if r["summary"].get("fault_code") and not r["result"].error]
    unstable = [k for k, r in runs.items()
                if k not in failed and k not in tripped and not r["summary"].get("stable", True)]
    expected = [k for k in unstable if k in EXPECTED_UNSTABLE]
    unstable = [k for k in unstable if k not in EXPECTED_UNSTABLE]
    print(f"wrote {args.out / 'report.md'}, {args.out / 'report.html'}, "
          f"{'' if args.no_figures else 'figures/ and '}data/ "
          f"({len(runs)} runs, {len(failed)} failed, {len(tripped)} with a monitor trip, {len(unstable)} unstable"
          + (f", and {', '.join(expected)} unstable as expected" if expected else "") + ")"
          + ("" if Path(table).is_file() else "; no envelope table (python -m harness envelope)"))
    for k in failed:
        print(f"  {k}: failed: {runs[k]['result'].error}", file=sys.stderr)
    for k in tripped:
        s = runs[k]["summary"]
        print(f"  {k}: safe state at {s['trip_time_s']:.3f} s ({fault_name(s['fault_code'])})", file=sys.stderr)
    for k in unstable:
        print(f"  {k}: unstable: {runs[k]['summary']['instability']}", file=sys.stderr)
    return EXIT_FAILED if failed else EXIT_TRIPPED if tripped else EXIT_UNSTABLE if unstable else EXIT_OK


class MissingExtra(RuntimeError):
    """An optional dependency is missing: says which install line adds it."""


def _need_dask() -> None:
    try:
        import dask.distributed  # noqa: F401 - only whether it is installed
    except ImportError:
        raise MissingExtra("needs dask.distributed, which is not installed: "
                           "python -m pip install \".[sweep]\" "
                           "(or: python -m pip install \"dask[distributed]\")") from None


def _sweep_cases(args, scenario) -> list:
    from .studies import sweep as sw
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
    from .studies import sweep as sw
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
    _fmu_checks(args, scenarios=None if scenario is None else [scenario])
    return fmus_for(args)


def cmd_sweep(args) -> int:
    from .studies import sweep as sw
    scenario, base = scenario_from(args, args.scenario)
    check_timing(args.step, scenario.duration)
    cases = sw.labelled(_sweep_cases(args, scenario), args.fmus)
    fmus = _dask_run_fmus(args, scenario)
    from .studies.sweep_plots import TooManyPanels, heat_map, paper_line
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
    from .studies.sweep import SchedulerUnreachable, TableMismatch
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
    from .paper.scenarios import CONTACT, PAPER_SETS
    from .studies import envelope as env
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
    stroke = CONTACT.with_settings(*_split_base(base)).merged("plant")["stroke"]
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
    from .studies.sweep import labelled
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
    from .studies import envelope as env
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


def _split_base(base: dict):
    return split_settings(base)


def cmd_faults(args) -> int:
    check_timing(args.step, args.duration)
    check_output("--out", args.out)
    _fmu_checks(args)
    fmus = fmus_for(args)
    from .paper.faults import FAULTS, run_faults
    bar = Progress("faults", len(FAULTS))
    log = log_printer()
    try:
        rows = run_faults(fmus, args.out, duration=args.duration, step=args.step,
                          progress=lambda name, n, total: bar(n, name), log=log)
    finally:
        log.close()
    done = sum(r["completed"] for r in rows)
    print(f"wrote {args.out / 'faults.md'}: {done}/{len(rows)} fault runs completed "
          f"(monitor trips are expected here: {sum(bool(r['fault_code']) for r in rows)} runs tripped)")
    for r in rows:
        state = ("failed: " + r["error"][:120]) if not r["completed"] else \
            (f"safe state at {r['trip_time_s']:.3f} s ({fault_name(r['fault_code'])})" if r["fault_code"]
             else "no trip")
        print(f"  {r['fault']:26s} {state}")
    return EXIT_OK if done == len(rows) else EXIT_FAILED


def cmd_bench(args) -> int:
    from .bench.bench import main as bench
    check_positive("--reps", args.reps)
    check_output("--out", args.out)
    check_output("--fmu-dir", args.fmu_dir)
    fmus = fmus_for(args, roles=("plant", "controller", "reference"))
    figures = bench(args.reps, fmus, with_profile=args.profile, progress=Progress("bench", 1),
                    out=args.out / "bench.json")
    return EXIT_OK if figures else EXIT_FAILED


def cmd_ssp(args) -> int:
    from .interop.crosscheck import write_cross_check
    from .interop.ssp import write_ssp
    check_output("--out", args.out)
    check_output("--fmu-dir", args.fmu_dir)
    fmus = fmus_for(args, roles=("plant", "controller", "reference"))
    path = write_ssp(args.out / "loop.ssp", fmus)
    print(f"wrote {path} (SystemStructure.ssd: the Fig. 7 contact experiment; variants "
          "fig4_pressure.ssd, fig5_freespace.ssd, fig6_contact.ssd, fig8_contact.ssd)")
    for folder in write_cross_check(fmus, args.out / "cross-check").values():
        print(f"wrote {folder} (FMI cross-check files: _in.csv, _ref.csv, _ref.opt)")
    return EXIT_OK


def cmd_fuzz(args) -> int:
    from .interop.fuzz import fuzz
    for option in ("--sequences", "--batch", "--length", "--timeout"):
        check_positive(option, getattr(args, option[2:]))
    check_output("--fmu-dir", args.fmu_dir)
    fmus = fmus_for(args, roles=("plant", "controller", "reference"))
    figures = fuzz(fmus, args.seed, args.sequences, args.batch, args.length, args.timeout,
                   not args.no_foreign_states, echo=lambda s: print(s, flush=True))
    print(f"sequences {figures['sequences']}, calls {figures['calls']}, crashes {len(figures['crashes'])}, "
          f"hangs {len(figures['hangs'])}, contradictions {len(figures['contradictions'])}")
    for kind in ("crashes", "hangs", "contradictions"):
        for line in figures[kind][:20]:
            print(f"{'crash' if kind == 'crashes' else kind[:-1]}: {line}")
    return EXIT_FAILED if figures["crashes"] or figures["hangs"] or figures["contradictions"] else EXIT_OK


def cmd_build(args) -> int:
    import build_fmu
    check_output("--fmu-dir", args.fmu_dir)
    try:
        fmus, _ = build_fmu.current_fmus(args.fmu_dir, rebuild=True, runtime=args.runtime)
        for role, path in fmus.items():
            print(f"built Python {role} FMU: {path}")
        try:
            fmus, _ = build_fmu.current_kind(args.fmu_dir, "c", rebuild=True)
        except build_fmu.NoCompiler as e:
            print(f"skipped the standalone C FMUs ({e}): --fmus c needs them")
            return EXIT_OK
    except build_fmu.ForeignFileError as e:
        raise UsageError(f"--fmu-dir: {e}") from None
    for role, path in fmus.items():
        print(f"built standalone C {role} FMU: {path}")
    return EXIT_OK


def cmd_params(args) -> int:
    for fmu in ([args.fmu] if args.fmu else FMU_KINDS):
        decls = declarations_of(fmu)
        print(f"{fmu} parameters (--set {fmu}.NAME=VALUE):")
        rows = []
        for v in decls:
            if v.causality != "parameter":
                continue
            if v.labels:
                default, rng = v.label(v.start), " | ".join(v.labels)
            elif isinstance(v.start, bool):
                default, rng = str(v.start).lower(), "true | false"
            else:
                default, rng = f"{v.start:g}", v.range_text()
            rows.append((v.name, v.unit, rng, default, v.description))
        w = [max(len(r[i]) for r in rows) for i in range(4)]
        print(f"  {'name':{w[0]}}  {'unit':{w[1]}}  {'range':{w[2]}}  {'default':{w[3]}}  description")
        for r in rows:
            print(f"  {r[0]:{w[0]}}  {r[1]:{w[1]}}  {r[2]:{w[2]}}  {r[3]:{w[3]}}  {r[4]}")
        print()
    return EXIT_OK

