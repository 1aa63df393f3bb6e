"""The friction deadband: how far from its target the load-cell-free controller comes to rest,
and whether dither or a friction observer narrows that without making the valves chatter.

    python -m harness.studies.deadband [--quick]

Plant and controller (the plain-Python models, no FMI) are coupled sample by sample at
1 ms, as any master couples the FMUs with the controller's default timing.  Three cases:

- ``step up`` / ``step down``: free space (no wall), a 50 mm step between 50 and 100 mm
  (a ramp at 0.5 m/s, 100 ms), held 1.6 s; the figure is the steady position error x - xd;
- ``contact``: the Figs. 6-8 scenario (``CONTACT``, the Fig. 7 set): ramp onto the wall at
  55.6 mm to 60 mm, held; the figure is the steady contact force minus the target's
  (``target_contact_force_N``: the target spring and the wall in series).

Steady values are ``harness.paper.metrics.summarise``'s (last 0.5 s, only for a run its
verdict calls stable); valve activity is ``valve_hf_rms`` (V RMS above 50 Hz, the larger
valve) and ``valve_at_limit_fraction`` of the commands the plant gets.  The quiet-valve
bound is ``HF_BOUND`` V and ``LIMIT_BOUND`` of the samples.

Friction: the plant's Coulomb friction and the controller's compensation (``fc_pos_est``,
``fc_neg_est``) as multiples of their declared defaults (3 N / 8 N, breakaway 1.3 times):
none and none, the default told the truth, twice the default told the default.

Remedies, each applied from outside the law (the law itself is unchanged):

- ``dither``: a square or sine wave of amplitude A (V) and frequency f added to valve a's
  command and taken from valve b's (in anti-phase: a force dither; in phase the two
  chambers' pressures would rise and fall together and the piston would hardly feel it),
  clipped to the valve's 0..10 V;
- ``adaptive``: the Coulomb compensation adapted while the reference moves: at each sample
  a share ``ADAPT_RATE`` Ts of the motion loop's integral force is moved into ``fc_pos_est``
  (xd' > 0) or ``fc_neg_est`` (xd' < 0), the integral reduced by as much (the force is
  continuous), the estimate kept >= 0;
- ``pulse``: a stiction-breaking force pulse: with the reference at rest for
  ``PULSE_WAIT`` s and the piston still (|v_est| < ``PULSE_STILL``), every
  ``PULSE_PERIOD`` s a force of the plant's breakaway estimate (1.3 fc_*_est) for
  ``PULSE_WIDTH`` s toward xd, added to the motion loop's force.
"""
from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace

import numpy as np

from ..cosim.master import Result
from ..paper.metrics import STEADY_WINDOW, summarise
from ..paper.scenarios import CONTACT

HF_BOUND, LIMIT_BOUND = 0.5, 0.02
"""The quiet-valve bound: valve command above 50 Hz at most 0.5 V RMS, at a valve limit on
less than 2 % of the samples."""
STEP = 1e-3
STEP_LOW, STEP_HIGH, STEP_SPEED, STEP_START, STEP_DURATION = 0.050, 0.100, 0.5, 0.3, 2.0
"""Free-space steps: between 50 and 100 mm, at 0.5 m/s from 0.3 s, 2 s in all."""
ADAPT_RATE = 2.0
"""1/s: how fast the adaptive compensation takes the motion loop's integral force over."""
PULSE_WAIT, PULSE_STILL, PULSE_PERIOD, PULSE_WIDTH, PULSE_RATIO = 0.2, 1e-3, 0.1, 0.01, 1.3
"""Stiction-breaking pulse: reference at rest this long (s), piston slower than this (m/s),
one pulse per period (s) of this width (s), of this multiple of the Coulomb estimate."""
RECORDED = ("x", "f_contact", "f_act", "pa", "pb")
"""Plant outputs the run records (with xd, the valve commands, fault, force_saturated)."""


@dataclass(frozen=True)
class Remedy:
    """What the study adds to the law: nothing, a dither, the adaptive compensation or a pulse."""

    kind: str = "none"
    amplitude: float = 0.0
    """Dither amplitude (V, peak)."""
    frequency: float = 0.0
    """Dither frequency (Hz)."""
    wave: str = "square"

    @property
    def label(self) -> str:
        if self.kind == "dither":
            return f"dither {self.wave} {self.amplitude:g} V {self.frequency:g} Hz"
        return self.kind

    def dither(self, t: float) -> float:
        """The dither's value at ``t`` (V); a square wave's halves fall on whole samples where
        the period is an even number of samples."""
        if self.kind != "dither":
            return 0.0
        phase = (t * self.frequency + 1e-9) % 1.0
        if self.wave == "square":
            return self.amplitude if phase < 0.5 else -self.amplitude
        return self.amplitude * math.sin(2.0 * math.pi * phase)

    def injected_rms(self) -> float:
        """RMS of the dither itself (V)."""
        if self.kind != "dither":
            return 0.0
        return self.amplitude if self.wave == "square" else self.amplitude / math.sqrt(2.0)


NONE = Remedy()
DITHERS = tuple(Remedy("dither", a, f, "square") for a in (0.1, 0.25, 0.5) for f in (100.0, 250.0)) + (
    Remedy("dither", 0.5, 50.0, "square"), Remedy("dither", 0.5, 100.0, "sine"), Remedy("dither", 0.5, 250.0, "sine"))
REMEDIES = (NONE,) + DITHERS + (Remedy("adaptive"), Remedy("pulse"))
BEYOND = tuple(Remedy("dither", a, f, "square") for f in (50.0, 100.0) for a in (1.0, 2.0, 4.0))
"""Dithers beyond the valve bound, to see how much a dither would take: default friction,
no noise (full study only)."""
QUICK_REMEDIES = (NONE, Remedy("dither", 0.5, 100.0, "square"), Remedy("adaptive"))
FRICTIONS = ((0.0, 0.0), (1.0, 1.0), (2.0, 1.0))
"""(plant Coulomb friction, controller's compensation) as multiples of the defaults."""
CASES = ("step up", "step down", "contact")


def scenario(case: str, friction=(1.0, 1.0), noise: bool = False):
    """The case's scenario with the friction and sensor-noise settings."""
    from .envelope import friction_settings
    settings = {k.partition(".")[2]: v for k, v in friction_settings(*friction).items()}
    plant = {k: v for k, v in settings.items() if k.startswith("coulomb")}
    controller = {k: v for k, v in settings.items() if k.startswith("fc_")}
    plant.update(noise_on=noise, quantization_on=noise)
    if case == "contact":
        return CONTACT.with_settings(plant=plant, controller=controller)
    start, end = (STEP_LOW, STEP_HIGH) if case == "step up" else (STEP_HIGH, STEP_LOW)
    plant["wall_on"] = False
    sc = CONTACT.with_settings(plant=plant, controller=controller,
                               reference={"x_start": start, "x_end": end, "speed": STEP_SPEED,
                                          "t_start": STEP_START})
    return replace(sc, name=case, duration=STEP_DURATION)


def run(sc, remedy: Remedy = NONE, step: float = STEP) -> Result:
    """The closed loop of ``sc`` with ``remedy``, recorded at every step."""
    from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
    from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
    plant = PlantSimulator(sc.plant_parameters())
    ctrl = ImpedanceController(sc.controller_parameters())
    source = sc.source()
    n = int(round(sc.duration / step))
    t = np.arange(n + 1) * step
    rec = {name: np.empty(n + 1) for name in RECORDED + ("xd", "u_valve_a", "u_valve_b", "fault", "force_saturated")}
    p, motion = ctrl.params, ctrl.motion
    at_rest_since = 0.0
    for i in range(n + 1):
        ti = i * step
        o, s = plant.outputs, source(ti)
        u = dict(s, x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"], f_loadcell=o["f_loadcell"])
        c = ctrl.output_at(u)
        d = remedy.dither(ti)
        ua = min(10.0, max(0.0, c["u_valve_a"] + d))
        ub = min(10.0, max(0.0, c["u_valve_b"] - d))
        for name in RECORDED:
            rec[name][i] = o[name]
        rec["xd"][i], rec["u_valve_a"][i], rec["u_valve_b"][i] = s["xd"], ua, ub
        rec["fault"][i], rec["force_saturated"][i] = c["fault"], c["force_saturated"]
        if i == n:
            break
        plant.advance(step, {"u_valve_a": ua, "u_valve_b": ub, "f_ext": 0.0})
        pulse = 0.0
        if s["xd_dot"] != 0.0:
            at_rest_since = ti + step
        elif (remedy.kind == "pulse" and ti - at_rest_since >= PULSE_WAIT and abs(c["v_est"]) < PULSE_STILL
              and (ti - at_rest_since) % PULSE_PERIOD < PULSE_WIDTH - 1e-9):
            gap = s["xd"] - o["x_meas"]
            pulse = PULSE_RATIO * (p["fc_pos_est"] if gap > 0 else -p["fc_neg_est"]) if gap else 0.0
        shift = pulse / motion.ki if motion.ki else 0.0
        motion.integral += shift                 # the pulse, for this sample only
        ctrl.advance(step, u)
        motion.integral -= shift
        if remedy.kind == "adaptive" and s["xd_dot"] != 0.0:
            moved = ADAPT_RATE * step * motion.ki * motion.integral     # N of integral force taken over
            name, sign = ("fc_pos_est", 1.0) if s["xd_dot"] > 0 else ("fc_neg_est", -1.0)
            moved = max(moved, -sign * p[name]) if sign > 0 else min(moved, p[name])   # estimate >= 0
            p[name] += sign * moved
            motion.integral -= moved / motion.ki
    return Result(t, rec, {})


def measure(case: str, friction, noise: bool, remedy: Remedy) -> dict:
    """One row: the case's steady error against its target and the valve activity.  The
    steady values are the means over the last ``STEADY_WINDOW`` s (the reference has stopped
    by then), as ``summarise`` takes them, but given whatever the verdict: a dither is a
    sustained oscillation by design; ``verdict`` says whether the run is stable, or why not."""
    sc = scenario(case, friction, noise)
    result = run(sc, remedy)
    s = summarise(sc, result)
    t, cols = result.time, result.columns
    sel = t >= t[-1] - STEADY_WINDOW
    k = float(sc.merged("controller")["k"])
    plant = sc.merged("plant")
    contact = case == "contact"
    row = {"case": case, "friction": friction, "noise": noise, "remedy": remedy.label, "kind": remedy.kind,
           "injected_rms_V": remedy.injected_rms(), "k": k,
           "verdict": "stable" if s["stable"] else s["instability"],
           "breakaway_pos_N": plant["breakaway_ratio"] * plant["coulomb_friction_pos"],
           "breakaway_neg_N": plant["breakaway_ratio"] * plant["coulomb_friction_neg"],
           "position_error_m": math.nan if contact else float(np.mean(cols["x"][sel] - cols["xd"][sel])),
           "force_error_N": (float(np.mean(cols["f_contact"][sel])) - s["target_contact_force_N"]
                             if contact else math.nan),
           "target_N": s["target_contact_force_N"] if contact else math.nan,
           "position_pp_m": float(np.ptp(cols["x"][sel])),
           "valve_hf_rms_V": s["valve_hf_rms_V"], "valve_at_limit_fraction": s["valve_at_limit_fraction"]}
    row["quiet"] = row["valve_hf_rms_V"] <= HF_BOUND and row["valve_at_limit_fraction"] < LIMIT_BOUND
    return row


def error_of(row: dict) -> float:
    """The row's deadband figure: position error (m) in free space, force error (N) in contact."""
    return row["force_error_N"] if row["case"] == "contact" else row["position_error_m"]


def study(quick: bool = False, progress=None) -> list:
    """The table's rows.  Quick: no noise except for the default friction, the remedies of
    ``QUICK_REMEDIES``; in full, every remedy at every friction with noise off and on, and
    the dithers beyond the bound (``BEYOND``) at the default friction without noise."""
    remedies = QUICK_REMEDIES if quick else REMEDIES
    rows = []
    for friction in FRICTIONS:
        for noise in ((False, True) if not quick or friction == (1.0, 1.0) else (False,)):
            extra = BEYOND if not quick and friction == (1.0, 1.0) and not noise else ()
            for remedy in remedies + extra:
                for case in CASES:
                    rows.append(measure(case, friction, noise, remedy))
                    if progress:
                        progress(rows[-1])
    return rows


def _fmt(row: dict, key: str, scale=1.0) -> str:
    """The figure, marked * where the run's verdict is not stable (for a dither: its own
    sustained oscillation, which the verdict sees as one)."""
    v = row[key]
    return ("n/a" if not math.isfinite(v) else f"{v * scale:+.2f}") + ("" if row["verdict"] == "stable" else "*")


def table(rows: list) -> str:
    """The rows as a plain-text table: per friction, noise and remedy, the three cases."""
    head = (f"{'friction':>9} {'noise':>5}  {'remedy':<28} {'up dx mm':>9} {'down dx mm':>10} "
            f"{'contact dF N':>12}  {'HF V max':>8} {'limit % max':>11}  quiet")
    lines = [head, "-" * len(head)]
    groups = {}
    for r in rows:
        groups.setdefault((r["friction"], r["noise"], r["remedy"]), {})[r["case"]] = r
    for (friction, noise, remedy), by_case in groups.items():
        cells = [_fmt(by_case[c], "position_error_m", 1e3) if c in by_case else "-" for c in CASES[:2]]
        contact = _fmt(by_case["contact"], "force_error_N") if "contact" in by_case else "-"
        hf = max(r["valve_hf_rms_V"] for r in by_case.values())
        lim = max(r["valve_at_limit_fraction"] for r in by_case.values())
        quiet = "yes" if all(r["quiet"] for r in by_case.values()) else "no"
        lines.append(f"{friction[0]:g}/{friction[1]:g}".rjust(9) + f" {'on' if noise else 'off':>5}  {remedy:<28} "
                     f"{cells[0]:>9} {cells[1]:>10} {contact:>12}  {hf:8.3f} {100 * lim:11.2f}  {quiet}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m harness.studies.deadband", description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer remedies, noise only at the default friction")
    args = ap.parse_args(argv)
    rows = study(args.quick)
    print("friction: plant Coulomb friction / controller's compensation, multiples of 3 N (+x) and 8 N (-x);")
    print("dx = steady x - xd (free-space 50 mm steps), dF = steady contact force - target (Fig. 7 contact);")
    print(f"quiet: every case within {HF_BOUND:g} V RMS above 50 Hz and < {100 * LIMIT_BOUND:g} % at a valve limit;")
    print("*: the run's verdict is not stable (a sustained oscillation: for a dither, often its own)")
    print(table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
