"""What the command line shows while it works: progress (n/N, elapsed time), the FMUs'
messages as they come, a run's headline figures in words."""
from __future__ import annotations

import math
import re
import sys
import time

from .paper.metrics import SETTLING_BAND, STEADY_KEYS, STEADY_WINDOW

CONTACT_KEYS = ("contact_time_s", "peak_contact_force_N", "k_times_dx_N", "target_contact_force_N")
"""Figures of a run with a wall that it may not have (no contact, a reference that ends before
the wall): shown as "none", as they are null in the JSON."""


class Progress:
    """n/N and elapsed time on stderr: a bar redrawn in place on a terminal, one line per
    item otherwise (logs)."""

    def __init__(self, label: str, total: int, stream=None):
        self.label, self.total, self.stream = label, max(int(total), 1), stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.t0 = time.perf_counter()
        self.done = 0

    def __call__(self, n: int, what: str = "") -> None:
        self.done = n
        elapsed = time.perf_counter() - self.t0
        if self.tty:
            width = 30
            fill = int(width * min(n, self.total) / self.total)
            self.stream.write(f"\r{self.label} [{'#' * fill}{'.' * (width - fill)}] {n}/{self.total} "
                              f"{elapsed:6.1f} s {what[:40]:40s}")
            if n >= self.total:
                self.stream.write("\n")
        else:
            self.stream.write(f"{self.label} {n}/{self.total} {elapsed:.1f} s {what}\n")
        self.stream.flush()


def run_progress(label: str):
    """The master's progress(i, n) as a bar, on a terminal only (a single run is short)."""
    if not sys.stderr.isatty():
        return None
    bar = Progress(label, 100)
    return lambda i, n: bar(int(100 * i / max(n, 1)))


_NUMBER = re.compile(r"[-+]?(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?")
_TIME = re.compile(r"\bt = ([-+]?\d+\.?\d*(?:[eE][-+]?\d+)?) s\b")


class LogPrinter:
    """A master ``log`` callback: FMU warnings and errors to stderr as they come.  A message
    that repeats one already shown but for its numbers (the same discard at another time, the
    same warning of another value) is counted, not reprinted; ``close`` then prints, for each,
    one line with the count and the time of the last (the ``t = ... s`` it names).  An error
    after an interrupt (Ctrl-C, SIGTERM) is the interrupt's doing, not the FMU's: not shown
    (the command's last line says the run was interrupted)."""

    def __init__(self, stream=None):
        self.stream = stream or sys.stderr
        self.repeats: dict = {}          # (instance, status, message with # for numbers) -> [count, last t]

    def __call__(self, instance, status, category, message):
        if status == "ok":
            return
        from .cosim.results import interrupted
        if status in ("error", "fatal") and interrupted():
            return
        key = (instance, status, _NUMBER.sub("#", message))
        t = _TIME.search(message)
        if key in self.repeats:
            seen = self.repeats[key]
            seen[0] += 1
            seen[1] = t.group(1) if t else seen[1]
            return
        self.repeats[key] = [0, t.group(1) if t else None]
        self.stream.write(f"{instance}: {status}: {message}\n")
        self.stream.flush()

    def close(self) -> None:
        """One line for each message that repeated: how often more, and when last."""
        for (instance, status, _), (n, last) in self.repeats.items():
            if n:
                when = f", the last at t = {last} s" if last is not None else ""
                self.stream.write(f"{instance}: {status}: the same message {n} more time{'s' if n > 1 else ''}"
                                  f" but for its numbers{when}\n")
        self.repeats.clear()
        self.stream.flush()


def log_printer(stream=None) -> LogPrinter:
    return LogPrinter(stream)


def retries_text(retries: list) -> list:
    """The lines a run prints for its steps redone after fmi2Discard: the first retry, then
    one line with how many more, over how many steps, the most sub-steps and the last time."""
    if not retries:
        return []
    t, fmu, n = retries[0]
    lines = [f"  retried the step at t = {t:.6g} s with {fmu} in {n} sub-steps after fmi2Discard"]
    rest = retries[1:]
    if rest:
        steps = len({r[0] for r in retries})
        lines.append(f"  ... and {len(rest)} more retr{'ies' if len(rest) > 1 else 'y'}: {len(retries)} in all over "
                     f"{steps} step{'s' if steps > 1 else ''}, up to {max(r[2] for r in retries)} sub-steps, the last "
                     f"at t = {rest[-1][0]:.6g} s (every one in the JSON under retries)")
    return lines


SUMMARY_LINES = (
    ("tracking_rms_m", "tracking error, RMS", 1e3, "mm"),
    ("tracking_max_m", "tracking error, max", 1e3, "mm"),
    ("pressure_rms_error_Pa", "pressure error of chamber a, RMS", 1e-3, "kPa"),
    ("phase_lag_deg", "phase lag of chamber a", 1, "deg"),
    ("amplitude_ratio", "amplitude ratio of chamber a", 1, ""),
    ("pb_rms_error_Pa", "pressure error of chamber b, RMS", 1e-3, "kPa"),
    ("contact_time_s", "first contact at", 1, "s"),
    ("peak_contact_force_N", "peak contact force", 1, "N"),
    ("steady_contact_force_N", "steady contact force", 1, "N"),
    ("steady_actuator_force_N", "steady actuator force", 1, "N"),
    ("k_times_dx_N", "k dx (ramp end - wall)", 1, "N"),
    ("target_contact_force_N", "target: k dx, the wall in series", 1, "N"),
    ("steady_force_error_N", "steady contact force - target", 1, "N"),
    ("steady_position_error_m", "steady position error x - xd", 1e3, "mm"),
    ("settling_time_s", f"contact force settles within {SETTLING_BAND:g} N after", 1, "s"),
    ("max_chamber_pressure_Pa", "highest chamber pressure", 1e-3, "kPa"),
    ("valve_hf_rms_V", "valve commands above 50 Hz, RMS (larger)", 1, "V"),
    ("valve_at_limit_fraction", "valve commands at 0 V or 10 V", 100, "% of samples"),
)
"""Summary key, label, scale, unit of each headline line (a key the run has not is left out)."""


def _missing(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v))


def print_summary(summary: dict, stream=None) -> None:
    """The headline figures; the steady ones a run could not have (the reference had not
    stopped long enough before the end, or the run is unstable) say "none"."""
    stream = stream or sys.stdout
    if "tracking_window_s" in summary:
        w = summary["tracking_window_s"]
        if isinstance(w, (list, tuple)) and w[1] > w[0]:
            stream.write(f"  tracking window {w[0]:.3f} .. {w[1]:.3f} s (after the start transient, before contact)\n")
        else:
            contact = summary.get("contact_time_s")
            until = summary.get("tracking_from_s", math.nan)
            end = (f"first contact at {contact:.3f} s" if isinstance(contact, float) and math.isfinite(contact)
                   else f"the run ends at {summary.get('simulated_s', math.nan):.3f} s")
            stream.write(f"  no tracking window: {end}, before the start transient is over ({until:.3f} s)\n")
    if "steady_window_s" in summary:
        w = summary["steady_window_s"]
        if isinstance(w, (list, tuple)):
            stream.write(f"  steady window {w[0]:.3f} .. {w[1]:.3f} s (the reference has stopped)\n")
        elif summary.get("stable", True):
            stream.write(f"  no steady window: the reference stops less than {STEADY_WINDOW:g} s before the end, "
                         "or never\n")
        else:
            stream.write("  no steady values: the run is unstable\n")
    for key, label, scale, unit in SUMMARY_LINES:
        if key not in summary:
            continue
        v = summary[key]
        if not _missing(v):
            stream.write(f"  {label:42s} {v * scale:10.4g} {unit}\n")
        elif key in STEADY_KEYS or key in CONTACT_KEYS:
            stream.write(f"  {label:42s} {'none':>10s}\n")
    if "stable" in summary:
        stream.write(f"  stable: {'true' if summary['stable'] else 'false'}"
                     + (f" ({summary['instability']})" if summary.get("instability") else "") + "\n")
    if summary.get("fault_code"):
        from .paper.safe_state import SAFE_STATE
        stream.write(f"  controller in its safe state since {summary['trip_time_s']:.4f} s, {SAFE_STATE} "
                     f"(monitor code {summary['fault_code']}: {fault_name(summary['fault_code'])})\n")


def fault_name(code: int) -> str:
    from .paper.safe_state import FAULT_NAMES
    return FAULT_NAMES.get(int(code), f"code {code}")
