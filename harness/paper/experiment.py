"""Run a scenario through both FMUs and summarise it."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Optional

from .wiring import CLOSED_LOOP
from ..cosim.master import Result, Setup, run
import numpy as np

from .metrics import rms, sine_fit, steady_value, window
from ..cosim.results import RunFiles, interrupts_raised
from .scenarios import Scenario


def setup_for(scenario: Scenario, fmus: dict, step: float = 1e-3, duration: Optional[float] = None,
              plant: Optional[dict] = None, controller: Optional[dict] = None, progress=None,
              retry_discard: int = 0) -> Setup:
    """The co-simulation of ``scenario`` with optional parameter overrides."""
    return Setup(
        fmus={"plant": Path(fmus["plant"]), "controller": Path(fmus["controller"])},
        connections=CLOSED_LOOP,
        parameters={"plant": {**scenario.plant_parameters(), **(plant or {})},
                    "controller": {**scenario.controller_parameters(), **(controller or {})}},
        sources={"reference": scenario.source()},
        step=step, stop_time=duration if duration is not None else scenario.duration,
        progress=progress, retry_discard=retry_discard)


def summarise(scenario: Scenario, result: Result, setup: Setup) -> dict:
    """Headline figures of a run (contact force, tracking error)."""
    if result.error or len(result.time) < 2:
        return {"error": result.error}
    t = result.time
    c, p = setup.parameters["controller"], setup.parameters["plant"]
    if scenario.pressure_demand is not None:
        amp_d = scenario.pressure_demand.amplitude
        tw = window(t, t, *scenario.tracking_window)
        pa = window(t, result["pa"], *scenario.tracking_window)
        amp, phase, _ = sine_fit(tw, pa, scenario.pressure_demand.frequency)
        return {"pressure_rms_error_Pa": rms(pa - window(t, result["pa_demand"], *scenario.tracking_window)),
                "amplitude_ratio": amp / amp_d, "phase_lag_deg": -float(np.degrees(phase)),
                "pb_rms_error_Pa": rms(window(t, result["pb"] - result["pb_demand"], *scenario.tracking_window))}
    err = window(t, result["x"] - result["xd"], *scenario.tracking_window)
    summary = {"tracking_rms_m": rms(err), "tracking_max_m": float(abs(err).max())}
    if p.get("wall_on"):
        xd_end = scenario.reference(t[-1])[0]
        summary.update({
            "peak_contact_force_N": float(result["f_contact"].max()),
            "steady_contact_force_N": steady_value(t, result["f_contact"], 0.5),
            "k_times_dx_N": float(c["k"] * (xd_end - p["wall_position"])),
        })
    return summary


def run_scenario(scenario: Scenario, fmus: dict, out_dir: Optional[Path] = None, name: str = "",
                 **kw) -> tuple:
    """Co-simulate, write ``<out>/<name>.csv`` and ``.json`` (name: the scenario's by default);
    returns (result, summary).  The CSV is streamed as the run goes; the JSON says
    ``"complete": false`` and why, if the run ended early (an FMU error, Ctrl-C, SIGTERM)."""
    setup = setup_for(scenario, fmus, **kw)
    if out_dir is None:
        result = run(setup)
        return result, summarise(scenario, result, setup)
    files = RunFiles(Path(out_dir) / (name or scenario.name),
                     {"scenario": scenario.name, "description": scenario.description})
    setup, result = replace(setup, sink=files), None
    try:
        with interrupts_raised() as caught:
            result = run(setup)
            caught.reraise()              # an interrupt an FMU turned into a failed call
    except BaseException as e:
        files.finish(result, reason=f"{type(e).__name__}: {e}".rstrip(": "))
        raise
    summary = summarise(scenario, result, setup)
    files.finish(result, extra={"summary": summary})
    return result, summary
