"""Golden results: one reference CSV per FMU and paper scenario, checked in under
``tests/golden/<scenario>/<Model>_ref.csv`` (the layout of the Reference-FMUs' ``_ref.csv``).

For each of the paper's scenarios (PRESSURE, FREESPACE, CONTACT, as ``harness.paper.scenarios``
defines them):

* plant and controller: the closed loop through both FMUs exactly as ``python -m harness run``
  runs it (``experiment.setup_for``: the master-side reference, the default 1 ms step), every
  output of each FMU recorded;
* reference trajectory: the ReferenceTrajectory FMU alone on the same time grid, with the
  parameters that reproduce the scenario's reference (``interop.ssp.reference_parameters``),
  every output recorded.

Every 10th row is kept (``DECIMATE``), the numbers as the shortest text that reads back as
the same double.  ``tests/test_golden.py`` compares a fresh run with these files.

    python -m harness.golden            compare a fresh run with the files, report the differences
    python -m harness.golden --write    regenerate the files (then read their diff before committing)

The files must be regenerated after any change that changes a run's numbers (the
controller law, the plant's model, the master), and the diff read by a reviewer.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Dict, List, Optional

import numpy as np

GOLDEN_DIR = Path(__file__).resolve().parent.parent / "tests" / "golden"
DECIMATE = 10
"""Every DECIMATE-th communication point is kept (rows 0, 10, 20, ...)."""
STEP = 1e-3
RELATIVE_TOLERANCE = 1e-9
"""Of each column's range (max - min over the file); where a column is constant, of its
largest magnitude (exact for a column of zeros)."""
REGENERATE = "python -m harness.golden --write"
ROLES = ("plant", "controller", "reference")


def scenarios() -> dict:
    from .paper.scenarios import SCENARIOS
    return dict(SCENARIOS)


def model_name(fmu: Path) -> str:
    return Path(fmu).stem


def _outputs(fmu: Path) -> List[str]:
    from fmpy import read_model_description
    return [v.name for v in read_model_description(str(fmu)).modelVariables if v.causality == "output"]


def _columns(result, record: Dict[str, List[str]]) -> Dict[str, Dict[str, np.ndarray]]:
    """{role: {variable: samples}} from a result (whose columns are ``role.var`` where a
    name is recorded by two FMUs)."""
    if result.error:
        raise RuntimeError(f"the golden run failed: {result.error}")
    out = {}
    for role, names in record.items():
        out[role] = {n: result.columns[n] if n in result.columns else result.columns[f"{role}.{n}"]
                     for n in names}
    return out


def compute(fmus: dict) -> Dict[str, Dict[str, tuple]]:
    """{scenario: {role: (time, {variable: samples})}}, decimated."""
    from .cosim.master import Setup, run
    from .interop.ssp import reference_parameters
    from .paper.experiment import setup_for
    outputs = {role: _outputs(fmus[role]) for role in ROLES}
    out: Dict[str, Dict[str, tuple]] = {}
    for name, scenario in scenarios().items():
        loop = {role: outputs[role] for role in ("plant", "controller")}
        setup = setup_for(scenario, fmus, step=STEP)
        setup.record = loop
        result = run(setup)
        cols = _columns(result, loop)
        ref_record = {"reference": outputs["reference"]}
        ref = run(Setup(fmus={"reference": Path(fmus["reference"])}, connections=(),
                        parameters={"reference": reference_parameters(scenario)},
                        step=STEP, stop_time=scenario.duration, record=ref_record))
        cols.update(_columns(ref, ref_record))
        times = {"plant": result.time, "controller": result.time, "reference": ref.time}
        out[name] = {role: (times[role][::DECIMATE], {n: np.asarray(c)[::DECIMATE] for n, c in cols[role].items()})
                     for role in ROLES}
    return out


def path_of(scenario: str, fmu: Path, folder: Path = GOLDEN_DIR) -> Path:
    return Path(folder) / scenario / f"{model_name(fmu)}_ref.csv"


def write_csv(path: Path, time, columns: Dict[str, np.ndarray]) -> None:
    lines = [",".join(['"time"'] + [f'"{n}"' for n in columns])]
    data = list(columns.values())
    for k, t in enumerate(time):
        lines.append(",".join([repr(float(t))] + [repr(float(c[k])) for c in data]))
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def read_csv(path: Path) -> Dict[str, np.ndarray]:
    """{column: samples}, ``time`` first."""
    lines = Path(path).read_text(encoding="utf-8").splitlines()
    names = [n.strip('"') for n in lines[0].split(",")]
    table = np.array([[float(x) for x in line.split(",")] for line in lines[1:]], dtype=float).reshape(-1, len(names))
    return {n: table[:, j] for j, n in enumerate(names)}


def tolerance(column: np.ndarray) -> float:
    """RELATIVE_TOLERANCE of the column's range, or of its largest magnitude where it is constant."""
    finite = column[np.isfinite(column)]
    if not finite.size:
        return 0.0
    span = float(finite.max() - finite.min())
    return RELATIVE_TOLERANCE * (span if span > 0 else float(np.abs(finite).max()))


def differences(expected: Dict[str, np.ndarray], actual: Dict[str, np.ndarray]) -> List[str]:
    """What differs between two tables beyond ``tolerance`` of the expected column (empty: none)."""
    problems = []
    if list(expected) != list(actual):
        return [f"columns differ: expected {list(expected)}, got {list(actual)}"]
    for name, want in expected.items():
        got = actual[name]
        if want.shape != got.shape:
            problems.append(f"{name}: {got.size} rows, expected {want.size}")
            continue
        nan_differs = np.isnan(want) != np.isnan(got)
        err = np.where(np.isnan(want) | np.isnan(got), 0.0, np.abs(got - want))
        tol = tolerance(want)
        bad = nan_differs | (err > tol)
        if bad.any():
            k = int(np.argmax(bad))
            problems.append(f"{name}: {int(bad.sum())} rows differ, largest by {float(err.max()):.3g} "
                            f"(tolerance {tol:.3g}); first at row {k}: expected {want[k]!r}, got {got[k]!r}")
    return problems


def write(fmus: dict, folder: Path = GOLDEN_DIR) -> List[Path]:
    written = []
    for scenario, roles in compute(fmus).items():
        for role, (time, cols) in roles.items():
            path = path_of(scenario, fmus[role], folder)
            write_csv(path, time, cols)
            written.append(path)
    return written


def check(fmus: dict, folder: Path = GOLDEN_DIR) -> Dict[str, List[str]]:
    """{file: its differences} for every golden file that differs from a fresh run (empty: all match)."""
    out = {}
    for scenario, roles in compute(fmus).items():
        for role, (time, cols) in roles.items():
            path = path_of(scenario, fmus[role], folder)
            if not path.is_file():
                out[str(path)] = ["missing"]
                continue
            problems = differences(read_csv(path), {"time": np.asarray(time), **cols})
            if problems:
                out[str(path)] = problems
    return out


def main(argv: Optional[list] = None) -> int:
    import build_fmu
    p = argparse.ArgumentParser(prog="python -m harness.golden", description=__doc__.split("\n\n")[0])
    p.add_argument("--write", action="store_true", help="regenerate the golden CSVs (read their diff)")
    p.add_argument("--fmu-dir", type=Path, default=Path("build") / "fmus",
                   help="where the FMUs are built (reused while their sources are unchanged)")
    p.add_argument("--dir", type=Path, default=GOLDEN_DIR, help="the golden files' folder")
    args = p.parse_args(argv)
    fmus, _ = build_fmu.current_fmus(args.fmu_dir)
    if args.write:
        for path in write(fmus, args.dir):
            print(f"wrote {path}")
        print("read the diff (git diff tests/golden) before committing it")
        return 0
    problems = check(fmus, args.dir)
    for path, lines in problems.items():
        print(path, file=sys.stderr)
        for line in lines:
            print("  " + line, file=sys.stderr)
    if problems:
        print(f"to regenerate: {REGENERATE}, and have a reviewer read the diff", file=sys.stderr)
        return 1
    print("the golden files match")
    return 0


if __name__ == "__main__":
    sys.exit(main())
