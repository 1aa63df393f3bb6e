"""A folder per FMU in the layout of the FMI Cross-Check rules, so that another tool can
run each FMU alone and compare with our reference run:

    <folder>/<Model>/<Model>.fmu        the FMU
    <folder>/<Model>/<Model>_in.csv     its inputs (FMUs with inputs only)
    <folder>/<Model>/<Model>_ref.csv    its main outputs, as computed by our master
    <folder>/<Model>/<Model>_ref.opt    StartTime, StopTime, StepSize, RelTol, ...

The reference run is the closed loop of the three FMUs (plant, controller, reference
trajectory) with every parameter at its default, as an importer that runs an FMU alone
has it.  CSV as the rules define it: comma separated, the variable names quoted in the
first line, time first, numbers as C floating-point literals (here: the shortest text
that reads back as the same double), Booleans as 0/1.  The inputs are sampled at the
communication points and held over each step (a fixed-step importer with StepSize reads
them exactly; the rules' linear interpolation between rows does not apply between
samples of a sampled controller).
"""
from __future__ import annotations

import shutil
from pathlib import Path

from ..cosim.master import Setup, run
from ..paper.wiring import CLOSED_LOOP

REFERENCE_OUTPUTS = {
    "plant": ["x", "v", "pa", "pb", "f_act", "f_friction", "f_contact"],
    "controller": ["u_valve_a", "u_valve_b", "fd", "pad", "pbd", "v_est", "fault"],
    "reference": ["xd", "xd_dot", "xd_ddot", "pa_demand", "pb_demand"],
}
"""The variables of each FMU's _ref.csv (the rules recommend at most 10)."""
START, STOP, STEP = 0.0, 4.0, 1e-3


def _inputs(fmu: Path) -> list:
    from fmpy import read_model_description
    return [v.name for v in read_model_description(str(fmu)).modelVariables if v.causality == "input"]


def _write_csv(path: Path, time, columns: dict) -> None:
    names = ['"time"'] + [f'"{n}"' for n in columns]
    lines = [",".join(names)]
    data = list(columns.values())
    for k, t in enumerate(time):
        lines.append(",".join([repr(float(t))] + [repr(float(c[k])) for c in data]))
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _write_opt(path: Path) -> None:
    path.write_text(f"StartTime, {START!r}\nStopTime, {STOP!r}\nStepSize, {STEP!r}\nRelTol, 0.0001\n"
                    f"SolverType, FixedStep\nOutputIntervalLength, {STEP!r}\n", encoding="utf-8")


def write_cross_check(fmus: dict, folder: Path) -> dict:
    """Write the cross-check folders of ``fmus`` {plant, controller, reference: .fmu};
    returns {role: folder}."""
    folder = Path(folder)
    inputs = {role: _inputs(fmu) for role, fmu in fmus.items()}
    record = {role: list(dict.fromkeys(inputs[role] + REFERENCE_OUTPUTS[role])) for role in fmus}
    result = run(Setup(fmus=dict(fmus), connections=CLOSED_LOOP, step=STEP, start_time=START, stop_time=STOP,
                       record=record))
    if result.error:
        raise RuntimeError(f"the reference run failed: {result.error}")
    columns = {}
    for role, names in record.items():        # the master names a column inst.var where not unique
        for n in names:
            columns[(role, n)] = result.columns[n] if n in result.columns else result.columns[f"{role}.{n}"]
    out = {}
    for role, fmu in fmus.items():
        model = Path(fmu).stem
        d = folder / model
        d.mkdir(parents=True, exist_ok=True)
        shutil.copy(fmu, d / f"{model}.fmu")
        if inputs[role]:
            _write_csv(d / f"{model}_in.csv", result.time, {n: columns[(role, n)] for n in inputs[role]})
        _write_csv(d / f"{model}_ref.csv", result.time, {n: columns[(role, n)] for n in REFERENCE_OUTPUTS[role]})
        _write_opt(d / f"{model}_ref.opt")
        out[role] = d
    return out
