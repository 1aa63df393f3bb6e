"""Design studies: grid or seeded random sweeps of a scenario, each case an independent
co-simulation of the FMUs, run on dask.distributed (a LocalCluster by default, or an
existing cluster with ``--scheduler tcp://HOST:PORT``).

How the FMUs reach the workers: the client reads the FMU files once, scatters their
bytes to the workers, and each worker writes them to its own temporary folder on first
use.  Workers need only a Python with this project installed (``pip install .``); no
shared file system.  Rows are appended to the table as cases finish; a rerun with the
same output file skips the cases already in it, so an interrupted sweep resumes.
"""
from __future__ import annotations

import csv
import hashlib
import itertools
import json
import logging
import math
import os
import random
import signal
import tempfile
import traceback
from pathlib import Path

METRICS = ("stable", "peak_contact_force_N", "steady_contact_force_N", "steady_actuator_force_N", "k_times_dx_N",
           "target_contact_force_N", "steady_force_error_N", "steady_position_error_m", "tracking_rms_m",
           "contact_time_s", "settling_time_s",
           "max_chamber_pressure_Pa", "valve_hf_rms_V", "valve_at_limit_fraction", "oscillation_frequency_Hz",
           "fault_code", "trip_time_s", "wall_time_s", "instability", "error")
"""Columns of a sweep row after the case's settings (from ``harness.paper.metrics.summarise``;
``stable`` as 1.0 / 0.0, ``instability`` the verdict's reason, empty for a stable case)."""


LABELS = ("master.", "envelope.")
"""Case keys that are no FMU setting: ``master.coupling`` (the master kind),
``master.scenario`` (the case's scenario instead of the sweep's), ``master.fmus`` (which of
the project's FMUs the case runs, where not the Python ones), ``envelope.*`` (labels)."""


def labelled(cases: list, fmus_kind: str = "python") -> list:
    """The cases with the kind of the project's FMUs they run (``--fmus``) in ``master.fmus``,
    for any kind but the Python FMUs (whose cases, ids and tables stay as they were): a case of
    the C FMUs is a case of its own, in a table of its own columns, and never taken for one of
    the Python FMUs when a sweep resumes."""
    if fmus_kind == "python":
        return list(cases)
    return [{**c, "master.fmus": fmus_kind} for c in cases]


def grid(spec: dict) -> list:
    """Cartesian product of ``{"controller.m": [..], "plant.moving_mass": [..]}``."""
    names = list(spec)
    return [dict(zip(names, values)) for values in itertools.product(*(spec[n] for n in names))]


def random_cases(spec: dict, n: int, seed: int) -> list:
    """``n`` cases drawn uniformly from ``{"name": (low, high)}`` with a fixed seed."""
    rng = random.Random(seed)
    return [{name: rng.uniform(lo, hi) for name, (lo, hi) in spec.items()} for _ in range(n)]


def case_id(case: dict) -> str:
    return hashlib.sha1(json.dumps(case, sort_keys=True).encode()).hexdigest()[:12]


_WORKER_FMUS: dict = {}


def _fmus_on_worker(fmu_bytes: dict) -> dict:
    """The FMU files on this worker, written once per worker process from the scattered bytes."""
    key = tuple(sorted((k, hashlib.sha1(v).hexdigest()) for k, v in fmu_bytes.items()))
    if key not in _WORKER_FMUS:
        folder = Path(tempfile.mkdtemp(prefix="sweep_fmus_"))
        paths = {}
        for role, data in fmu_bytes.items():
            paths[role] = folder / f"{role}.fmu"
            paths[role].write_bytes(data)
        _WORKER_FMUS[key] = paths
    return _WORKER_FMUS[key]


def run_case(case: dict, scenario_name: str, fmu_bytes: dict, step: float, duration,
             base: dict | None = None, coupling: str = "gauss-seidel", extra=None, loop: str = "auto") -> dict:
    """One co-simulation; never raises: a failure is recorded in the row's ``error``, a trip
    of the controller's monitor in ``fault_code`` and ``trip_time_s``.  ``base``: settings
    (``FMU.NAME`` -> value) every case starts from; ``extra(scenario, result, summary)``:
    further columns (the envelope's stability measures).  ``loop``: the master's stepping loop
    (``Setup.loop``; "auto" runs the C loop where it can)."""
    row = {"case_id": case_id(case), **case}
    try:
        from ..paper.experiment import run_scenario
        from ..paper.scenarios import SCENARIOS, split_settings
        coupling = case.get("master.coupling", coupling)
        scenario_name = case.get("master.scenario", scenario_name)
        _check_kind(case.get("master.fmus", "python"), fmu_bytes)
        settings = {k: v for k, v in {**(base or {}), **case}.items() if not k.startswith(LABELS)}
        plant, controller, reference = split_settings(settings)
        scenario = SCENARIOS[scenario_name].with_settings(plant, controller, reference)
        if duration is not None:
            from dataclasses import replace
            scenario = replace(scenario, duration=duration)
        result, summary = run_scenario(scenario, _fmus_on_worker(fmu_bytes), step=step, coupling=coupling, loop=loop)
        row.update({m: summary.get(m, math.nan) for m in METRICS})
        row["stable"] = float(bool(summary["stable"]))
        if extra is not None:
            row.update(extra(scenario, result, summary))
        row["error"] = (result.error or "").replace("\n", " ")[:500]
    except Exception as e:  # noqa: BLE001 - a failing case is data, the sweep goes on
        row.update({m: math.nan for m in METRICS[:-1]})
        row.update(stable=0.0, instability="run failed")
        row["error"] = f"{type(e).__name__}: {e}".replace("\n", " ")[:500] or traceback.format_exc(limit=1)
    return row


def _check_kind(kind: str, fmu_bytes: dict) -> None:
    """The FMUs a worker was sent are of the kind its case names (a user's FMU, of kind
    "other", may stand in for one role)."""
    import io
    from fmu_build.standalone import kind_of
    found = {role: kind_of(io.BytesIO(data)) for role, data in fmu_bytes.items()}
    wrong = {role: k for role, k in found.items() if k not in (kind, "other")}
    if wrong:
        raise ValueError(f"the case runs the {kind} FMUs, but the worker was sent "
                         + ", ".join(f"a {k} {role} FMU" for role, k in wrong.items()))


class TableMismatch(ValueError):
    """An existing table was written with other columns (an older version, other cases):
    appending would misplace every cell."""


class SchedulerUnreachable(ValueError):
    """``--scheduler`` names an address where no dask scheduler answers."""


def check_header(table: Path, columns: list) -> None:
    """Refuse to append to ``table`` if its header is not ``columns``."""
    if not Path(table).is_file():
        return
    with open(table, newline="") as f:
        header = next(csv.reader(f), None)
    if header is not None and header != list(columns):
        raise TableMismatch(f"{table} was written with other columns ({len(header)} against {len(columns)}): "
                            "remove it or give another --name")


def done_ids(table: Path) -> set:
    if not table.exists():
        return set()
    with open(table, newline="") as f:
        return {r["case_id"] for r in csv.DictReader(f)}


def sweep(scenario: str, cases: list, table: Path, fmus: dict, *, scheduler: str | None = None,
          workers: int | None = None, step: float = 1e-3, duration=None, progress=None,
          base: dict | None = None, coupling: str = "gauss-seidel", extra=None, columns: tuple = (),
          fmus_kind: str = "python") -> dict:
    """Run the cases not yet in ``table`` on dask; append each row as it finishes.

    Returns counts: cases, skipped (already in the table), ran, failed (an error) and
    tripped (the controller's monitor went to its safe state).  ``columns``: names of the
    ``extra`` columns.  ``fmus_kind``: which of the project's FMUs ``fmus`` are ("python" or
    "c"), sent to the workers with each case (``labelled``)."""
    cases = labelled([{k: v for k, v in c.items() if k != "master.fmus"} for c in cases], fmus_kind)
    from dask.distributed import Client, LocalCluster
    table = Path(table)
    table.parent.mkdir(parents=True, exist_ok=True)
    done = done_ids(table)
    pending = [c for c in cases if case_id(c) not in done]
    columns = (["case_id"] + sorted({k for c in cases for k in c}) + list(METRICS[:-1])
               + [c for c in columns if c not in METRICS] + ["error"])
    stats = {"cases": len(cases), "skipped": len(cases) - len(pending), "failed": 0, "tripped": 0, "ran": 0}
    if not pending:
        return stats
    check_header(table, columns)
    from ..cosim.results import interrupts_raised
    from . import dask_quiet
    cluster = client = None
    with dask_quiet.quiet():
        try:
            if scheduler:
                try:
                    client = Client(scheduler)
                except OSError as e:
                    raise SchedulerUnreachable(f"{scheduler}: no dask scheduler answered ({e})") from None
            else:
                # workers started with SIGINT ignored: a Ctrl-C now is not acted on until they run
                with dask_quiet.signals_ignored(signal.SIGINT):
                    # no dashboard; the scheduler's HTTP server (health routes) on a free local
                    # port, not on 8787, which a second sweep on the machine would find taken
                    cluster = LocalCluster(n_workers=workers or os.cpu_count(), threads_per_worker=1,
                                           processes=True, dashboard_address=None, silence_logs=logging.CRITICAL,
                                           scheduler_kwargs={"dashboard": False, "dashboard_address": "localhost:0"})
                client = Client(cluster)
                client.register_plugin(dask_quiet.QuietWorker())
            with interrupts_raised():
                _run_pending(client, pending, table, columns, stats, progress,
                             (fmus, scenario, step, duration, base, coupling, extra))
        except KeyboardInterrupt as e:       # Ctrl-C or SIGTERM: the rows so far stay in the table
            e.sweep = {"table": table, **stats, "remaining": len(pending) - stats["ran"]}
            raise
        finally:
            # client first, then the cluster (its workers, then its scheduler); a second Ctrl-C
            # while they close would only break the closing off half-way
            with dask_quiet.signals_ignored(signal.SIGINT, signal.SIGTERM):
                if client is not None:
                    client.close()
                if cluster is not None:
                    cluster.close()
    return stats


def _run_pending(client, pending: list, table: Path, columns: list, stats: dict, progress, args: tuple) -> None:
    """Submit the cases and append each row to ``table`` as it finishes.  A case whose
    worker died under it (distributed's ``KilledWorker``) is a failed row with the reason."""
    from dask.distributed import as_completed
    fmus, scenario, step, duration, base, coupling, extra = args
    data = client.scatter({role: Path(p).read_bytes() for role, p in fmus.items()}, broadcast=True)
    futures = {client.submit(run_case, c, scenario, data, step, duration, base, coupling, extra, pure=False): c
               for c in pending}
    new = not table.exists()
    with open(table, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
        if new:
            writer.writeheader()
            f.flush()
        for k, fut in enumerate(as_completed(futures), 1):
            try:
                row = fut.result()
            except Exception as e:  # noqa: BLE001 - the case did not run: a failed row, the sweep goes on
                row = failed_row(futures[fut], f"did not run on dask: {type(e).__name__}: {e}")
            writer.writerow(row)
            f.flush()
            stats["ran"] += 1
            stats["failed"] += bool(row["error"])
            stats["tripped"] += bool(row.get("fault_code")) and not row["error"]
            if progress:
                progress(k, len(pending))


def failed_row(case: dict, error: str) -> dict:
    """The row of a case that did not give a result."""
    row = {"case_id": case_id(case), **case, **{m: math.nan for m in METRICS[:-1]}}
    row.update(stable=0.0, instability="run failed", error=error.replace("\n", " ")[:500])
    return row


def read_table(table: Path) -> list:
    with open(table, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k, v in r.items():
            if k not in ("case_id", "error"):
                r[k] = _value(v)
    return rows


def _value(text: str):
    """A table cell: a number (empty: NaN), else the text (e.g. the master's coupling)."""
    if text in ("", "nan"):
        return math.nan
    try:
        return float(text)
    except ValueError:
        return text


def write_parquet(table: Path) -> Path | None:
    """A Parquet copy of the table where pyarrow is installed; None otherwise."""
    try:
        import pyarrow.csv as pacsv
        import pyarrow.parquet as pq
    except ImportError:
        return None
    out = Path(table).with_suffix(".parquet")
    pq.write_table(pacsv.read_csv(table), out)
    return out
