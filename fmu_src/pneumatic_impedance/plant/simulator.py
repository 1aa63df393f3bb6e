"""The plant advanced over one communication step with its inputs held.

Holds all of the plant's state in one place (continuous state, spools, friction mode,
spool hysteresis, last step size, sensor noise generator), so that saving and
restoring it is one copy (``get_state``/``set_state``).  The integrator carries the
piston and the chambers; the spools, whose commands are held over a step, follow
their closed-form response (``spool``), evaluated at every stage.
"""
from __future__ import annotations

from ..conventions import contact_force_magnitude, volts_to_opening
from ..limits import check_internal_steps
from ..ode import integrate
from .dynamics import PA, PB, SLIDE_NEG, SLIDE_POS, STATE_NOMINALS, STUCK, V, X, PlantModel
from .sensors import Sensors
from .variables import PLANT_VARIABLES, check_combination


def play(previous: float, command: float, width: float) -> float:
    """Hysteresis of the spool as a play (backlash) operator of total ``width``."""
    half = 0.5 * width
    if command > previous + half:
        return command - half
    if command < previous - half:
        return command + half
    return previous


class PlantSimulator:
    """Plant state and its advance over communication steps.

    ``params`` overrides the declared defaults (``PLANT_VARIABLES``); every value
    is range-checked.
    """

    def __init__(self, params: dict | None = None):
        self.params = PLANT_VARIABLES.checked(params or {}, "parameter")
        p = self.params
        check_combination(p)
        self.model = PlantModel(p)
        self.sensors = Sensors(p)
        self.rtol = p["rtol"]
        self.h_max = p["max_internal_step"]
        self.max_steps = int(p["max_internal_steps"])
        self.atol = [self.rtol * n for n in STATE_NOMINALS]
        self.t = 0.0
        self.y = [p["x0"], p["v0"], p["pa0"], p["pb0"]]
        self.spools = [0.0, 0.0, 0.0, 0.0]   # openings and rates at t: za, za', zb, zb'
        self.z_cmd = [0.0, 0.0]          # spool commands after the hysteresis
        self._held = None                # the spools' response over the current step (t0, a, b)
        self.h = 1e-5                    # internal step carried from step to step
        self.n_events = 0
        self.mode = (SLIDE_POS if p["v0"] > 0 else SLIDE_NEG if p["v0"] < 0
                     else self.model.mode_from_rest(self.model.applied_force(self.y, 0.0)))
        if self.mode == STUCK:
            self.y[V] = 0.0
        self.f_ext = 0.0
        self._x_frozen = None
        self._h_last = 0.0
        self._last_rates = None          # (f at the end of the last step, mode, f_ext, p_supply)
        self.calculated = self.model.calculated_parameters()
        self._measure()

    # --- advancing ---------------------------------------------------------------------
    def step(self, h: float, u_valve_a: float, u_valve_b: float, f_ext: float = 0.0) -> None:
        """Advance by ``h`` seconds with the valve commands (V) and external force held.

        All or nothing: if the integration fails (FloatingPointError), the state is
        left as it was before the call, so a host can retry with smaller steps."""
        if not h > 0.0:
            raise ValueError(f"communication step {h!r} s must be positive")
        check_internal_steps(h, self.h_max, self.max_steps)   # a budget sure to run out: refused now
        saved = (self.t, list(self.y), list(self.spools), self.mode, list(self.z_cmd), self.h, self.f_ext,
                 self.n_events, self.model.ps, self._last_rates)
        try:
            self._integrate(h, u_valve_a, u_valve_b, f_ext)
        except FloatingPointError:
            (self.t, self.y, self.spools, self.mode, self.z_cmd, self.h, self.f_ext, self.n_events,
             self.model.ps, self._last_rates) = saved
            raise
        self._h_last = h
        self._measure()

    def _integrate(self, h, u_valve_a, u_valve_b, f_ext):
        p = self.params
        width = p["valve_hysteresis"] * 2.0   # fraction of the spool stroke -1..1
        z_a = play(self.z_cmd[0], volts_to_opening(u_valve_a), width)
        if self.t >= p["fault_valve_a_stuck_time"]:
            z_a = self.z_cmd[0]                           # fault: spool a stuck
        self.z_cmd = [z_a, play(self.z_cmd[1], volts_to_opening(u_valve_b), width)]
        if self.t >= p["fault_supply_time"]:
            self.model.ps = self.model.patm               # fault: supply lost
        self.f_ext = f_ext
        if self.mode == STUCK or self.y[V] == 0.0:
            # inputs jump at communication points: a piston at rest may break away now
            self.mode = self.model.mode_from_rest(self.model.applied_force(self.y, f_ext))
        # f at the start: the last step's final stage, where nothing it depends on has
        # changed (the spools are continuous, so a new command does not change it)
        last = self._last_rates
        dydt = last[0] if last is not None and last[1:] == (self.mode, f_ext, self.model.ps) else None
        t_end = self.t + h
        spool, (za, zda, zb, zdb) = self.model.spool, self.spools
        self._held = (self.t, spool.held(za, zda, self.z_cmd[0]), spool.held(zb, zdb, self.z_cmd[1]))
        budget = [self.max_steps]            # internal steps and events of this doStep together
        while True:
            t, y, self.h, event, end_rates = integrate(
                self._rhs, self.t, self.y, t_end, self.h, rtol=self.rtol, atol=self.atol,
                h_max=self.h_max, events=self._events(), budget=budget, dydt=dydt)
            self.t, self.y, dydt = t, y, None
            if event is None:
                break
            self.n_events += 1
            self._after_event(event)
        self.t = t_end
        tau = t_end - self._held[0]
        self.spools = [*spool.response(za, zda, self.z_cmd[0], tau), *spool.response(zb, zdb, self.z_cmd[1], tau)]
        model = self.model
        if not (model.patm * 1e-3 < self.y[PA] < 10 * model.ps and model.patm * 1e-3 < self.y[PB] < 10 * model.ps):
            raise FloatingPointError(f"chamber pressures pa = {self.y[PA]:.6g} Pa, pb = {self.y[PB]:.6g} Pa "
                                     "left the physical range")
        self._last_rates = (end_rates, self.mode, self.f_ext, self.model.ps)

    def advance(self, h: float, inputs: dict) -> None:
        """Host interface: one communication step with the inputs held."""
        self.step(h, inputs["u_valve_a"], inputs["u_valve_b"], inputs["f_ext"])

    def feedthrough(self, inputs: dict) -> dict:
        """Outputs at the current instant for a new ``f_ext`` (only a and f_friction
        depend on it directly); the held valve commands act through the spools only."""
        if inputs["f_ext"] == self.f_ext:
            # every path that changes the state (__init__, step via _measure, set_state, and
            # this method) leaves ``outputs`` computed for the current f_ext: nothing to redo
            return self.outputs
        self.f_ext = inputs["f_ext"]
        y, m = self.y, self.model
        v = 0.0 if self.mode == STUCK else y[V]
        self.outputs["a"] = self.rates_now()[1]
        self.outputs["f_friction"] = m.friction(self.mode, v, m.applied_force(y, self.f_ext))
        return self.outputs

    def retune(self, name: str, value) -> None:
        raise KeyError(f"{name}: the plant has no tunable parameters")

    def _rhs(self, t, y):
        """(x', v', pa', pb') at ``t`` inside the step, the spools from their held response."""
        t0, (za_cmd, ea, ga), (zb_cmd, eb, gb) = self._held
        c, s = self.model.spool.basis(t - t0)
        return self.model.piston_chamber_rates(y, self.mode, za_cmd + c * ea + s * ga,
                                               zb_cmd + c * eb + s * gb, self.f_ext)

    def rates_now(self):
        """(x', v', pa', pb') at the current instant, from the stored spool openings."""
        return self.model.piston_chamber_rates(self.y, self.mode, self.spools[0], self.spools[2], self.f_ext)

    def _events(self):
        """Event functions of the current mode; index 0 always changes the friction mode."""
        m, f_ext = self.model, self.f_ext
        if self.mode == STUCK:
            ev = [lambda y: m.applied_force(y, f_ext) - m.fs_pos,
                  lambda y: m.applied_force(y, f_ext) + m.fs_neg]
        else:
            ev = [lambda y: y[V], lambda y: y[V]]  # velocity through zero (twice: same index layout)
        ev += [lambda y: y[X], lambda y: y[X] - m.stroke]
        if m.wall_on:
            ev.append(lambda y: y[X] - m.x_wall)
        return ev

    def _after_event(self, event: int) -> None:
        if event > 1:
            return  # contact made or lost: only the step boundary was needed
        y = self.y
        if self.mode != STUCK:
            y[V] = 0.0
        self.mode = self.model.mode_from_rest(self.model.applied_force(y, self.f_ext))

    # --- outputs -----------------------------------------------------------------------
    def _measure(self) -> None:
        m, y = self.model, self.y
        va, vb = m.cyl.volumes(y[X])
        v = 0.0 if self.mode == STUCK else y[V]
        z_a, z_b = self.spools[0], self.spools[2]
        _, mdot_a = m.chamber_rate(z_a, y[PA], va, m.aa * v)
        _, mdot_b = m.chamber_rate(z_b, y[PB], vb, -m.ab * v)
        f_app = m.applied_force(y, self.f_ext)
        f_contact = contact_force_magnitude(m.wall_force(y[X], v))
        # the integrator's last stage is f(y) at the end of the step, for this mode and these
        # inputs: the acceleration needs no extra evaluation (before the first step it does)
        acc = (self._last_rates[0] if self._last_rates is not None else self.rates_now())[1]
        x_meas, pa_meas, pb_meas, f_cell = self.sensors.read(y[X], y[PA], y[PB], f_contact)
        p = self.params
        if self.t >= p["fault_x_freeze_time"]:            # fault: position reading frozen
            x_meas = self._x_frozen if self._x_frozen is not None else x_meas
            self._x_frozen = x_meas
        if p["fault_x_spike_time"] <= self.t < p["fault_x_spike_time"] + self._h_last:
            x_meas += p["fault_x_spike"]                  # fault: one-step spike
        self.outputs = {
            "x_meas": x_meas, "pa_meas": pa_meas, "pb_meas": pb_meas, "f_loadcell": f_cell,
            "x": y[X], "v": v, "a": acc, "pa": y[PA], "pb": y[PB],
            "mdot_a": mdot_a, "mdot_b": mdot_b, "f_act": m.cyl.force(y[PA], y[PB], m.patm),
            "f_contact": f_contact, "f_friction": m.friction(self.mode, v, f_app),
            "spool_a": z_a, "spool_b": z_b, "stuck": int(self.mode == STUCK),
        }

    # --- state -------------------------------------------------------------------------
    def get_state(self) -> dict:
        """All internal state as plain JSON-able values."""
        return {"t": self.t, "y": list(self.y), "spools": list(self.spools), "mode": self.mode,
                "z_cmd": list(self.z_cmd),
                "h": self.h, "f_ext": self.f_ext, "n_events": self.n_events, "ps": self.model.ps,
                "x_frozen": self._x_frozen, "h_last": self._h_last,
                "last_rates": None if self._last_rates is None else [list(self._last_rates[0]), *self._last_rates[1:]],
                "rng": self.sensors.get_state(), "outputs": dict(self.outputs)}

    def set_state(self, s: dict) -> None:
        self.t, self.y, self.spools, self.mode = s["t"], list(s["y"]), list(s["spools"]), s["mode"]
        self.z_cmd, self.h, self.f_ext = list(s["z_cmd"]), s["h"], s["f_ext"]
        self.n_events = s["n_events"]
        self.model.ps, self._x_frozen, self._h_last = s["ps"], s["x_frozen"], s["h_last"]
        last = s.get("last_rates")
        self._last_rates = None if last is None else (list(last[0]), *last[1:])
        self.sensors.set_state(s["rng"])
        self.outputs = dict(s["outputs"])


