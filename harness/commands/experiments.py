"""The paper's experiments from the command line: ``run`` (one experiment), ``all`` (every
experiment and the report), ``faults`` (the contact experiment with one fault each)."""
from __future__ import annotations

import sys
import time
from pathlib import Path

from .. import STARTED
from ..cli_exit import EXIT_FAILED, EXIT_OK, EXIT_TRIPPED, EXIT_UNSTABLE
from ..cli_fmus import check_fmus, fmus_for, kinds_text
from ..cli_input import UsageError, check_output, check_positive, check_scenario, check_timing, declarations_of
from ..cli_output import Progress, fault_name, log_printer, print_summary, retries_text, run_progress
from ..cli_scenario import scenario_from
from ..paper.scenarios import SCENARIOS


def cmd_run(args) -> int:
    scenario, settings = scenario_from(args, args.scenario)
    check_timing(args.step, scenario.duration)
    if args.retry_discard < 0:
        raise UsageError(f"--retry-discard {args.retry_discard}: must be >= 0")
    check_output("--out", args.out)
    warnings = check_scenario(scenario)
    check_fmus(args, scenarios=[scenario])
    fmus = fmus_for(args)
    from ..paper import figures
    from ..paper.experiment import run_scenario
    name = scenario.name
    for text in warnings:
        print(f"{name}: warning: {text}", file=sys.stderr)
    print(f"{name}: {scenario.description}")
    if settings:
        print("  settings: " + ", ".join(_setting_text(k, v) for k, v in settings.items()))
    print(f"  step {args.step:g} s, {args.coupling} master; FMUs ({kinds_text(fmus)}): {fmus['plant']}, "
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
    check_fmus(args)
    table = args.envelope_table or args.out / "envelope" / "envelope.csv"
    if args.envelope_table is not None and not args.envelope_table.is_file():
        raise UsageError(f"--envelope-table {args.envelope_table}: no such file")
    fmus = fmus_for(args)
    from ..paper.study import EXPECTED_UNSTABLE, run_study, study_plan
    from ..studies.envelope import report_summary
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


def cmd_faults(args) -> int:
    check_timing(args.step, args.duration)
    check_output("--out", args.out)
    check_fmus(args)
    fmus = fmus_for(args)
    from ..paper.faults import FAULTS, run_faults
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


def _setting_text(key: str, value) -> str:
    """``FMU.NAME = value`` as the declarations show it: an enumeration by its label."""
    fmu, _, name = key.partition(".")
    var = declarations_of(fmu).by_name.get(name)
    if var is not None and var.labels and not isinstance(value, bool):
        return f"{key} = {var.label(int(value))}"
    return f"{key} = {value:g}" if isinstance(value, float) else f"{key} = {value}"
