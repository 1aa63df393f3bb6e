"""The discrete-time controller: filters, outer loop, two inner loops, one sample at a time.

Timing: at each sample instant t_k = k Ts (counted from the start) the controller
reads its inputs, computes and writes its outputs at once (the computation time of a
PC is negligible against the 1 ms period), and holds them until t_k+1.  So its
outputs depend directly on its inputs (direct feedthrough), while the plant's sensor
outputs depend on its states only: no algebraic loop.  ``output_at`` computes the
sample of the current instant on demand (and recomputes it if the inputs of that
instant change); ``advance`` runs the samples of a communication step, first redoing
the current instant's sample if its inputs changed after the outputs were read.  So
each measurement enters the controller's state exactly once, whatever the master's
order: with a Jacobi master (every output read before any input is set, e.g. Ecos),
the plant gets the valve commands of the previous instant's measurements, a clean
one-sample delay.

The communication step need not be a multiple of the sample period: sample instants
inside a step use the inputs the master set at its start (held, as FMI co-simulation
holds inputs), and at a communication point between sample instants the outputs are
those of the last sample.  A communication point within ``GRID_TOL`` sample periods of
a sample instant counts as that instant.
"""
from __future__ import annotations

import math

from ..conventions import opening_to_volts, VALVE_CENTRE_VOLTS
from ..cylinder import Cylinder
from ..gas import OrificeFlow
from ..limits import check_samples
from .filters import DifferentiatingFilter
from .monitor import MeasurementMonitor
from .impedance_loop import (clamp_demands, friction_compensation, impedance_force,
                             loadcell_impedance_force, pressure_split)
from .pressure_loop import SlidingModePressureLoop
from .spool_compensation import SpoolCompensator
from .variables import CONTROLLER_VARIABLES, MODES, check_combination

IMPEDANCE, PRESSURE, IMPEDANCE_LOADCELL = (MODES.index(m) + 1 for m in MODES)
GRID_TOL = 1e-6
"""Fraction of a sample period within which a communication point is a sample instant."""
TUNABLE = tuple(v.name for v in CONTROLLER_VARIABLES
                if v.causality == "parameter" and v.fmi_variability == "tunable")


def _same(a: dict, b: dict) -> bool:
    """Equal inputs, NaN equal to NaN (a failed sensor's reading repeated is no change)."""
    return a.keys() == b.keys() and all(x == b[k] or (x != x and b[k] != b[k]) for k, x in a.items())


class ImpedanceController:
    """Zhu & Barth's pneumatic impedance controller for one parameter set."""

    def __init__(self, params: dict | None = None):
        self.params = CONTROLLER_VARIABLES.checked(params or {}, "parameter")
        p = self.params
        check_combination(p)
        self.mode = p["mode"]
        self.delayed = bool(p["computational_delay"])
        self.ts = p["sample_period"]
        self.cyl = Cylinder(p["bore"], p["rod_diameter"], p["stroke"],
                            p["dead_volume_a"], p["dead_volume_b"])
        if self.cyl.area_b <= 0.0:
            raise ValueError(f"rod_diameter = {p['rod_diameter']:g} m must be smaller than "
                             f"bore = {p['bore']:g} m")
        self.flow = OrificeFlow(p["kappa"], p["gas_r"], p["gas_temperature"], p["flow_linear_ratio"])
        rt = p["gas_r"] * p["gas_temperature"]
        self.loops = [SlidingModePressureLoop(
            self.flow, p["p_supply"], p["p_atm"], rt, p["r_poly"], p["lam"], p["K"],
            p["boundary_layer"], p["valve_area_max"], self.ts, p["demand_rate_cutoff"])
            for _ in range(2)]
        self.compensators = ([SpoolCompensator(p["valve_frequency_est"], p["valve_damping_est"],
                                               p["valve_compensation_frequency"], self.ts)
                              for _ in range(2)] if p["valve_compensation"] else [])
        self.monitor = MeasurementMonitor(p)
        # inputs the monitor judges: the FMU takes any value of them (a failed sensor), with
        # a warning, instead of refusing it, so that the controller reaches its safe state
        self.watched_inputs = ("x_meas", "pa_meas", "pb_meas") if self.monitor.on else ()
        self.messages = []          # warnings for the host's log, drained by the FMU adapter
        self.velocity = DifferentiatingFilter(p["velocity_cutoff"], self.ts)
        self.acceleration = DifferentiatingFilter(p["acceleration_cutoff"], self.ts)
        self.calculated = {}
        self.n_samples = 0
        self._phase = 0.0           # time since the last sample instant, 0 on an instant
        self._sampled_now = False   # the sample of the current instant is done
        self._before_sample = None  # state before it, to redo it if the inputs change
        self._sample_inputs = None  # the inputs it was computed from
        self._pending = None        # computational_delay: outputs waiting for the next instant
        self.outputs = {"u_valve_a": VALVE_CENTRE_VOLTS, "u_valve_b": VALVE_CENTRE_VOLTS,
                        "fd": 0.0, "pad": 0.0, "pbd": 0.0, "v_est": 0.0, "a_est": 0.0,
                        "s_a": 0.0, "s_b": 0.0, "fault": 0}

    def sample(self, u: dict) -> dict:
        """One sample period with inputs ``u`` (names of ``CONTROLLER_VARIABLES``)."""
        p, cyl = self.params, self.cyl
        if self.monitor.fault or self.monitor.check(u):
            return self._safe_state()
        x = u["x_meas"]
        v = self.velocity.update(x)
        a = self.acceleration.update(v)
        if self.mode == PRESSURE:
            pad, pbd = u["pa_demand"], u["pb_demand"]
        else:
            ff = friction_compensation(u["xd_dot"], p["fc_pos_est"], p["fc_neg_est"])
            if self.mode == IMPEDANCE:
                fd = impedance_force(x, v, a, u["xd"], u["xd_dot"], u["xd_ddot"], p["m"], p["b"],
                                     p["k"], p["mass_est"], p["viscous_est"], ff)
            else:
                fd = loadcell_impedance_force(x, v, u["xd"], u["xd_dot"], u["xd_ddot"],
                                              -u["f_loadcell"], p["m"], p["b"], p["k"],
                                              p["mass_est"], p["viscous_est"], ff)
            pad, pbd = pressure_split(fd, p["psum"], cyl, p["p_atm"])
        pad, pbd = clamp_demands(pad, pbd, p["p_atm"], p["p_supply"])
        if self.monitor.check_tracking((u["pa_meas"], u["pb_meas"]), (pad, pbd)):
            return self._safe_state()
        va, vb = cyl.volumes(x)
        area_a = self.loops[0].update(u["pa_meas"], pad, va, cyl.area_a * v)
        area_b = self.loops[1].update(u["pb_meas"], pbd, vb, -cyl.area_b * v)
        amax = p["valve_area_max"]
        z_a, z_b = area_a / amax, area_b / amax
        if self.compensators:
            z_a = self.compensators[0].update(z_a)
            z_b = self.compensators[1].update(z_b)
        self.n_samples += 1
        self.outputs = {
            "u_valve_a": opening_to_volts(z_a), "u_valve_b": opening_to_volts(z_b),
            "fd": cyl.force(pad, pbd, p["p_atm"]), "pad": pad, "pbd": pbd, "v_est": v, "a_est": a,
            "s_a": self.loops[0].s, "s_b": self.loops[1].s, "fault": 0}
        return self.outputs

    def _safe_state(self) -> dict:
        """The monitor tripped: both valves to the closed centre, reported once."""
        if not self.outputs["fault"]:
            self.messages.append(self.monitor.message)
        self.n_samples += 1
        self.outputs = dict(self.outputs, u_valve_a=VALVE_CENTRE_VOLTS, u_valve_b=VALVE_CENTRE_VOLTS,
                            fault=self.monitor.fault)
        return self.outputs

    def output_at(self, u: dict) -> dict:
        """Outputs at the current instant: on a sample instant, those of its sample computed
        from inputs ``u`` (with ``computational_delay``: the previous sample's, whatever
        ``u``); between instants, the last sample's."""
        if self.delayed or self._phase != 0.0:
            return self.outputs
        if self._sampled_now:
            if _same(u, self._sample_inputs):
                return self.outputs
            state, n_messages = self._before_sample
            tuned = {n: self.params[n] for n in TUNABLE}   # a retune since then stays
            self.set_state(state)
            self.params.update(tuned)
            del self.messages[n_messages:]        # the redone sample reports for itself
        self._before_sample = self.get_state(), len(self.messages)
        self.sample(u)
        self._sampled_now, self._sample_inputs = True, dict(u)
        return self.outputs

    def _run_sample(self, u: dict) -> None:
        """One sample; with ``computational_delay`` its outputs wait (``_pending``) until the
        next sample instant."""
        if not self.delayed:
            self.sample(u)
            return
        shown = self.outputs
        self.sample(u)
        self._pending, self.outputs = self.outputs, shown

    def _publish(self) -> None:
        """At a sample instant: the delayed outputs of the sample before it appear."""
        if self._pending is not None:
            self.outputs, self._pending = self._pending, None

    def advance(self, h: float, u: dict) -> None:
        """Run the samples of the communication step [t, t+h) with held inputs ``u``."""
        if not h > 0.0:
            raise ValueError(f"communication step {h!r} s must be positive")
        check_samples(h, self.ts, self._phase)   # bounded work per call, refused before any change
        if self._phase == 0.0:                    # t is a sample instant
            if self._sampled_now and not _same(u, self._sample_inputs):
                self.output_at(u)                 # its inputs changed after its outputs were read
            if not self._sampled_now:
                self._run_sample(u)
        end = (self._phase + h) / self.ts         # the step's end, in periods after the last instant
        whole = round(end)
        on_instant = whole >= 1 and abs(end - whole) <= GRID_TOL
        last = whole if on_instant else math.floor(end)
        for _ in range(last - 1 if on_instant else last):   # the instants strictly inside the step
            self._publish()
            self._run_sample(u)
        if on_instant:
            self._publish()
        self._phase = 0.0 if on_instant else (end - last) * self.ts
        self._sampled_now, self._before_sample, self._sample_inputs = False, None, None

    feedthrough = output_at

    def retune(self, name: str, value) -> None:
        """Change a tunable parameter between samples."""
        if name not in TUNABLE:
            raise KeyError(f"{name} is not tunable; tunable: {', '.join(TUNABLE)}")
        self.params[name] = CONTROLLER_VARIABLES[name].check(value)

    def get_state(self) -> dict:
        return {"loops": [lp.get_state() for lp in self.loops], "monitor": self.monitor.get_state(),
                "compensators": [c.get_state() for c in self.compensators],
                "velocity": self.velocity.get_state(), "acceleration": self.acceleration.get_state(),
                "n_samples": self.n_samples, "phase": self._phase, "outputs": dict(self.outputs),
                "pending": None if self._pending is None else dict(self._pending),
                "tunable": {n: self.params[n] for n in TUNABLE},
                "sampled_now": self._sampled_now, "before_sample": self._before_sample,
                "sample_inputs": self._sample_inputs}

    def set_state(self, s: dict) -> None:
        for lp, st in zip(self.loops, s["loops"]):
            lp.set_state(st)
        self.monitor.set_state(s["monitor"])
        for c, st in zip(self.compensators, s["compensators"]):
            c.set_state(st)
        self.velocity.set_state(s["velocity"])
        self.acceleration.set_state(s["acceleration"])
        self.n_samples, self._phase = s["n_samples"], s["phase"]
        pending = s.get("pending")
        self._pending = None if pending is None else dict(pending)
        self.outputs = dict(s["outputs"])
        self.params.update(s["tunable"])
        self._sampled_now, self._before_sample = s.get("sampled_now", False), s.get("before_sample")
        self._sample_inputs = s.get("sample_inputs")
