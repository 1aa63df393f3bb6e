"""The plant advanced over one communication step with its inputs held.

All of the plant's state is one ``PlantState`` object: a step works on a copy and
keeps the one it started from for a rollback; ``get_state``/``set_state`` convert it
whole.  The integrator carries the piston and the chambers; the spools, whose
commands are held over a step, follow their closed-form response (``spool``),
evaluated at every stage.  The integration of a step runs in C where the compiled
step is at hand (``compiled``: same results bit for bit), else in Python.
"""
from __future__ import annotations

from ..conventions import contact_force_magnitude, volts_to_opening
from ..limits import check_internal_steps
from ..model_protocol import ModelDefaults
from ..ode import StepBudget, integrate
from . import compiled
from .dynamics import PA, PB, SLIDE_NEG, SLIDE_POS, STATE_NOMINALS, STUCK, V, X, PlantModel
from .sensors import Sensors
from .state import PlantState
from .variables import PLANT_VARIABLES, check_combination

FRICTION_EVENTS = ("break_away_pos", "break_away_neg", "velocity_zero")
"""Events after which the friction mode is decided anew."""


def play(previous: float, command: float, width: float) -> float:
    """Hysteresis of the spool as a play (backlash) operator of total ``width``."""
    half = 0.5 * width
    if command > previous + half:
        return command - half
    if command < previous - half:
        return command + half
    return previous


class PlantSimulator(ModelDefaults):
    """Plant state and its advance over communication steps.

    ``params`` overrides the declared defaults (``PLANT_VARIABLES``); every value
    is range-checked.  ``library``: the compiled step to use (a path), None for the
    Python step; by default the one in the FMU's binaries folder, if there is one.
    ``step_path`` says which runs: "compiled" or "python".
    """

    def __init__(self, params: dict | None = None, library=compiled.library_in_fmu):
        self.params = PLANT_VARIABLES.checked(params or {}, "parameter")
        p = self.params
        check_combination(p)
        self.model = PlantModel(p)
        self.sensors = Sensors(p)
        self.rtol = p["rtol"]
        self.h_max = p["max_internal_step"]
        self.max_steps = int(p["max_internal_steps"])
        self.atol = [self.rtol * n for n in STATE_NOMINALS]
        self._held = None                # the spools' response over the current step (t0, a, b)
        self.calculated = self.model.calculated_parameters()
        self.messages = []
        self._compiled = self._load_compiled(library() if callable(library) else library)
        self.step_path = "python" if self._compiled is None else "compiled"
        y = [p["x0"], p["v0"], p["pa0"], p["pb0"]]
        mode = (SLIDE_POS if p["v0"] > 0 else SLIDE_NEG if p["v0"] < 0
                else self.model.mode_from_rest(self.model.applied_force(y, 0.0)))
        if mode == STUCK:
            y[V] = 0.0
        self._use(PlantState(t=0.0, y=y, spools=[0.0, 0.0, 0.0, 0.0], mode=mode, z_cmd=[0.0, 0.0],
                             h=1e-5, f_ext=0.0, n_events=0, ps=p["p_supply"], x_frozen=None, h_last=0.0,
                             last_rates=None, rng=self.sensors.new_generator(), outputs={}))
        self._measure()

    def _load_compiled(self, path):
        if path is None:
            return None
        try:
            lib = compiled.load(path)
        except OSError as e:
            self.messages.append(f"the compiled plant step could not be loaded, the Python step runs: {e}")
            return None
        return compiled.CompiledStep(lib, self.model, self.rtol, self.h_max, self.max_steps, self.atol)

    def _use(self, state: PlantState) -> None:
        """Make ``state`` the current one (the model reads the supply pressure it carries)."""
        self.state = state
        self.model.ps = state.ps

    @property
    def outputs(self) -> dict:
        return self.state.outputs

    @property
    def n_events(self) -> int:
        return self.state.n_events

    # --- advancing ---------------------------------------------------------------------
    def step(self, h: float, u_valve_a: float, u_valve_b: float, f_ext: float = 0.0) -> None:
        """Advance by ``h`` seconds with the valve commands (V) and external force held.

        All or nothing: if the integration fails (FloatingPointError: the host may retry
        with smaller steps; or anything else), the state is the one before the call."""
        if not h > 0.0:
            raise ValueError(f"communication step {h!r} s must be positive")
        check_internal_steps(h, self.h_max, self.max_steps)   # a budget sure to run out: refused now
        before = self.state
        self.state = before.copy()
        try:
            self._hold_inputs(u_valve_a, u_valve_b, f_ext)
            if self._compiled is None:
                self._integrate(h)
                true = None
            else:
                true = self._compiled.advance(self.state, h)
        except Exception:
            self._use(before)
            raise
        self.state.h_last = h
        self._measure(true)

    def _hold_inputs(self, u_valve_a, u_valve_b, f_ext):
        """The inputs of a step: spool commands through the hysteresis, faults, f_ext."""
        p, s, model = self.params, self.state, self.model
        width = p["valve_hysteresis"] * 2.0   # fraction of the spool stroke -1..1
        z_a = play(s.z_cmd[0], volts_to_opening(u_valve_a), width)
        if s.t >= p["fault_valve_a_stuck_time"]:
            z_a = s.z_cmd[0]                              # fault: spool a stuck
        s.z_cmd = [z_a, play(s.z_cmd[1], volts_to_opening(u_valve_b), width)]
        if s.t >= p["fault_supply_time"]:
            s.ps = model.ps = model.patm                  # fault: supply lost
        s.f_ext = f_ext

    def _integrate(self, h):
        """The step in Python (``native/simulator.c`` mirrors it)."""
        s, model = self.state, self.model
        f_ext = s.f_ext
        if s.mode == STUCK or s.y[V] == 0.0:
            # inputs jump at communication points: a piston at rest may break away now
            s.mode = model.mode_from_rest(model.applied_force(s.y, f_ext))
        # f at the start: the last step's final stage, where nothing it depends on has
        # changed (the spools are continuous, so a new command does not change it)
        last = s.last_rates
        dydt = last[0] if last is not None and last[1:] == [s.mode, f_ext, s.ps] else None
        t_end = s.t + h
        spool, (za, zda, zb, zdb) = model.spool, s.spools
        self._held = (s.t, spool.held(za, zda, s.z_cmd[0]), spool.held(zb, zdb, s.z_cmd[1]))
        budget = StepBudget(self.max_steps, "the plant")   # internal steps and events of this doStep
        while True:
            r = integrate(self._rhs, s.t, s.y, t_end, s.h, rtol=self.rtol, atol=self.atol,
                          h_max=self.h_max, events=self._events(), budget=budget, dydt=dydt)
            s.t, s.y, s.h, dydt = r.t, r.y, r.h_next, None
            if r.reached_end:
                break
            s.n_events += 1
            self._after_event(r.event)
        s.t = t_end
        tau = t_end - self._held[0]
        s.spools = [*spool.response(za, zda, s.z_cmd[0], tau), *spool.response(zb, zdb, s.z_cmd[1], tau)]
        if not (model.patm * 1e-3 < s.y[PA] < model.p_max and model.patm * 1e-3 < s.y[PB] < model.p_max):
            raise FloatingPointError(f"chamber pressures pa = {s.y[PA]:.6g} Pa, pb = {s.y[PB]:.6g} Pa "
                                     "left the physical range")
        s.last_rates = [r.dydt, s.mode, s.f_ext, s.ps]

    def advance(self, h: float, inputs: dict) -> None:
        """Host interface: one communication step with the inputs held."""
        self.step(h, inputs["u_valve_a"], inputs["u_valve_b"], inputs["f_ext"])

    def feedthrough(self, inputs: dict) -> dict:
        """Outputs at the current instant for a new ``f_ext`` (only a and f_friction
        depend on it directly); the held valve commands act through the spools only."""
        s = self.state
        if inputs["f_ext"] == s.f_ext:
            # every path that changes the state (__init__, step via _measure, set_state, and
            # this method) leaves ``outputs`` computed for the current f_ext: nothing to redo
            return s.outputs
        s.f_ext = inputs["f_ext"]
        y, m = s.y, self.model
        v = 0.0 if s.mode == STUCK else y[V]
        s.outputs["a"] = self.rates_now()[1]
        s.outputs["f_friction"] = m.friction(s.mode, v, m.applied_force(y, s.f_ext))
        return s.outputs

    def retune(self, name: str, value) -> None:
        raise KeyError(f"{name}: the plant has no tunable parameters")

    def _rhs(self, t, y):
        """(x', v', pa', pb') at ``t`` inside the step, the spools from their held response."""
        t0, (za_cmd, ea, ga), (zb_cmd, eb, gb) = self._held
        s = self.state
        c, sn = self.model.spool.basis(t - t0)
        return self.model.piston_chamber_rates(y, s.mode, za_cmd + c * ea + sn * ga,
                                               zb_cmd + c * eb + sn * gb, s.f_ext)

    def rates_now(self):
        """(x', v', pa', pb') at the current instant, from the stored spool openings."""
        s = self.state
        return self.model.piston_chamber_rates(s.y, s.mode, s.spools[0], s.spools[2], s.f_ext)

    def _events(self):
        """Event functions of the current mode: a friction-mode change (``FRICTION_EVENTS``),
        or contact with an end stop or the wall made or lost."""
        m, f_ext = self.model, self.state.f_ext
        if self.state.mode == STUCK:
            ev = {"break_away_pos": lambda y: m.break_away_pos(m.applied_force(y, f_ext)),
                  "break_away_neg": lambda y: m.break_away_neg(m.applied_force(y, f_ext))}
        else:
            ev = {"velocity_zero": lambda y: y[V]}
        ev["stop_low"] = lambda y: y[X]
        ev["stop_high"] = lambda y: y[X] - m.stroke
        if m.wall_on:
            ev["wall"] = lambda y: y[X] - m.x_wall
        return ev

    def _after_event(self, event: str) -> None:
        if event not in FRICTION_EVENTS:
            return  # contact made or lost: only the step boundary was needed
        s = self.state
        if s.mode != STUCK:
            s.y[V] = 0.0
        s.mode = self.model.mode_from_rest(self.model.applied_force(s.y, s.f_ext))

    # --- outputs -----------------------------------------------------------------------
    def _true_values(self) -> list:
        """True outputs x, v, a, pa, pb, mdot_a, mdot_b, f_act, f_contact, f_friction,
        spool_a, spool_b, stuck (``native/simulator.c`` mirrors it)."""
        m, s = self.model, self.state
        y = s.y
        va, vb = m.cyl.volumes(y[X])
        v = 0.0 if s.mode == STUCK else y[V]
        z_a, z_b = s.spools[0], s.spools[2]
        _, mdot_a = m.chamber_rate(z_a, y[PA], va, m.aa * v)
        _, mdot_b = m.chamber_rate(z_b, y[PB], vb, -m.ab * v)
        f_app = m.applied_force(y, s.f_ext)
        f_contact = contact_force_magnitude(m.wall_force(y[X], v))
        # the integrator's last stage is f(y) at the end of the step, for this mode and these
        # inputs: the acceleration needs no extra evaluation (before the first step it does)
        acc = (s.last_rates[0] if s.last_rates is not None else self.rates_now())[1]
        return [y[X], v, acc, y[PA], y[PB], mdot_a, mdot_b, m.cyl.force(y[PA], y[PB], m.patm),
                f_contact, m.friction(s.mode, v, f_app), z_a, z_b, int(s.mode == STUCK)]

    def _measure(self, true=None) -> None:
        """Outputs: the sensors (noise, quantisation, faults) read the true values, given
        where the compiled step computed them."""
        s, p = self.state, self.params
        if true is None:
            true = self._true_values()
        x, v, acc, pa, pb, mdot_a, mdot_b, f_act, f_contact, f_friction, z_a, z_b, stuck = true
        x_meas, pa_meas, pb_meas, f_cell = self.sensors.read(s.rng, x, pa, pb, f_contact)
        if s.t >= p["fault_x_freeze_time"]:               # fault: position reading frozen
            x_meas = s.x_frozen if s.x_frozen is not None else x_meas
            s.x_frozen = x_meas
        if p["fault_x_spike_time"] <= s.t < p["fault_x_spike_time"] + s.h_last:
            x_meas += p["fault_x_spike"]                  # fault: one-step spike
        s.outputs = {
            "x_meas": x_meas, "pa_meas": pa_meas, "pb_meas": pb_meas, "f_loadcell": f_cell,
            "x": x, "v": v, "a": acc, "pa": pa, "pb": pb,
            "mdot_a": mdot_a, "mdot_b": mdot_b, "f_act": f_act,
            "f_contact": f_contact, "f_friction": f_friction,
            "spool_a": z_a, "spool_b": z_b, "stuck": stuck,
        }

    # --- state -------------------------------------------------------------------------
    def get_state(self) -> dict:
        """All internal state as plain JSON-able values."""
        return self.state.to_dict()

    def set_state(self, s: dict) -> None:
        self._use(PlantState.from_dict(s))
