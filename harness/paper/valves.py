"""Valve activity: what a run's valve commands do above and below the frequency where
actuation ends and chatter begins (plain numpy and scipy, no FMI)."""
from __future__ import annotations

import functools
import math

import numpy as np

VALVE_HF_CUTOFF = 50.0
"""Hz: valve activity above this is chatter, not actuation (the loop's own bandwidth is
about 8 Hz, the spool's 95 Hz)."""
VALVE_HF_ORDER = 4
"""Order of the Butterworth high-pass that isolates it (run forward and back: no phase)."""
VALVE_LIMITS, VALVE_LIMIT_TOL = (0.0, 10.0), 1e-9
"""The valve command's span (V) and how close to an end counts as at the limit."""


def _filter(btype: str, fs: float) -> np.ndarray:
    """The Butterworth filter's second-order sections at ``VALVE_HF_CUTOFF`` for a sample
    rate: a copy of the design kept per rate (every run of a sweep has the same rate)."""
    return _designed(btype, fs).copy()


@functools.lru_cache(maxsize=16)
def _designed(btype: str, fs: float) -> np.ndarray:
    from scipy.signal import butter
    sos = butter(VALVE_HF_ORDER, VALVE_HF_CUTOFF, btype=btype, fs=fs, output="sos")
    sos.flags.writeable = False
    return sos


def valve_hf_rms(t, *commands) -> float:
    """RMS (V) of the valve commands above ``VALVE_HF_CUTOFF`` over the whole run, the larger
    over the valves: a 4th-order Butterworth high-pass (scipy ``sosfiltfilt``).  NaN where
    the run is too short or sampled too coarsely to see 50 Hz."""
    from scipy.signal import sosfiltfilt
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return math.nan
    fs = 1.0 / float(np.median(np.diff(t)))
    if fs <= 2.0 * VALVE_HF_CUTOFF:
        return math.nan
    sos = _filter("highpass", fs)
    pad = 3 * (2 * len(sos) + 1)
    if len(t) <= pad:
        return math.nan
    return max(float(np.sqrt(np.mean(sosfiltfilt(sos, np.asarray(u, dtype=float)) ** 2))) for u in commands)


def valve_actuation(t, command):
    """The valve command below ``VALVE_HF_CUTOFF``: what moves the spool and the piston (a
    4th-order Butterworth low-pass, forward and back).  Above it the command is chatter,
    reported as ``valve_hf_rms``, not an oscillation of the loop.  The command itself where
    the run is too short or too coarsely sampled to filter."""
    from scipy.signal import sosfiltfilt
    t, u = np.asarray(t, dtype=float), np.asarray(command, dtype=float)
    if len(t) < 2:
        return u
    fs = 1.0 / float(np.median(np.diff(t)))
    if fs <= 2.0 * VALVE_HF_CUTOFF:
        return u
    sos = _filter("lowpass", fs)
    return sosfiltfilt(sos, u) if len(t) > 3 * (2 * len(sos) + 1) else u


def valve_at_limit_fraction(*commands) -> float:
    """Share of samples (0..1) at which any valve command is at 0 V or 10 V (within
    ``VALVE_LIMIT_TOL``): how often the loop asks for more than a valve gives."""
    us = [np.asarray(u, dtype=float) for u in commands]
    if not us or not len(us[0]):
        return math.nan
    lo, hi = VALVE_LIMITS
    at = np.zeros(len(us[0]), dtype=bool)
    for u in us:
        at |= (np.abs(u - lo) <= VALVE_LIMIT_TOL) | (np.abs(u - hi) <= VALVE_LIMIT_TOL)
    return float(np.mean(at))
