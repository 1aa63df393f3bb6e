"""Metrics of a run, as plain functions of arrays (tested in tests/test_metrics.py)."""
from __future__ import annotations

import math

import numpy as np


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


def settling_time(t, f, t_from: float, band: float = 0.5) -> float:
    """Time after ``t_from`` until ``f`` stays within ``band`` of its final value."""
    t, f = np.asarray(t), np.asarray(f)
    outside = np.nonzero((t >= t_from) & (np.abs(f - f[-1]) > band))[0]
    return float(t[outside[-1]] - t_from) if len(outside) else 0.0


def _rms(x) -> float:
    return rms(x) if len(x) else math.nan


def _max_abs(x) -> float:
    return float(np.max(np.abs(x))) if len(x) else math.nan


def summarise(scenario, result) -> dict:
    """Every headline figure of a run, computed here only (CLI, study, faults, sweeps and the
    envelope read these).  Windows come from the run: tracking error from the end of the
    reference's start transient (``Scenario.tracking_from``) to the first wall contact;
    steady values over the last 0.5 s; the monitor's first trip from the ``fault`` output."""
    t = result.time
    out = {"completed": result.error is None, "error": result.error or "",
           "simulated_s": float(t[-1]) if len(t) else 0.0, "wall_time_s": result.wall_time,
           "fault_code": 0, "trip_time_s": math.nan}
    if len(t) < 2:
        return out
    cols = result.columns
    if "fault" in cols:
        trip = np.nonzero(cols["fault"] > 0)[0]
        if len(trip):
            out.update(fault_code=int(cols["fault"][trip[0]]), trip_time_s=float(t[trip[0]]))
    if "pa" in cols:
        out.update(max_chamber_pressure_Pa=float(max(cols["pa"].max(), cols["pb"].max())),
                   min_chamber_pressure_Pa=float(min(cols["pa"].min(), cols["pb"].min())))
    t_from = scenario.tracking_from()
    if scenario.pressure_demand is not None:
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
    wall = scenario.wall_position()
    t_contact = first_time(t, cols["f_contact"] > 0) if wall is not None and "f_contact" in cols else math.nan
    t_to = float(t[-1]) if math.isnan(t_contact) else t_contact
    err = window(t, cols["x"] - cols["xd"], t_from, t_to)
    err = err[:-1] if not math.isnan(t_contact) else err      # up to, not including, contact
    out.update(tracking_window_s=[t_from, t_to], tracking_rms_m=_rms(err), tracking_max_m=_max_abs(err))
    if wall is not None:
        k = scenario.merged("controller")["k"]
        xd_end = scenario.reference(t[-1])[0]
        out.update(contact_time_s=t_contact,
                   peak_contact_force_N=float(cols["f_contact"].max()),
                   steady_contact_force_N=steady_value(t, cols["f_contact"], 0.5),
                   k_times_dx_N=float(k * max(xd_end - wall, 0.0)),
                   settling_time_s=(settling_time(t, cols["f_contact"], t_contact)
                                    if not math.isnan(t_contact) else math.nan))
        if "f_act" in cols:
            out["steady_actuator_force_N"] = steady_value(t, cols["f_act"], 0.5)
    return out
