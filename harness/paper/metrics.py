"""Metrics of a run, as plain functions of arrays (tested in tests/test_metrics.py)."""
from __future__ import annotations

import math
from typing import Optional

import numpy as np

from .valves import valve_at_limit_fraction, valve_hf_rms
from .verdict import judge, reference_stop


def rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def window(t, x, t_from: float, t_to: float = np.inf):
    """Samples of ``x`` with t_from <= t <= t_to."""
    t = np.asarray(t)
    sel = (t >= t_from) & (t <= t_to)
    return np.asarray(x)[sel]


def steady_value(t, x, last: float = 0.5) -> float:
    """Mean of ``x`` over the last ``last`` seconds."""
    t = np.asarray(t)
    return float(np.mean(window(t, x, t[-1] - last)))


def sine_fit(t, x, frequency: float):
    """Least-squares fit x ~ c + A sin(w t + phi); returns (A, phi in rad, c)."""
    t = np.asarray(t, dtype=float)
    w = 2.0 * np.pi * frequency
    basis = np.column_stack([np.sin(w * t), np.cos(w * t), np.ones_like(t)])
    (a, b, c), *_ = np.linalg.lstsq(basis, np.asarray(x, dtype=float), rcond=None)
    return float(np.hypot(a, b)), float(np.arctan2(b, a)), float(c)


def first_time(t, condition) -> float:
    """The first time at which ``condition`` holds (NaN if never)."""
    idx = np.nonzero(np.asarray(condition))[0]
    return float(np.asarray(t)[idx[0]]) if len(idx) else math.nan


def settling_time(t, f, t_from: float, band: float = 0.5, final: Optional[float] = None) -> float:
    """Time after ``t_from`` until ``f`` stays within ``band`` of ``final`` (default: its last value)."""
    t, f = np.asarray(t), np.asarray(f)
    final = f[-1] if final is None else final
    outside = np.nonzero((t >= t_from) & (np.abs(f - final) > band))[0]
    return float(t[outside[-1]] - t_from) if len(outside) else 0.0


STEADY_WINDOW = 0.5
"""Seconds over which steady values are averaged: the last STEADY_WINDOW of the run, all of
it after the reference stopped (else the steady values are null)."""
SETTLING_BAND = 0.5
"""N: the contact force has settled once it stays within this of its steady value."""
STEADY_KEYS = ("settling_time_s", "steady_contact_force_N", "steady_actuator_force_N", "steady_force_error_N",
               "steady_position_error_m")
"""Figures that exist only for a run that settled: null when the reference had not stopped
long enough before the end, or the run is unstable."""


def _rms(x) -> float:
    return rms(x) if len(x) else math.nan


def _max_abs(x) -> float:
    return float(np.max(np.abs(x))) if len(x) else math.nan


def _mode(scenario) -> str:
    from fmu_src.pneumatic_impedance.controller.variables import MODES
    return MODES[int(scenario.merged("controller")["mode"]) - 1]


_STOP_TIMES: dict = {}
"""(reference, times' bytes) -> its stop time, for the last few references that hash (a
sweep's cases share one reference and one time grid: evaluated once, not per case)."""
STOP_TIMES_KEPT = 8


def reference_stop_time(scenario, t) -> float:
    """When ``scenario``'s reference stands still from (inf if it moves at the end)."""
    t = np.asarray(t)
    try:
        key = (scenario.reference, t.dtype.str, t.tobytes())
        hash(key)
    except TypeError:            # a reference that does not hash: evaluated every time
        key = None
    if key is not None and key in _STOP_TIMES:
        return _STOP_TIMES[key]
    ref = np.array([scenario.reference(float(ti)) for ti in t]).reshape(-1, 3)
    stop = reference_stop(t, ref[:, 1], ref[:, 2])
    if key is not None:
        if len(_STOP_TIMES) >= STOP_TIMES_KEPT:
            del _STOP_TIMES[next(iter(_STOP_TIMES))]
        _STOP_TIMES[key] = stop
    return stop


def summarise(scenario, result) -> dict:
    """Every headline figure of a run, computed here only (CLI, study, faults, sweeps and the
    envelope read these), and the run's stability verdict (``verdict.judge``).  Windows come
    from the run: tracking error from the end of the reference's start transient
    (``Scenario.tracking_from``) to the first wall contact; steady values over the last
    ``STEADY_WINDOW`` s, only once the reference has stopped and only for a stable run; the
    monitor's first trip from the ``fault`` output."""
    t = result.time
    out = {"completed": result.error is None, "error": result.error or "",
           "simulated_s": float(t[-1]) if len(t) else 0.0, "wall_time_s": result.wall_time,
           "fault_code": 0, "trip_time_s": math.nan}
    cols = result.columns
    wall = scenario.wall_position()
    pressure_mode = scenario.pressure_demand is not None
    t_stop = reference_stop_time(scenario, t) if len(t) else math.inf
    verdict = judge(t, cols, error=result.error or "", k=float(scenario.merged("controller")["k"]), wall=wall,
                    reference_stop_s=t_stop, tracking_from=scenario.tracking_from(), pressure_mode=pressure_mode,
                    force_law=_mode(scenario) == "impedance")
    out.update(stable=verdict.stable, instability=verdict.instability, oscillation_frequency_Hz=verdict.frequency_Hz,
               verdict=verdict.as_dict())
    if len(t) < 2:
        return out
    if "fault" in cols:
        trip = np.nonzero(cols["fault"] > 0)[0]
        if len(trip):
            out.update(fault_code=int(cols["fault"][trip[0]]), trip_time_s=float(t[trip[0]]))
    if "u_valve_a" in cols and "u_valve_b" in cols:
        out.update(valve_hf_rms_V=valve_hf_rms(t, cols["u_valve_a"], cols["u_valve_b"]),
                   valve_at_limit_fraction=valve_at_limit_fraction(cols["u_valve_a"], cols["u_valve_b"]))
    if "pa" in cols:
        out.update(max_chamber_pressure_Pa=float(max(cols["pa"].max(), cols["pb"].max())),
                   min_chamber_pressure_Pa=float(min(cols["pa"].min(), cols["pb"].min())))
    t_from = scenario.tracking_from()
    if pressure_mode:
        d = scenario.pressure_demand
        tw = window(t, t, t_from)
        pa = window(t, cols["pa"], t_from)
        amp, phase, _ = sine_fit(tw, pa, d.frequency) if len(tw) > 3 else (math.nan, math.nan, math.nan)
        out.update(tracking_window_s=[t_from, float(t[-1])],
                   pressure_rms_error_Pa=_rms(pa - window(t, cols["pa_demand"], t_from)),
                   amplitude_ratio=amp / d.amplitude if d.amplitude else math.nan,
                   phase_lag_deg=-float(np.degrees(phase)),
                   pb_rms_error_Pa=_rms(window(t, cols["pb"] - cols["pb_demand"], t_from)))
        return out
    t_contact = first_time(t, cols["f_contact"] > 0) if wall is not None and "f_contact" in cols else math.nan
    t_to = float(t[-1]) if math.isnan(t_contact) else t_contact
    err = window(t, cols["x"] - cols["xd"], t_from, t_to)
    err = err[:-1] if not math.isnan(t_contact) else err      # up to, not including, contact
    # no window where the start transient lasts to first contact or the end: never a reversed one
    out.update(tracking_window_s=[t_from, t_to] if t_to > t_from else math.nan, tracking_from_s=t_from,
               tracking_rms_m=_rms(err) if t_to > t_from else math.nan,
               tracking_max_m=_max_abs(err) if t_to > t_from else math.nan)
    steady = _steady_window(t, t_stop) if verdict.stable else None
    out["steady_window_s"] = list(steady) if steady else math.nan
    sel = (t >= steady[0]) if steady else None
    in_contact = (wall is not None and "f_contact" in cols
                  and bool(np.any(cols["f_contact"][t >= t[-1] - STEADY_WINDOW] > 0)))
    if not in_contact:
        out["steady_position_error_m"] = float(np.mean(cols["x"][sel] - cols["xd"][sel])) if steady else math.nan
    if wall is not None:
        k = scenario.merged("controller")["k"]
        xd_end = scenario.reference(t[-1])[0]
        # quantities a run does not have are NaN (null, "none"), not 0: no target force where
        # the reference ends before the wall, no peak where the piston never touched it
        kdx = float(k * (xd_end - wall)) if xd_end > wall else math.nan
        target = (contact_force_target(k, scenario.merged("plant")["wall_stiffness"], xd_end - wall)
                  if xd_end > wall else math.nan)
        f_steady = float(np.mean(cols["f_contact"][sel])) if steady else math.nan
        out.update(contact_time_s=t_contact,
                   peak_contact_force_N=float(cols["f_contact"].max()) if not math.isnan(t_contact) else math.nan,
                   steady_contact_force_N=f_steady,
                   k_times_dx_N=kdx,
                   target_contact_force_N=target,
                   steady_force_error_N=f_steady - target,
                   settling_time_s=(settling_time(t, cols["f_contact"], t_contact, SETTLING_BAND, f_steady)
                                    if steady and not math.isnan(t_contact) else math.nan))
        if "f_act" in cols:
            out["steady_actuator_force_N"] = float(np.mean(cols["f_act"][sel])) if steady else math.nan
    return out


def contact_force_target(k: float, wall_stiffness: float, depth: float) -> float:
    """The contact force the target impedance gives at rest on a wall of ``wall_stiffness``
    that the reference ends ``depth`` beyond: the target spring k and the wall in series,
    k kw / (k + kw) depth (k dx for a rigid wall; less on a compliant one); 0 without depth."""
    if depth <= 0.0:
        return 0.0
    return float(k * wall_stiffness / (k + wall_stiffness) * depth)     # wall_stiffness > 0


def _steady_window(t, t_stop: float):
    """The steady window (start, end), or None where the run ends too soon after the
    reference stops (see ``verdict.rest_window``)."""
    from .verdict import rest_window
    return rest_window(float(t[-1]), t_stop, STEADY_WINDOW)

