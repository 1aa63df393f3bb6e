"""One stability verdict per run, as a plain function of the recorded columns (no FMI).

``summarise`` calls :func:`judge` for every run, so ``run``, ``all``, ``sweep``, the
envelope and the run JSON all read the same judgement.  A run is unstable when

- it failed (an FMU error, or no rows);
- the controller's monitor tripped (``fault`` output nonzero: code and time);
- the controller's force demand is saturated at the end (``force_saturated`` nonzero in
  the last sample);
- or a signal oscillates without decaying over the judging window.

The window is the last ``WINDOW`` seconds.  For the criteria that need the piston at rest
(everything but free-motion tracking) it must lie wholly after the reference stopped;
a run that ends sooner is not judged on them (``verdict.criteria`` says so).  Then:

- in contact (the wall pushes somewhere in the window): the wall pushes throughout the
  window once the reference has stopped (contact is never lost at rest), the contact force's peak to peak
  stays within ``CONTACT_PP_ABS`` + ``CONTACT_PP_REL`` k dx, the position's within
  ``X_PP``, the chamber pressures' within ``P_PP``, the valve commands' within
  ``VALVE_PP``, and the steady actuator force is k dx within ``FORCE_ABS`` +
  ``FORCE_REL`` |k dx| (dx = the reference's end minus the piston's mean position; the
  load-cell-free law only: the load-cell law's actuator force carries the measured force);
- in free motion: the tracking error |x - xd| stays within ``ERR_MAX`` over the last
  ``WINDOW`` (whether or not the reference moves), unless it is the loop's forced response
  to a moving reference (periodic at the reference's frequency: :func:`forced`, an error of
  accuracy, not of stability) or a piston resting off a stopped reference (the friction
  deadband, reported as the steady position error), and, once the reference has stopped,
  position, pressures and valve commands are at rest as above.

Peak to peak is taken after removing the straight-line trend over the window, so a slow
drift or a ramp is not counted as an oscillation; a signal oscillates (:func:`sustained`)
when that peak to peak exceeds its limit over the window and over its second half, and it
crosses its trend line at least ``MIN_CROSSINGS`` times (a decaying transient or a single
stick-slip step does not), and it is periodic (``PERIODIC_SHARE`` of its power at one
frequency and its harmonics: the broadband jitter that sensor noise drives is not an
oscillation), with at least two periods in the window (slower is a transient still
settling); the frequency is the dominant peak of the detrended signal's
spectrum.  The pressure mode (the controller tracks pressure
demands, the piston on the wall) is judged on failure, trip and saturation only.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from .valves import valve_actuation

WINDOW = 1.0
"""Seconds at the end of a run over which sustained oscillation and the steady force are
judged (the spec's "last second"; at least one period of the envelope's 1.5 Hz sine)."""
CONTACT_PP_ABS, CONTACT_PP_REL = 1.0, 0.05
"""In contact: a contact-force peak to peak up to CONTACT_PP_ABS + CONTACT_PP_REL |k dx|
(N, 1) over the window is no sustained oscillation."""
FORCE_ABS, FORCE_REL = 0.5, 0.03
"""In contact: the steady actuator force is k dx within FORCE_ABS + FORCE_REL |k dx| (N, 1)."""
ERR_MAX = 3e-3
"""Free motion: largest tracking error |x - xd| (m) over the window that is not a sustained
oscillation (the paper's tracking is about 1 mm RMS); not judged where the reference has
stopped and the piston rests (within ``X_PP``): that offset is the friction deadband."""
X_PP = 0.5e-3
"""At rest: largest peak-to-peak position (m) over the window."""
P_PP = 20e3
"""At rest: largest peak-to-peak chamber pressure (Pa) over the window."""
VALVE_PP = 2.0
"""At rest: largest peak-to-peak valve command (V, of the 0..10 V span) over the window; a
settled loop holds its valves near the null (a few tens of mV)."""
PERIODIC_SHARE = 0.5
"""A sustained oscillation is periodic: at least this share of the detrended signal's power
lies at its dominant frequency and that frequency's harmonics (each within
``PERIODIC_BAND``).  The broadband jitter that sensor noise drives is not an oscillation."""
PERIODIC_BAND = 0.05
"""Half-width of the bands about the dominant frequency and its harmonics, as a share of the
dominant frequency (at least three bins of the window's spectrum)."""
HARMONICS = 3
"""Harmonics counted with the dominant frequency (a limit cycle is periodic, not a sine)."""
FORCED_BAND = 0.1
"""A tracking error within this share of the reference's frequency (or a multiple) is forced."""
MIN_CROSSINGS = 4
"""A sustained oscillation crosses its trend line at least this often over the window (two
periods): a single stick-slip step is not one."""
VALVE_COMMANDS = ("u_valve_a", "u_valve_b")
"""Judged below ``valves.VALVE_HF_CUTOFF`` (``valves.valve_actuation``): above it a command's
swing is chatter (reported as valve activity), not an oscillation of the loop."""
SIGNALS = (("contact force", ("f_contact",), 1.0, "N"), ("position", ("x",), 1e3, "mm"),
           ("chamber pressure", ("pa", "pb"), 1e-3, "kPa"), ("valve command", ("u_valve_a", "u_valve_b"), 1.0, "V"))
"""What can oscillate at rest: name, recorded columns (the larger of them counts), display
scale and unit."""


@dataclass
class Oscillation:
    """A sustained oscillation: which signal, its dominant frequency and its peak to peak."""

    signal: str
    frequency_Hz: float
    peak_to_peak: float
    unit: str
    scale: float = 1.0

    def text(self) -> str:
        f = f"{self.frequency_Hz:.3g} Hz" if math.isfinite(self.frequency_Hz) else "no clear frequency"
        amplitude = f"{self.peak_to_peak * self.scale:.3g} {self.unit}"
        return f"sustained oscillation of {self.signal} at {f}, {amplitude} peak to peak"


@dataclass
class Verdict:
    """The judgement of one run and the measures it rests on (SI units)."""

    stable: bool = True
    reasons: list = field(default_factory=list)
    oscillations: list = field(default_factory=list)
    criteria: str = ""
    """Which criteria were applied: "contact", "free motion", "pressure mode", or why the
    rest criteria were not ("not judged at rest: ...")."""
    window_s: Optional[list] = None
    tracking_error_max_m: float = math.nan
    position_pp_m: float = math.nan
    pressure_pp_Pa: float = math.nan
    contact_force_pp_N: float = math.nan
    valve_pp_V: float = math.nan
    force_error_N: float = math.nan
    """Steady actuator force minus k dx (dx from the piston's mean position), in contact."""
    k_dx_N: float = math.nan

    @property
    def instability(self) -> str:
        return "; ".join(self.reasons)

    @property
    def frequency_Hz(self) -> float:
        return self.oscillations[0].frequency_Hz if self.oscillations else math.nan

    def as_dict(self) -> dict:
        return {"criteria": self.criteria, "window_s": self.window_s if self.window_s else math.nan,
                "tracking_error_max_m": self.tracking_error_max_m, "position_pp_m": self.position_pp_m,
                "pressure_pp_Pa": self.pressure_pp_Pa, "contact_force_pp_N": self.contact_force_pp_N,
                "valve_pp_V": self.valve_pp_V, "force_error_N": self.force_error_N, "k_dx_N": self.k_dx_N,
                "oscillations": [{"signal": o.signal, "frequency_Hz": o.frequency_Hz,
                                  "peak_to_peak": o.peak_to_peak} for o in self.oscillations]}


def detrended(t, x) -> np.ndarray:
    """``x`` less its least-squares straight line over ``t`` (a drift or ramp is no oscillation)."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    if len(x) < 3 or np.ptp(t) == 0:
        return x - (np.mean(x) if len(x) else 0.0)
    slope, offset = np.polyfit(t - t[0], x, 1)
    return x - (offset + slope * (t - t[0]))


def dominant_frequency(t, x) -> float:
    """Frequency (Hz) of the largest peak of the detrended signal's spectrum (Hann window,
    zero-padded, peak refined by a parabola through the three bins); NaN for a flat signal."""
    t = np.asarray(t, dtype=float)
    y = detrended(t, x)
    if len(y) < 8 or not np.any(y):
        return math.nan
    dt = float(np.median(np.diff(t)))
    n_fft = 1 << int(math.ceil(math.log2(len(y) * 16)))
    spec = np.abs(np.fft.rfft(y * np.hanning(len(y)), n_fft))
    lowest = int(math.ceil(n_fft / len(y)))          # below one period per window: trend, not oscillation
    if lowest + 1 >= len(spec):
        return math.nan
    i = lowest + int(np.argmax(spec[lowest:-1]))
    a, b, c = spec[i - 1], spec[i], spec[i + 1]
    shift = float(np.clip(0.5 * (a - c) / (a - 2 * b + c), -0.5, 0.5)) if (a - 2 * b + c) != 0 else 0.0
    return float((i + shift) / (n_fft * dt))


def reference_stop(t, xd_dot, xd_ddot) -> float:
    """The time from which the reference stands still (xd' = xd'' = 0 to the end of ``t``);
    inf if it still moves at the end (a sine)."""
    t = np.asarray(t, dtype=float)
    moving = np.nonzero((np.asarray(xd_dot) != 0) | (np.asarray(xd_ddot) != 0))[0]
    if not len(moving):
        return float(t[0]) if len(t) else 0.0
    last = moving[-1]
    return math.inf if last + 1 >= len(t) else float(t[last + 1])


def rest_window(t_end: float, t_stop: float, length: float = WINDOW) -> Optional[tuple]:
    """(start, end) of the last ``length`` seconds if they lie wholly after the reference
    stopped at ``t_stop``, else None (the run ends too soon after the reference stops)."""
    start = max(t_stop, t_end - length)
    return (start, t_end) if t_end - start >= length - 1e-9 else None


def sustained(t, x, limit: float, trend=None) -> bool:
    """Whether ``x`` oscillates without decaying over ``t``: its detrended peak to peak exceeds
    ``limit`` over the whole window and over its second half, and it crosses its trend line
    at least ``MIN_CROSSINGS`` times (a decaying transient or a single step does not).
    ``trend``: ``detrended(t, x)`` where the caller has it already."""
    t = np.asarray(t, dtype=float)
    y = detrended(t, x) if trend is None else trend
    if len(y) < 8 or not np.ptp(y) > limit:
        return False
    late = t >= t[0] + 0.5 * (t[-1] - t[0])
    crossings = int(np.count_nonzero(np.diff(np.sign(y[y != 0])) != 0))
    if not (np.ptp(y[late]) > limit and crossings >= MIN_CROSSINGS and periodic_share(t, y) >= PERIODIC_SHARE):
        return False
    # at least MIN_CROSSINGS / 2 periods in the window: slower is a transient still settling
    return bool(dominant_frequency(t, y) * (t[-1] - t[0]) >= 0.5 * MIN_CROSSINGS)


def forced(t, error, reference) -> bool:
    """Whether a tracking ``error`` is the loop's response to a moving ``reference``: periodic at
    the reference's own frequency or one of its first ``HARMONICS`` multiples (within
    ``FORCED_BAND``).  That is a tracking error (how accurate the loop is: a friction the
    compensation does not know, say), not an oscillation of the loop."""
    t = np.asarray(t, dtype=float)
    if len(t) < 8 or not np.ptp(detrended(t, reference)) > 0.0:
        return False
    f_ref, f_err = dominant_frequency(t, reference), dominant_frequency(t, error)
    if not (math.isfinite(f_ref) and math.isfinite(f_err)) or periodic_share(t, detrended(t, error)) < PERIODIC_SHARE:
        return False
    return any(abs(f_err - h * f_ref) <= FORCED_BAND * h * f_ref for h in range(1, HARMONICS + 1))


def periodic_share(t, y) -> float:
    """Share (0..1) of the power of the (detrended) signal ``y`` at its dominant frequency and
    its first ``HARMONICS`` multiples, each within ``PERIODIC_BAND``: near 1 for a limit
    cycle, small for broadband noise."""
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    if len(y) < 8:
        return 0.0
    dt = (t[-1] - t[0]) / (len(t) - 1)
    power = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(len(y)))) ** 2
    freq = np.fft.rfftfreq(len(y), dt)
    total = float(power[1:].sum())
    if not total > 0.0:
        return 0.0
    f0 = float(freq[1 + int(np.argmax(power[1:]))])
    bins = freq[1] - freq[0]
    near = np.zeros(len(freq), dtype=bool)
    for h in range(1, HARMONICS + 1):
        near |= np.abs(freq - h * f0) <= max(PERIODIC_BAND * f0, 3.0 * bins)
    near[0] = False
    return float(power[near].sum() / total)


def _oscillation(name, t, signals, scale, unit) -> Oscillation:
    """The oscillation of the largest of ``signals``: its dominant frequency, and its peak to
    peak about the trend line fitted together with a sine of that frequency (a straight line
    alone, fitted to a non-whole number of periods, would tilt and widen it)."""
    t = np.asarray(t, dtype=float)
    best = max(signals, key=lambda x: np.ptp(detrended(t, x)))
    f = dominant_frequency(t, best)
    y = detrended(t, best)
    if math.isfinite(f):
        tau, w = t - t[0], 2 * np.pi * f
        basis = np.column_stack([np.ones_like(tau), tau, np.sin(w * tau), np.cos(w * tau)])
        (c, slope, _, _), *_ = np.linalg.lstsq(basis, np.asarray(best, dtype=float), rcond=None)
        y = np.asarray(best, dtype=float) - (c + slope * tau)
    return Oscillation(name, f, float(np.ptp(y)), unit, scale)


def judge(t, cols: dict, *, error: str = "", k: float = math.nan, wall: Optional[float] = None,
          reference_stop_s: float = math.inf, tracking_from: float = 0.0, pressure_mode: bool = False,
          force_law: bool = True) -> Verdict:
    """The verdict of one run from its time ``t`` and recorded ``cols`` (name -> array).

    ``error``: the run's error ("" if it completed); ``k``: the target stiffness; ``wall``:
    the wall's position (None: no wall); ``reference_stop_s``: when the reference stopped
    (:func:`reference_stop`); ``tracking_from``: start of the tracking-error window (the
    reference's start transient); ``pressure_mode``: judge failure, trip and saturation only;
    ``force_law``: the controller holds the actuator force at k dx (the load-cell-free law;
    False for the load-cell law (3)-(4), whose actuator force also carries the measured
    contact force, so the steady-force criterion does not apply)."""
    v = Verdict()
    t = np.asarray(t, dtype=float)
    cols = {name: np.asarray(x) for name, x in cols.items()}
    for name in VALVE_COMMANDS:      # judged on what moves the spool, not on sensor-noise chatter
        if name in cols:
            cols[name] = valve_actuation(t, cols[name])
    if error or len(t) < 2:
        v.stable, v.criteria = False, "failed"
        end = f" at t = {t[-1]:.4g} s" if len(t) else ""
        v.reasons.append(f"run failed{end}: {error}" if error else "run failed: no rows recorded")
        return v
    if "fault" in cols:
        trip = np.nonzero(np.asarray(cols["fault"]) > 0)[0]
        if len(trip):
            v.reasons.append(f"monitor trip (code {int(cols['fault'][trip[0]])}) at {t[trip[0]]:.2f} s")
    if "force_saturated" in cols and cols["force_saturated"][-1] != 0:
        side = "+x" if cols["force_saturated"][-1] > 0 else "-x"
        v.reasons.append(f"force saturation at the end: the force demand exceeds what the actuator gives in {side}")
    if pressure_mode:
        v.criteria = "pressure mode"
    else:
        _judge_motion(v, t, cols, k, wall, reference_stop_s, tracking_from, force_law)
    v.stable = not v.reasons
    return v


def _judge_motion(v: Verdict, t, cols, k, wall, t_stop, tracking_from, force_law: bool) -> None:
    t_end = float(t[-1])
    last = (t >= t_end - WINDOW) & (t >= tracking_from)
    touched = wall is not None and "f_contact" in cols and bool(np.any(cols["f_contact"][t >= t_end - WINDOW] > 0))
    if "x" in cols and "xd" in cols and last.sum() > 1:
        v.tracking_error_max_m = float(np.max(np.abs(cols["x"][last] - cols["xd"][last])))
    rest = rest_window(t_end, t_stop)
    before = len(v.reasons)
    if rest is not None:
        _judge_at_rest(v, t, cols, k, touched, rest, force_law)
    # a piston at rest off a reference that has stopped is the friction deadband (reported
    # as the steady position error), not a loop that fails to track
    held = rest is not None and "x" in cols and bool(np.ptp(cols["x"][t >= rest[0]]) <= X_PP)
    if not touched and not held and math.isfinite(v.tracking_error_max_m) and v.tracking_error_max_m > ERR_MAX \
            and not forced(t[last], cols["x"][last] - cols["xd"][last], cols["xd"][last]):
        text = f"tracking error {v.tracking_error_max_m * 1e3:.3g} mm at the end"
        if not any(o.signal == "position" for o in v.oscillations):
            osc = _oscillation("position (tracking error x - xd)", t[last], [cols["x"][last] - cols["xd"][last]],
                               1e3, "mm")
            v.oscillations.insert(0, osc)
            text += f": {osc.text()}"
        v.reasons.insert(before, text)
    kind = "contact" if touched else "free motion"
    if rest is not None:
        v.criteria = kind
    else:
        when = ("still moves at the end" if math.isinf(t_stop)
                else f"stops at {t_stop:.4g} s, less than {WINDOW:g} s before the end")
        v.criteria = f"{kind}: {'not judged at rest' if touched else 'tracking only'}; the reference {when}"


def _judge_at_rest(v: Verdict, t, cols, k, contact: bool, rest: tuple, force_law: bool) -> None:
    """The criteria that need the reference to have stopped: nothing oscillates, and in
    contact (``force_law``: the load-cell-free law) the steady actuator force is k dx."""
    sel = t >= rest[0]
    v.window_s = [float(rest[0]), float(rest[1])]
    ts = t[sel]
    trends: dict = {}

    def trend(c):
        """``detrended(ts, cols[c][sel])``, computed once per column."""
        if c not in trends:
            trends[c] = detrended(ts, cols[c][sel])
        return trends[c]

    def pp(names):
        return max(float(np.ptp(trend(c))) for c in names) if all(c in cols for c in names) else math.nan
    v.position_pp_m, v.pressure_pp_Pa, v.valve_pp_V = pp(("x",)), pp(("pa", "pb")), pp(("u_valve_a", "u_valve_b"))
    if contact:
        v.contact_force_pp_N = pp(("f_contact",))
        if "x" in cols and "xd" in cols and math.isfinite(k):
            v.k_dx_N = float(k * (cols["xd"][-1] - np.mean(cols["x"][sel])))
            if "f_act" in cols and force_law:
                v.force_error_N = float(np.mean(cols["f_act"][sel])) - v.k_dx_N
    limits = {"contact force": CONTACT_PP_ABS + CONTACT_PP_REL * abs(v.k_dx_N if math.isfinite(v.k_dx_N) else 0.0),
              "position": X_PP, "chamber pressure": P_PP, "valve command": VALVE_PP}
    measured = {"contact force": v.contact_force_pp_N, "position": v.position_pp_m,
                "chamber pressure": v.pressure_pp_Pa, "valve command": v.valve_pp_V}
    for name, names, scale, unit in SIGNALS:
        if math.isfinite(measured[name]) and any(sustained(ts, cols[c][sel], limits[name], trend(c)) for c in names):
            osc = _oscillation(name, ts, [cols[c][sel] for c in names], scale, unit)
            v.oscillations.append(osc)
            v.reasons.append(osc.text())
    if contact and "f_contact" in cols:
        lost = float(np.mean(cols["f_contact"][sel] <= 0.0))
        if lost > 0.0:
            v.reasons.append(f"contact lost at rest: no contact force in {100 * lost:.3g} % of the last "
                             f"{rest[1] - rest[0]:.3g} s")
    if math.isfinite(v.force_error_N) and abs(v.force_error_N) > FORCE_ABS + FORCE_REL * abs(v.k_dx_N):
        v.reasons.append(f"steady actuator force {v.force_error_N:+.1f} N off k dx = {v.k_dx_N:.1f} N")
