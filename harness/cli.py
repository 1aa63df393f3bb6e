"""Command line: ``python -m harness COMMAND [options]`` (``python -m harness COMMAND --help``).

Every command has its own options; an option a command does not use is an error.  Input is
checked before anything is built or simulated: a mistake gets one line naming the option,
the value and what is allowed, and exit code 2.  Exit codes: 0 done, 1 a run failed,
2 bad input, 3 the controller went to its safe state (a monitor trip) where no trip was
expected, 4 an optional dependency is missing, 5 a run completed but is unstable (its
verdict, ``harness.paper.verdict``: a sustained oscillation, the force saturated at the
end, or a steady force off k dx; ``sweep`` and ``envelope`` report unstable cases in their
tables and still exit 0).

This module is the entry: the parser and ``main``.  The commands are in ``harness/commands/``,
one module a job; what they share in ``cli_*.py`` (docs/layout.md).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .cli_exit import (EXIT_FAILED, EXIT_MISSING, EXIT_OK, EXIT_SIGNAL, EXIT_TRIPPED, EXIT_UNSTABLE, EXIT_USAGE,
                       MissingExtra)
from .cli_input import FMU_KINDS, UsageError
from .commands.bench import cmd_bench
from .commands.build import cmd_build
from .commands.experiments import cmd_all, cmd_faults, cmd_run
from .commands.interop import cmd_fuzz, cmd_ssp
from .commands.params import cmd_params
from .commands.studies import cmd_envelope, cmd_sweep
from .paper.scenarios import SCENARIOS
from .studies.envelope import DURATION as ENVELOPE_DURATION

__all__ = ["EXIT_FAILED", "EXIT_MISSING", "EXIT_OK", "EXIT_SIGNAL", "EXIT_TRIPPED", "EXIT_UNSTABLE", "EXIT_USAGE",
           "MissingExtra", "build_parser", "main"]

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


def _build_options(parser) -> None:
    """The FMUs group of a command that runs only the project's FMUs (no replacement FMU)."""
    g = parser.add_argument_group("FMUs")
    g.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus", help="where the FMUs are built")
    g.add_argument("--rebuild", action="store_true", help="build the FMUs even if the sources are unchanged")
    _fmus_option(g)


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
    e.add_argument("--duration", type=float, default=ENVELOPE_DURATION, help="simulated time of each case (s)")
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
    _build_options(b)
    b.set_defaults(func=cmd_bench)

    x = add("ssp", "write <out>/loop.ssp (the three FMUs, the wiring, one SSD per experiment) and <out>/cross-check/",
            ("out",))
    _build_options(x)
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
    _build_options(fz)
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
