"""Run a scenario through both FMUs, summarise it and write its data."""
from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Optional

from ..cosim.master import Setup, run
from ..cosim.results import RunFiles, interrupts_raised
from .metrics import summarise
from .scenarios import Scenario
from .wiring import CLOSED_LOOP


def setup_for(scenario: Scenario, fmus: dict, step: float = 1e-3, duration: Optional[float] = None,
              plant: Optional[dict] = None, controller: Optional[dict] = None, progress=None,
              retry_discard: int = 0, coupling: str = "gauss-seidel", log=None, loop: str = "auto") -> Setup:
    """The co-simulation of ``scenario``.  ``plant``/``controller`` overrides and ``duration``
    are folded into the scenario first (``Scenario.with_settings``), so the initial state is
    derived from the merged settings: the scenario stays the one carrier of parameters."""
    scenario = settled(scenario, plant, controller, duration)
    return Setup(
        fmus={"plant": Path(fmus["plant"]), "controller": Path(fmus["controller"])},
        connections=CLOSED_LOOP,
        parameters={"plant": scenario.plant_parameters(), "controller": scenario.controller_parameters()},
        sources={"reference": scenario.source()},
        step=step, stop_time=scenario.duration, progress=progress, retry_discard=retry_discard,
        coupling=coupling, log=log, loop=loop)


def settled(scenario: Scenario, plant: Optional[dict] = None, controller: Optional[dict] = None,
            duration: Optional[float] = None) -> Scenario:
    """``scenario`` with the overrides and the duration merged in."""
    if plant or controller:
        scenario = scenario.with_settings(plant=plant, controller=controller)
    return replace(scenario, duration=duration) if duration is not None else scenario


def run_scenario(scenario: Scenario, fmus: dict, out_dir: Optional[Path] = None, name: str = "",
                 **kw) -> tuple:
    """Co-simulate; with ``out_dir``, stream ``<out>/<name>.csv`` as the run goes and write
    ``.json`` (name: the scenario's by default); returns (result, summary).  The JSON names
    every setting the run used; it says ``"complete": false`` and why if the run ended
    early (an FMU error, Ctrl-C, SIGTERM), the CSV then holding the rows up to then."""
    scenario = settled(scenario, kw.pop("plant", None), kw.pop("controller", None), kw.pop("duration", None))
    setup = setup_for(scenario, fmus, **kw)
    if out_dir is None:
        result = run(setup)
        return result, summarise(scenario, result)
    files = RunFiles(Path(out_dir) / (name or scenario.name), run_record(scenario, {}, fmus), units=column_units)
    setup, result = replace(setup, sink=files), None
    try:
        with interrupts_raised() as caught:
            try:
                result = run(setup)
            except Exception:             # a call an interrupt made fail (fmpy: "Failed to instantiate")
                caught.reraise()
                raise
            caught.reraise()              # an interrupt an FMU turned into a failed call
        summary = summarise(scenario, result)
    except BaseException as e:
        files.finish(result, reason=f"{type(e).__name__}: {e}".rstrip(": "))
        if isinstance(e, KeyboardInterrupt):   # what the interrupted run left, for its last line
            e.written = {"csv": files.csv, "json": files.json, "rows": files.rows_written,
                         "until": setup.start_time + (files.rows_written - 1) * setup.step}
        raise
    files.finish(result, extra=run_record(scenario, summary, fmus))
    return result, summary


def column_units(names) -> dict:
    """CSV column -> unit, from the declarations ("" for a column none declares, such as a
    replacement FMU's own output): ``time`` in s, ``NAME`` the variable of whichever of
    plant, controller and reference records it, ``FMU.NAME`` where the name is recorded twice."""
    from .scenarios import FMU_KINDS, declarations_of
    out = {}
    for col in names:
        if col == "time":
            out[col] = "s"
            continue
        role, dot, var = col.partition(".")
        roles = [role] if dot and role in FMU_KINDS else FMU_KINDS
        var = var if dot and role in FMU_KINDS else col
        units = [declarations_of(r)[var].unit for r in roles if var in declarations_of(r).by_name
                 and declarations_of(r)[var].causality == "output"]
        out[col] = units[0] if units else ""
    return out


def run_record(scenario: Scenario, summary: dict, fmus: Optional[dict] = None) -> dict:
    """What the JSON of a run says besides the master's settings (``settings``: every
    parameter set, step, coupling, the FMU files): the description, which kind each FMU is
    (``fmu_kinds``: "python", "c" for the standalone C FMUs, "other" for a user's), the
    settings that differ from the declared defaults and the reference, and the summary."""
    record = {"scenario": scenario.name, "description": scenario.description}
    if fmus is not None:
        from fmu_build.standalone import kind_of
        record["fmu_kinds"] = {role: kind_of(fmus[role]) for role in ("plant", "controller") if role in fmus}
    return _strict({**record, "scenario_settings": scenario.settings(), "summary": summary})


def _strict(obj):
    """NaN (a quantity the run did not have, e.g. no trip) as JSON null, not the invalid NaN."""
    if isinstance(obj, dict):
        return {k: _strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_strict(v) for v in obj]
    return None if isinstance(obj, float) and math.isnan(obj) else obj

