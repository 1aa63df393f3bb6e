"""Writing a run's results: CSV (first column ``time``) and a JSON of its settings."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .master import Result


def write_csv(result: Result, path: Path) -> Path:
    """CSV as the FMI cross-check rules ask: first column ``time``, then variable names."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = list(result.columns)
    table = np.column_stack([result.time] + [result.columns[n] for n in names]) if len(result.time) \
        else np.zeros((0, len(names) + 1))
    np.savetxt(path, table, delimiter=",", header=",".join(["time"] + names), comments="", fmt="%.10g")
    return path


def write_json(result: Result, path: Path, extra: dict | None = None) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    doc = {"settings": result.settings, "error": result.error, "wall_time_s": result.wall_time,
           "retries": [{"time": t, "fmu": fmu, "substeps": n} for t, fmu, n in result.retries],
           **(extra or {})}
    path.write_text(json.dumps(doc, indent=2, default=str) + "\n")
    return path
