"""The discrete-time controller: filters, outer loop, two inner loops, one sample at a time.

Timing.  Samples fall on the grid t_k = k Ts counted from the start, whatever the
communication step: sample instants inside a step use the inputs the master set at its
start (held, as FMI co-simulation holds inputs); at a communication point between
instants the outputs are those of the last sample.  A communication point within
``GRID_TOL`` sample periods of an instant counts as that instant.

- ``computational_delay`` (default): the sample of t_k is computed in the doStep that
  starts at t_k, from the inputs set at t_k, and its valve commands appear at t_k+1, as
  on a rig (A/D, computation, D/A take the sample period).  The outputs at a
  communication point never depend on the inputs set there, and are final as soon as the
  doStep that computed them returns: Jacobi and Gauss-Seidel masters in either order, and
  hosts that read outputs right after doStep, all get the same trajectory.
- without it, each sample's commands are written at its own instant (direct
  feedthrough): ``output_at`` computes the instant's sample on demand and recomputes it
  if the inputs of that instant change; ``advance`` first redoes it if its inputs changed
  after the outputs were read.  Each measurement enters the controller's state exactly
  once, but what the plant gets depends on the master's order.
"""
from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field
from typing import Optional

from ..conventions import opening_to_volts, VALVE_CENTRE_VOLTS, VALVE_MIN_VOLTS
from ..cylinder import Cylinder
from ..gas import OrificeFlow
from ..limits import check_samples
from ..model_protocol import ModelDefaults
from .filters import DifferentiatingFilter, LowPassFilter
from .motion_observer import MotionObserver
from .monitor import MeasurementMonitor
from .impedance_loop import (clamp_demands, environment_force, force_range, friction_compensation,
                             impedance_force, loadcell_impedance_force, model_force, split_within_limits)
from .pressure_loop import SlidingModePressureLoop
from .reference_model import MotionLoop, ReferenceModel
from .spool_compensation import SpoolCompensator
from .variables import CONTROLLER_VARIABLES, MODES, check_combination

IMPEDANCE, PRESSURE, IMPEDANCE_LOADCELL = (MODES.index(m) + 1 for m in MODES)
GRID_TOL = 1e-6
"""Fraction of a sample period within which a communication point is a sample instant."""
TUNABLE = tuple(v.name for v in CONTROLLER_VARIABLES
                if v.causality == "parameter" and v.fmi_variability == "tunable")
SAFE_VOLTS = VALVE_MIN_VOLTS
"""Safe state: both valves fully open to exhaust.  Both chambers vent to the atmosphere,
so the actuator force (18) goes to Patm (Aa - Ab - Ar) = 0 whatever the spool's play and
leakage (a closed centre would let a leaking or hysteretic spool keep filling a chamber)."""


def _same(a: dict, b: dict) -> bool:
    """Equal inputs, NaN equal to NaN (a failed sensor's reading repeated is no change)."""
    return a.keys() == b.keys() and all(x == b[k] or (x != x and b[k] != b[k]) for k, x in a.items())


def _on_grid(h: float, ts: float) -> bool:
    """The communication step is a whole multiple or a whole divisor of the sample period
    (within ``GRID_TOL`` of a period): every sample instant then is a communication point,
    or every communication point a sample instant."""
    n = round(h / ts) if h >= ts else round(ts / h)
    return n >= 1 and abs((h if h >= ts else ts) - n * (ts if h >= ts else h)) <= GRID_TOL * ts


def _off_grid_message(h: float, ts: float) -> str:
    return (f"communication step {h:.6g} s is neither a whole multiple nor a whole divisor of the sample "
            f"period {ts:.6g} s: the samples fall on the controller's own grid, inside the steps, so a "
            f"sample uses the measurements set at the start of its step (up to {h:.6g} s old) and its "
            "valve commands change inside a step (the plant gets them at the next communication point, "
            "up to one step late): the loop's delay varies from sample to sample; take a step that "
            f"divides {ts:.6g} s or is a whole multiple of it; reported once")


def _initial_outputs() -> dict:
    return {"u_valve_a": VALVE_CENTRE_VOLTS, "u_valve_b": VALVE_CENTRE_VOLTS, "fd": 0.0, "pad": 0.0,
            "pbd": 0.0, "v_est": 0.0, "a_est": 0.0, "s_a": 0.0, "s_b": 0.0, "fault": 0, "force_saturated": 0}


@dataclass
class ControllerState:
    """The controller's own state; its components (loops, filters, reference model, monitor)
    keep theirs, and ``ImpedanceController.get_state`` takes both whole."""

    n_samples: int = 0
    phase: float = 0.0
    """Time since the last sample instant, 0 on an instant."""
    sampled_now: bool = False
    """The sample of the current instant is done (direct feedthrough)."""
    before_sample: Optional[list] = None
    """[controller state, number of queued messages] before it, to redo it if the inputs change."""
    sample_inputs: Optional[dict] = None
    """The inputs it was computed from."""
    pending: Optional[dict] = None
    """computational_delay: the outputs of the last sample, waiting for the next instant."""
    outputs: dict = field(default_factory=_initial_outputs)
    saturation_reported: bool = False
    long_step_reported: bool = False
    late_inputs_reported: bool = False
    off_grid_reported: bool = False
    stale_inputs: bool = False
    """At a sample instant: the inputs held there were set at least half a sample period before it
    (the step that ended on it was that long)."""


class ImpedanceController(ModelDefaults):
    """Zhu & Barth's pneumatic impedance controller for one parameter set (a ``model_protocol.Model``)."""

    def __init__(self, params: dict | None = None):
        self.params = CONTROLLER_VARIABLES.checked(params or {}, "parameter")
        p = self.params
        check_combination(p)
        self.mode = p["mode"]
        self.delayed = bool(p["computational_delay"])
        self.ts = p["sample_period"]
        self.cyl = Cylinder.from_parameters(p)
        if self.cyl.area_b <= 0.0:
            raise ValueError(f"rod_diameter = {p['rod_diameter']:g} m must be smaller than "
                             f"bore = {p['bore']:g} m")
        self.flow = OrificeFlow.from_parameters(p)
        rt = p["gas_r"] * p["gas_temperature"]
        self.loops = [SlidingModePressureLoop(
            self.flow, p["p_supply"], p["p_atm"], rt, p["r_poly"], p["lam"], p["K"],
            p["boundary_layer_pole"], p["valve_area_max"], self.ts, p["demand_rate_cutoff"],
            p["pressure_observer_cutoff"], int(self.delayed))
            for _ in range(2)]
        self.compensators = ([SpoolCompensator(p["valve_frequency_est"], p["valve_damping_est"],
                                               p["valve_compensation_frequency"], self.ts)
                              for _ in range(2)] if p["valve_compensation"] else [])
        self.messages = []          # warnings for the host's log, drained by the FMU adapter
        self.monitor = MeasurementMonitor(p, self.messages)
        # inputs the monitor judges: the FMU takes any value of them (a failed sensor), with
        # a warning, instead of refusing it, so that the controller reaches its safe state
        self.watched_inputs = ("x_meas", "pa_meas", "pb_meas") if self.monitor.on else ()
        self.velocity = DifferentiatingFilter(p["velocity_cutoff"], self.ts)
        self.acceleration = DifferentiatingFilter(p["acceleration_cutoff"], self.ts)
        self.force_estimate = LowPassFilter(p["force_estimate_cutoff"], self.ts)
        # the reference model's motion loop runs on the motion observer; the paper's law (20)
        # as printed, the load-cell law and the pressure mode keep the differentiating filters
        self.observer = (MotionObserver(p["motion_observer_bandwidth"], self.ts, p["mass_est"], p["viscous_est"])
                         if self.mode == IMPEDANCE and p["reference_model"] and p["motion_observer_bandwidth"] > 0.0
                         else None)
        self.reference = ReferenceModel()
        self.motion = MotionLoop(p["tracking_bandwidth"], p["mass_est"], self.ts)
        self.force_limits = force_range(self.cyl, p["p_atm"], p["p_supply"])
        self.components = {"loops": self.loops, "compensators": self.compensators,
                           "filters": [self.velocity, self.acceleration, self.force_estimate]
                           + ([self.observer] if self.observer is not None else []),
                           "reference": [self.reference, self.motion], "monitor": [self.monitor]}
        """Every part that keeps state, once: get_state and set_state walk this."""
        self.calculated = {}
        self.state = ControllerState()

    @property
    def outputs(self) -> dict:
        return self.state.outputs

    # --- one sample --------------------------------------------------------------------
    def sample(self, u: dict) -> dict:
        """One sample period with inputs ``u`` (names of ``CONTROLLER_VARIABLES``)."""
        p, cyl = self.params, self.cyl
        if self.monitor.fault or self.monitor.check(u, self.state.outputs):   # the last sample's outputs
            return self._safe_state()
        x = u["x_meas"]
        loop_a, loop_b = self.loops
        pa, pb = loop_a.observe(u["pa_meas"]), loop_b.observe(u["pb_meas"])
        if self.observer is not None:
            v, a = self.observer.update(x), 0.0      # a: the observer's, once the demand is known
        else:
            v = self.velocity.update(x)
            a = self.acceleration.update(v)
        saturation, fd, ff = 0, None, 0.0
        if self.mode == PRESSURE:
            pad, pbd = clamp_demands(u["pa_demand"], u["pb_demand"], p["p_atm"], p["p_supply"])
            pa_ff, pb_ff = pad, pbd
        else:
            ff = friction_compensation(u["xd_dot"], p["fc_pos_est"], p["fc_neg_est"])  # (25)-(26)
            fd, error, f_feedforward = self._force_demand(u, x, v, a, pa, pb, ff)
            pad, pbd, saturation = split_within_limits(fd, p["psum"], cyl, p["p_atm"], p["p_supply"])
            pa_ff, pb_ff = ((pad, pbd) if f_feedforward is None else
                            split_within_limits(f_feedforward, p["psum"], cyl, p["p_atm"], p["p_supply"])[:2])
            if error is not None:
                self.motion.integrate(error, saturation)
        f_demanded = cyl.force(pad, pbd, p["p_atm"])       # the force of the demands: Fd after clamping
        if self.observer is not None:                    # (the impedance mode only)
            a = self.observer.drive_with(f_demanded, ff)
        if saturation and not self.state.saturation_reported:
            self.state.saturation_reported = True
            lo, hi = self.force_limits
            self.messages.append(f"force demand {fd:.4g} N exceeds what the supply and the piston "
                                 f"areas give ({lo:.4g} .. {hi:.4g} N): the actuator force saturates "
                                 "(output force_saturated); reported once")
        if self.monitor.check_tracking(u["pa_meas"], u["pb_meas"], pad, pbd):
            return self._safe_state()
        # the chamber volumes (7) from a position held inside the stroke: a reading beyond an
        # end stop (within the monitor's margin) must not make a volume vanish or go negative
        va, vb = cyl.volumes(0.0 if x < 0.0 else (cyl.stroke if x > cyl.stroke else x))
        area_a = loop_a.update(pa, pad, va, cyl.area_a * v, pa_ff)
        area_b = loop_b.update(pb, pbd, vb, -cyl.area_b * v, pb_ff)
        amax = p["valve_area_max"]
        z_a, z_b = area_a / amax, area_b / amax
        if self.compensators:
            z_a = self.compensators[0].update(z_a)
            z_b = self.compensators[1].update(z_b)
        self.state.n_samples += 1
        self.state.outputs = {
            "u_valve_a": opening_to_volts(z_a), "u_valve_b": opening_to_volts(z_b),
            "fd": f_demanded, "pad": pad, "pbd": pbd, "v_est": v, "a_est": a,
            "s_a": loop_a.s, "s_b": loop_b.s, "fault": 0, "force_saturated": saturation}
        return self.state.outputs

    def _force_demand(self, u: dict, x: float, v: float, a: float, pa: float, pb: float, ff: float):
        """(Fd, tracking error xr - x or None, the force whose rate the pressure loops feed
        forward or None for Fd itself): the force the impedance law asks for.  ``pa``, ``pb``:
        the pressures the loops feed back; ``ff``: the friction compensation (25)-(26)."""
        p = self.params
        if self.mode == IMPEDANCE_LOADCELL:
            return loadcell_impedance_force(x, v, u["xd"], u["xd_dot"], u["xd_ddot"], -u["f_loadcell"],
                                            p["m"], p["b"], p["k"], p["mass_est"], p["viscous_est"],
                                            ff), None, None                            # (3)-(4)
        if not p["reference_model"]:
            return impedance_force(x, v, a, u["xd"], u["xd_dot"], u["xd_ddot"], p["m"], p["b"], p["k"],
                                   p["mass_est"], p["viscous_est"], ff), None, None    # (20) as printed
        observer = self.observer
        # the estimate closes a loop of gain mass_est / m (the reference model's response to
        # it, through the model force): its cut-off scales with m / mass_est below 1, so that
        # a target lighter than the estimated mass keeps the loop's gain where its phase fails
        self.force_estimate.set_cutoff(p["force_estimate_cutoff"] * min(1.0, p["m"] / p["mass_est"]))
        fe = self.force_estimate.update(
            observer.environment_force() if observer is not None
            else environment_force(a, v, self.cyl.force(pa, pb, p["p_atm"]), p["mass_est"], p["viscous_est"],
                                   ff))                                                  # (18)
        xr, vr, ar = self.reference.step(fe, u["xd"], u["xd_dot"], u["xd_ddot"],
                                         p["m"], p["b"], p["k"], self.ts)              # (19)
        error = xr - (x if observer is None else observer.x)
        f_model = model_force(ar, vr, p["mass_est"], p["viscous_est"], ff)            # (20)
        # the loops feed forward the rate of what the reference motion asks for; the rate of
        # the part that corrects the measured error is theirs to follow by feedback, since
        # differentiated it carries the position sensor's noise to the valves
        return (f_model + self.motion.force(error, vr - v), error,
                f_model + self.motion.reference_force(xr, vr))                          # (20)

    def _safe_state(self) -> dict:
        """The monitor tripped: both chambers vented (``SAFE_VOLTS``), reported once."""
        if not self.state.outputs["fault"]:
            self.messages.append(self.monitor.message)
        self.state.n_samples += 1
        self.state.outputs = dict(self.state.outputs, u_valve_a=SAFE_VOLTS, u_valve_b=SAFE_VOLTS,
                                  fault=self.monitor.fault)
        return self.state.outputs

    # --- timing ------------------------------------------------------------------------
    def output_at(self, u: dict) -> dict:
        """Outputs at the current instant: on a sample instant, those of its sample computed
        from inputs ``u`` (with ``computational_delay``: the previous sample's, whatever
        ``u``); between instants, the last sample's."""
        st = self.state
        if self.delayed or st.phase != 0.0:
            return st.outputs
        if st.sampled_now:
            if _same(u, st.sample_inputs):
                return st.outputs
            state, n_messages = st.before_sample
            tuned = {n: self.params[n] for n in TUNABLE}   # a retune since then stays
            self.set_state(state)
            self.params.update(tuned)
            del self.messages[n_messages:]        # the redone sample reports for itself
            st = self.state
            # past the start (a Jacobi master), and the inputs the outputs were read with were
            # stale: set at least half a sample before the instant.  With shorter steps they were
            # set at the communication point just before it, the commands read differ little
            # from the redone sample's and are the plant's for one short step only: stable
            if st.n_samples and st.stale_inputs and not st.late_inputs_reported:
                st.late_inputs_reported = True
                self.messages.append(
                    "the inputs of an instant were set after its outputs had been read: with "
                    "computational_delay = false the commands read then were computed from measurements "
                    f"set half a sample period ({0.5 * self.ts:.6g} s) or more before the instant, and a plant "
                    "given them (as a Jacobi master gives them) can make the loop unstable (a 4 kg target "
                    "rings at 19 Hz); set "
                    "computational_delay = true for such a master; reported once")
        st.before_sample = [self.get_state(), len(self.messages)]
        self.sample(u)
        st.sampled_now, st.sample_inputs = True, dict(u)
        return st.outputs

    def _run_sample(self, u: dict) -> None:
        """One sample; with ``computational_delay`` its outputs wait (``pending``) until the
        next sample instant."""
        if not self.delayed:
            self.sample(u)
            return
        shown = self.state.outputs
        self.sample(u)
        self.state.pending, self.state.outputs = self.state.outputs, shown

    def _publish(self) -> None:
        """At a sample instant: the delayed outputs of the sample before it appear."""
        st = self.state
        if st.pending is not None:
            st.outputs, st.pending = st.pending, None

    def advance(self, h: float, u: dict) -> None:
        """Run the samples of the communication step [t, t+h) with held inputs ``u``."""
        if not h > 0.0:
            raise ValueError(f"communication step {h!r} s must be positive")
        st = self.state
        check_samples(h, self.ts, st.phase)      # bounded work per call, refused before any change
        if st.phase == 0.0:                       # t is a sample instant
            if st.sampled_now and not _same(u, st.sample_inputs):
                self.output_at(u)                 # its inputs changed after its outputs were read
            if not self.state.sampled_now:
                self._run_sample(u)
        st = self.state                           # (a redo above restores the state before it)
        if h > self.ts * (1.0 + GRID_TOL) and not st.long_step_reported:
            st.long_step_reported = True
            self.messages.append(
                f"communication step {h:.6g} s is longer than the sample period {self.ts:.6g} s: the "
                "samples inside a step run on measurements held from its start (stale), which can make "
                "the loop unstable (the Fig. 7 set holds at 3 ms and is unstable at 4 ms with a 1 ms "
                "sample); exchange the "
                f"measurements at least every {self.ts:.6g} s (communication step <= sample_period); "
                "reported once")
        if not st.off_grid_reported and not _on_grid(h, self.ts):
            st.off_grid_reported = True
            self.messages.append(_off_grid_message(h, self.ts))
        end = (st.phase + h) / self.ts            # the step's end, in periods after the last instant
        whole = round(end)
        on_instant = whole >= 1 and abs(end - whole) <= GRID_TOL
        last = whole if on_instant else math.floor(end)
        for _ in range(last - 1 if on_instant else last):   # the instants strictly inside the step
            self._publish()
            self._run_sample(u)
        if on_instant:
            self._publish()
        st.phase = 0.0 if on_instant else (end - last) * self.ts
        if on_instant:
            st.stale_inputs = h >= 0.5 * self.ts * (1.0 - GRID_TOL)
        st.sampled_now, st.before_sample, st.sample_inputs = False, None, None

    feedthrough = output_at

    def retune(self, name: str, value) -> None:
        """Change a tunable parameter between samples."""
        if name not in TUNABLE:
            raise KeyError(f"{name} is not tunable; tunable: {', '.join(TUNABLE)}")
        self.params[name] = CONTROLLER_VARIABLES[name].check(value)

    # --- state -------------------------------------------------------------------------
    def get_state(self) -> dict:
        """All of the controller's state as plain JSON-able values (a copy)."""
        return {"own": asdict(self.state),
                "components": {name: [c.get_state() for c in parts] for name, parts in self.components.items()},
                "tunable": {n: self.params[n] for n in TUNABLE}}

    def set_state(self, s: dict) -> None:
        for name, parts in self.components.items():
            for c, st in zip(parts, s["components"][name]):
                c.set_state(st)
        self.state = ControllerState(**copy.deepcopy(s["own"]))
        self.params.update(s["tunable"])
