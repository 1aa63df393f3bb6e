"""Getting and setting an FMU's values: the variables registered with pythonfmu, the
fmi2Get/fmi2Set calls of Real, Integer and Boolean, and the range checks.

``ValueAccess`` is the part of ``fmi_adapter.DeclaredSlave`` that copies values in and
out.  It works on what the slave has: ``declarations``, ``values`` (parameters and inputs
by name), ``model``, ``sequence`` (its ``call_sequence.CallSequence``, for the state a call
is made in and the refusals), ``log``, ``_refresh_outputs`` and ``_ensure_model``.  A host
cycles through a few value-reference arrays: for each one a read or write plan is made at
its first use and kept (``_remember``), so the master's hot path is a dict lookup.
"""
from __future__ import annotations

import operator

from pythonfmu import Boolean, Fmi2Causality, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

from .call_sequence import ERROR, OK, FmiCallError
from .declarations import RangeError

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
PLAN_CACHE_SIZE = 128
"""Value-reference arrays whose read/write plans each FMU keeps per type (a host cycles
through a few; one that sends ever new arrays must not grow the FMU's memory)."""
PLAN_CACHE_LENGTH = 64
"""... each of at most this many value references (longer ones are planned at every call),
so that the caches of one FMU hold at most a few 100 kB."""


def _remember(cache: dict, key, value) -> None:
    """Put ``key`` into a plan cache of at most ``PLAN_CACHE_SIZE`` entries, dropping the
    oldest one (dicts keep insertion order; the hot path stays a plain dict lookup)."""
    if len(key) > PLAN_CACHE_LENGTH:
        return
    if len(cache) >= PLAN_CACHE_SIZE:
        del cache[next(iter(cache))]
    cache[key] = value


class ValueAccess:
    """Value references, the declared variables and the checks of every value set."""

    def _init_values(self) -> None:
        """The lookups made once per instance: names by causality, declarations by value
        reference, empty plan caches."""
        self._input_names = self.declarations.names("input")
        self._parameter_names = self.declarations.names("parameter")
        self._by_vr = list(self.declarations)   # value reference = registration order
        types = ("Real", "Integer", "Boolean", "String")
        self._read_plans = {t: {} for t in types}    # FMI type -> value-reference tuple -> how to read
        self._write_plans = {t: {} for t in types}   # ... how to write

    def _reset_values(self) -> None:
        """The declared start values (fmi2Instantiate, fmi2Reset)."""
        self.values = {v.name: v.start for v in self.declarations if v.causality in ("parameter", "input")}
        self._input_dict = None      # the inputs as the model gets them, None once one was set
        self._inputs_fresh = False   # inputs changed since the outputs were computed
        self._last_outputs = {}

    # --- variables registered with pythonfmu ------------------------------------------
    def _fmi_variable(self, var):
        cls = _TYPES[var.type]
        kw = dict(causality=getattr(Fmi2Causality, var.causality),
                  variability=getattr(Fmi2Variability, var.fmi_variability),
                  description=var.description)
        if var.causality == "output":
            return cls(var.name, getter=lambda n=var.name: self._output(n), **kw)
        if var.causality == "calculatedParameter":
            return cls(var.name, getter=lambda n=var.name: self._calculated(n), **kw)
        return cls(var.name, start=var.start, getter=lambda n=var.name: self.values[n],
                   setter=lambda value, v=var: self._set(v, value), **kw)

    def _set(self, var, value) -> int:
        sequence = self.sequence
        if var.causality not in ("parameter", "input"):
            return sequence.refuse(f"{var.name} is a {var.causality}: it cannot be set; value {value!r} refused")
        try:
            value = var.check(value)
        except RangeError as e:
            if (var.causality == "input" and sequence.phase == "stepping" and isinstance(value, float)
                    and var.name in self.model.watched_inputs):
                # a measurement the model watches: a failed sensor sends it to its safe state
                # logged as a warning, but answered fmi2OK: strict hosts end a run on a returned
                # fmi2Warning, and the point is that the controller goes on to its safe state
                self.log(f"{e}; taken: the model's monitor judges it (safe state)", Fmi2Status.warning)
                self.values[var.name] = value
                self._inputs_fresh, self._input_dict = True, None
                return OK
            return sequence.refuse(f"{e}; value refused")
        if var.causality == "parameter":
            if sequence.phase in ("stepping", "terminated"):
                if var.fmi_variability != "tunable":
                    return sequence.refuse(f"{var.name} is a fixed parameter: it can only be set "
                                           f"before fmi2ExitInitializationMode; value {value!r} refused")
                try:
                    self.model.retune(var.name, value)
                except Exception as e:  # noqa: BLE001 - a refusal, not a crash of the host
                    return sequence.refuse(f"{var.name} = {value!r} refused: {e}")
            else:
                self._model_stale = True
        else:
            self._inputs_fresh, self._input_dict = True, None
        self.values[var.name] = value
        return OK

    def _inputs(self):
        """The inputs by name for the model, built once per change of them."""
        inputs = self._input_dict
        if inputs is None:
            values = self.values
            inputs = self._input_dict = {n: values[n] for n in self._input_names}
        return inputs

    def _params(self, values=None):
        values = self.values if values is None else values
        return {n: values[n] for n in self._parameter_names}

    def _output(self, name):
        try:
            self._refresh_outputs()
        except Exception as e:  # noqa: BLE001 - pythonfmu's path: never raise
            self.sequence.refuse(f"output {name} could not be computed: {e}")
        return self._last_outputs.get(name, 0)

    def _calculated(self, name):
        try:
            self._ensure_model()
            return self.model.calculated[name]
        except Exception as e:  # noqa: BLE001 - pythonfmu's path: never raise
            self.sequence.refuse(f"calculated parameter {name} could not be computed: {e}")
            return 0.0

    # --- FMI calls: getting values (the project's runtime) ----------------------------
    def _read_plan(self, vrs, fmi_type):
        """(needs outputs, needs the model, [(source, name)], pick) for a value-reference
        tuple; ``pick`` reads a list of outputs only in one C call (the master's hot path)."""
        plan = self._read_plans[fmi_type].get(vrs)
        if plan is None:
            items = []
            for vr in vrs:
                var = self._variable(vr, fmi_type)
                items.append(({"output": "out", "calculatedParameter": "calc"}.get(var.causality, "value"),
                              var.name))
            pick = None
            if items and all(s == "out" for s, _ in items):
                names = [n for _, n in items]
                pick = operator.itemgetter(*names) if len(names) > 1 else (lambda d, n=names[0]: (d[n],))
            plan = (any(s == "out" for s, _ in items), any(s != "value" for s, _ in items), items, pick)
            _remember(self._read_plans[fmi_type], vrs, plan)
        return plan

    def _variable(self, vr, fmi_type):
        if not 0 <= vr < len(self._by_vr):
            raise FmiCallError(f"no variable has value reference {vr} "
                               f"(this FMU has 0..{len(self._by_vr) - 1})")
        var = self._by_vr[vr]
        if var.type != fmi_type:
            raise FmiCallError(f"{var.name} (value reference {vr}) is a {var.type}, not a {fmi_type}")
        return var

    def _get(self, vrs, fmi_type):
        plan = self._read_plans[fmi_type].get(vrs)     # the hot path: planned before
        if plan is None:
            try:
                plan = self._read_plan(vrs, fmi_type)
            except FmiCallError as e:
                self.sequence.refuse(f"fmi2Get{fmi_type}: {e}")
                raise FmiCallError(str(e), logged=True) from None
        outputs, model, items, pick = plan
        if model:
            try:
                if outputs:
                    self._refresh_outputs()
                else:
                    self._ensure_model()
            except Exception as e:  # noqa: BLE001 - inconsistent parameters, a failed feedthrough
                self.sequence.refuse(f"the outputs could not be computed: {e}")
                raise FmiCallError(str(e), logged=True) from None
        values, out = self.values, self._last_outputs
        if pick is not None:
            return pick(out)
        calc = self.model.calculated if model else None
        return [out[n] if s == "out" else values[n] if s == "value" else calc[n] for s, n in items]

    def fmi2_get_real(self, vrs):
        return self._get(vrs, "Real")

    def fmi2_get_integer(self, vrs):
        return [int(v) for v in self._get(vrs, "Integer")]

    def fmi2_get_boolean(self, vrs):
        return [bool(v) for v in self._get(vrs, "Boolean")]

    def fmi2_get_string(self, vrs):
        self.sequence.refuse("fmi2GetString: this FMU has no String variables")
        raise FmiCallError("no String variables", logged=True)

    # --- FMI calls: setting values (the project's runtime) ----------------------------
    def _write_plan(self, vrs, fmi_type):
        """Per value reference: (declaration, name, lo, hi), lo..hi the range of a Real input
        that may take a value at once (the hot path), None for everything that needs the
        full checks of ``_set``; or (None, the FmiCallError of a bad value reference, None, None)."""
        plan = self._write_plans[fmi_type].get(vrs)
        if plan is None:
            plan = []
            for vr in vrs:
                try:
                    var = self._variable(vr, fmi_type)
                except FmiCallError as e:
                    plan.append((None, e, None, None))
                    continue
                if var.causality == "input" and var.type == "Real":
                    plan.append((var, var.name, *var.closed_range()))
                else:
                    plan.append((var, var.name, None, None))
            _remember(self._write_plans[fmi_type], vrs, plan)
        return plan

    def _set_many(self, call, vrs, values, fmi_type) -> int:
        status = self.sequence.expect_set(call)
        if status != OK:
            return status
        stored, taken = self.values, False
        try:
            for (var, name, lo, hi), value in zip(self._write_plan(vrs, fmi_type), values):
                if var is None:                 # a bad value reference; name holds the error
                    return self.sequence.refuse(f"{call}: {name}")
                if lo is not None and lo <= value <= hi and value - value == 0.0:   # finite, in range
                    stored[name] = value
                    taken = True
                    continue
                status = max(status, self._set(var, value))
                if status >= ERROR:             # nothing after a refused value is taken
                    return status
            return status
        finally:
            if taken:                           # the outputs are computed anew at the next get
                self._inputs_fresh, self._input_dict = True, None

    def fmi2_set_real(self, vrs, values) -> int:
        return self._set_many("fmi2SetReal", vrs, values, "Real")

    def fmi2_set_integer(self, vrs, values) -> int:
        return self._set_many("fmi2SetInteger", vrs, values, "Integer")

    def fmi2_set_boolean(self, vrs, values) -> int:
        return self._set_many("fmi2SetBoolean", vrs, values, "Boolean")

    def fmi2_set_string(self, vrs, values) -> int:
        return self.sequence.refuse("fmi2SetString: this FMU has no String variables")
