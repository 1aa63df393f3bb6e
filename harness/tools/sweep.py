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
import math
import os
import random
import tempfile
import traceback
from pathlib import Path

METRICS = ("peak_contact_force_N", "steady_contact_force_N", "tracking_rms_m", "settling_time_s",
           "max_chamber_pressure_Pa", "wall_time_s", "error")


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


def _split(case: dict):
    out = {"plant": {}, "controller": {}}
    for key, value in case.items():
        fmu, _, var = key.partition(".")
        if fmu not in out or not var:
            raise ValueError(f"sweep parameter {key!r} must be plant.<name> or controller.<name>")
        out[fmu][var] = value
    return out["plant"], out["controller"]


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


def settling_time(t, f, t_from: float, band: float = 0.5) -> float:
    """Time after ``t_from`` until ``f`` stays within ``band`` of its final value."""
    import numpy as np
    t, f = np.asarray(t), np.asarray(f)
    outside = np.nonzero((t >= t_from) & (np.abs(f - f[-1]) > band))[0]
    return float(t[outside[-1]] - t_from) if len(outside) else 0.0


def run_case(case: dict, scenario_name: str, fmu_bytes: dict, step: float, duration) -> dict:
    """One co-simulation; never raises: a failure is recorded in the row's ``error``."""
    row = {"case_id": case_id(case), **case}
    try:
        import numpy as np
        from ..paper.experiment import run_scenario
        from ..paper.scenarios import SCENARIOS
        scenario = SCENARIOS[scenario_name]
        plant, controller = _split(case)
        result, summary = run_scenario(scenario, _fmus_on_worker(fmu_bytes), step=step, duration=duration,
                                       plant=plant, controller=controller)
        if result.error:
            raise RuntimeError(result.error)
        contact = np.nonzero(result["f_contact"] > 0)[0] if "f_contact" in result.columns else []
        t_contact = float(result.time[contact[0]]) if len(contact) else math.nan
        row.update({
            "peak_contact_force_N": summary.get("peak_contact_force_N", math.nan),
            "steady_contact_force_N": summary.get("steady_contact_force_N", math.nan),
            "tracking_rms_m": summary.get("tracking_rms_m", math.nan),
            "settling_time_s": settling_time(result.time, result["f_contact"], t_contact) if len(contact) else math.nan,
            "max_chamber_pressure_Pa": float(max(result["pa"].max(), result["pb"].max())),
            "wall_time_s": result.wall_time, "error": ""})
    except Exception as e:  # noqa: BLE001 - a failing case is data, the sweep goes on
        row.update({m: math.nan for m in METRICS[:-1]})
        row["error"] = f"{type(e).__name__}: {e}".replace("\n", " ")[:500] or traceback.format_exc(limit=1)
    return row


def done_ids(table: Path) -> set:
    if not table.exists():
        return set()
    with open(table, newline="") as f:
        return {r["case_id"] for r in csv.DictReader(f)}


def sweep(scenario: str, cases: list, table: Path, fmus: dict, *, scheduler: str | None = None,
          workers: int | None = None, step: float = 1e-3, duration=None, progress=None) -> dict:
    """Run the cases not yet in ``table`` on dask; append each row as it finishes."""
    from dask.distributed import Client, LocalCluster, as_completed
    table = Path(table)
    table.parent.mkdir(parents=True, exist_ok=True)
    done = done_ids(table)
    pending = [c for c in cases if case_id(c) not in done]
    columns = ["case_id"] + sorted({k for c in cases for k in c}) + list(METRICS)
    stats = {"cases": len(cases), "skipped": len(cases) - len(pending), "failed": 0, "ran": 0}
    if not pending:
        return stats
    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers or os.cpu_count(), threads_per_worker=1, processes=True,
                               dashboard_address=None)
        client = Client(cluster)
    try:
        data = client.scatter({role: Path(p).read_bytes() for role, p in fmus.items()}, broadcast=True)
        futures = [client.submit(run_case, c, scenario, data, step, duration, pure=False) for c in pending]
        new = not table.exists()
        with open(table, "a", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
            if new:
                writer.writeheader()
            for k, fut in enumerate(as_completed(futures), 1):
                row = fut.result()
                writer.writerow(row)
                f.flush()
                stats["ran"] += 1
                stats["failed"] += bool(row["error"])
                if progress:
                    progress(k, len(pending))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return stats


def read_table(table: Path) -> list:
    with open(table, newline="") as f:
        rows = list(csv.DictReader(f))
    for r in rows:
        for k, v in r.items():
            if k not in ("case_id", "error"):
                r[k] = float(v) if v not in ("", "nan") else math.nan
    return rows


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
