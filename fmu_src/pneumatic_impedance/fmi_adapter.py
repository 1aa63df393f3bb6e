"""The one module that knows the FMI calls: a slave class driven by declarations.

A concrete FMU names its ``declarations`` (``declarations.Declarations``) and a
``model_factory`` (parameters dict -> model).  The model is plain Python, a
``model_protocol.Model`` (outputs, advance, feedthrough, retune, get_state,
set_state, and the optional parts that ``ModelDefaults`` gives).  This class
only copies values in and out, checks ranges and the FMI call sequence, and
writes the modelDescription extras (units, ranges, dependencies).

Each FMI call has a method ``fmi2_<call>`` that returns its FMI status; the
project's own runtime (``fmu_src/fmi2_runtime``, the FMU's linux64 binary) calls
them.  A refused value or an illegal call is logged (naming the variable, the
value and the allowed range, or the call and the FMU's state) and answered with
fmi2Error, after which the FMU stays in its error state, as FMI 2.0 prescribes,
until fmi2SetFMUstate restores a state saved before the error, or fmi2Reset.  A
numerical failure inside a step is rolled back and answered with fmi2Discard.

pythonfmu's own binary (still used where ours cannot be compiled, and for win64)
calls the pythonfmu methods instead (``do_step``, ``set_real``, ...).  It turns any
exception into fmi2Fatal and then crashes the host, so on that path nothing
raises: a refusal is logged and latched, and the next fmi2DoStep returns False,
which pythonfmu reports as fmi2Discard, its only failure status.
"""
from __future__ import annotations

import hashlib
import math
import operator
import sys
import uuid
from pathlib import Path

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from . import __version__
from .declarations import Declarations, RangeError
from .model_description import extend_model_description
from .model_protocol import missing_members

OK, WARNING, DISCARD, ERROR = (int(Fmi2Status.ok), int(Fmi2Status.warning),
                               int(Fmi2Status.discard), int(Fmi2Status.error))
_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
TIME_TOLERANCE = 1e-9
"""A doStep's current time may differ from the FMU's time by this fraction of the FMU's
time (a master that adds up steps drifts by rounding); never by a fraction of the step."""
PLAN_CACHE_SIZE = 128
"""Value-reference arrays whose read/write plans each FMU keeps per type (a host cycles
through a few; one that sends ever new arrays must not grow the FMU's memory)."""
PLAN_CACHE_LENGTH = 64
"""... each of at most this many value references (longer ones are planned at every call),
so that the caches of one FMU hold at most a few 100 kB."""
_GLOBALS_REFS = []
"""pythonfmu 0.7.0's loader (findClass) releases a reference to the slave script's
module dict that it never took, once per fmi2Instantiate; after two or three
instances in one process the dict is freed and the host crashes.  Each instance
takes one reference here to balance it (see tests/test_fmus.py, many instances)."""


def _remember(cache: dict, key, value) -> None:
    """Put ``key`` into a plan cache of at most ``PLAN_CACHE_SIZE`` entries, dropping the
    oldest one (dicts keep insertion order; the hot path stays a plain dict lookup)."""
    if len(key) > PLAN_CACHE_LENGTH:
        return
    if len(cache) >= PLAN_CACHE_SIZE:
        del cache[next(iter(cache))]
    cache[key] = value


class FmiCallError(Exception):
    """A call refused with an FMI status; ``logged``: the message is already in the log."""

    def __init__(self, message: str, fmi_status: int = ERROR, logged: bool = False):
        super().__init__(message)
        self.fmi_status, self.logged = fmi_status, logged


def source_digest(*roots: Path) -> str:
    """SHA-256 over the sources below ``roots`` (Python, and the C of the compiled plant
    step): changes whenever the FMU's code does."""
    h = hashlib.sha256()
    for root in roots:
        files = [root] if root.is_file() else sorted(f for f in root.rglob("*")
                                                     if f.suffix in (".py", ".c", ".h"))
        for f in files:
            if "__pycache__" in f.parts:
                continue
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()


_LOADED_DIGESTS = {}


def loaded_code_digest(*roots: Path) -> str:
    """``source_digest`` of the code this process loaded from ``roots``, computed at the first
    instance and kept for the process: the modules run as they were imported whatever
    happens to their files later, and further instances cost no walk over the sources."""
    digest = _LOADED_DIGESTS.get(roots)
    if digest is None:
        digest = _LOADED_DIGESTS[roots] = source_digest(*roots)
    return digest


class DeclaredSlave(Fmi2Slave):
    """Slave whose variables, checks and XML come from ``declarations``."""

    declarations: Declarations = None
    model_factory = None
    script_file: str = ""
    default_step = 1e-3
    default_stop = 4.0

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        module = sys.modules.get(type(self).__module__)
        if module is not None:
            _GLOBALS_REFS.append(vars(module))
        here = Path(__file__).resolve().parent
        roots = (here, Path(self.script_file)) if self.script_file else (here,)
        digest = loaded_code_digest(*roots)
        self.guid = uuid.uuid5(uuid.NAMESPACE_URL, f"{self.modelName}:{digest}")
        self.version = f"{__version__}+{digest[:10]}"
        self.default_experiment = DefaultExperiment(0.0, self.default_stop, self.default_step)
        self._input_names = self.declarations.names("input")
        self._parameter_names = self.declarations.names("parameter")
        self._by_vr = list(self.declarations)   # value reference = registration order
        types = ("Real", "Integer", "Boolean", "String")
        self._read_plans = {t: {} for t in types}    # FMI type -> value-reference tuple -> how to read
        self._write_plans = {t: {} for t in types}   # ... how to write
        self._reset()
        for var in self.declarations:
            self.register_variable(self._fmi_variable(var))

    def _reset(self):
        """Back to the freshly instantiated FMU (fmi2Instantiate, fmi2Reset)."""
        self.values = {v.name: v.start for v in self.declarations if v.causality in ("parameter", "input")}
        self._input_dict = None      # the inputs as the model gets them, None once one was set
        self.model = None
        self._model_stale = True     # parameters changed since the model was built
        self._inputs_fresh = False   # inputs changed since the outputs were computed
        self.phase = "instantiated"  # -> initialization -> stepping -> terminated
        self._error = None           # why the FMU is in its error state, if it is
        self._last_outputs = {}
        self.fmi2_time = 0.0         # the FMU's time: start time, then end of the last step
        self._discarded = None       # (time, step, inputs, model) of a step just discarded

    # --- refusals and the error state ------------------------------------------------
    def _refuse(self, msg: str) -> int:
        """Log an error and enter the error state (the first reason is kept)."""
        self.log(msg, Fmi2Status.error)
        if self._error is None:
            self._error = msg
        return ERROR

    def fmi2_enter_error_state(self, msg: str) -> None:
        """The runtime refused a call itself (an unsupported function, a NULL argument, a
        foreign FMU state): the same error state as the slave's own refusals."""
        self._refuse(msg)

    @property
    def fmi2_terminated(self) -> bool:
        """fmi2GetBooleanStatus(fmi2Terminated): the FMU cannot go on (its error state)."""
        return self._error is not None

    def _refuse_in_error_state(self, call: str) -> int:
        self.log(f"{call} refused: the FMU is in its error state since: {self._error} "
                 f"(restore a state saved before it with fmi2SetFMUstate, or call fmi2Reset)",
                 Fmi2Status.error)
        return ERROR

    def _expect_phase(self, call: str, *phases: str) -> int:
        """OK if the FMU is in one of ``phases`` and not in its error state, else ERROR."""
        if self._error is not None:
            return self._refuse_in_error_state(call)
        if self.phase not in phases:
            return self._refuse(f"{call} is not allowed now: the FMU is {self.phase} "
                                f"(allowed when {' or '.join(phases)})")
        return OK

    # --- variables -------------------------------------------------------------------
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
        if var.causality not in ("parameter", "input"):
            return self._refuse(f"{var.name} is a {var.causality}: it cannot be set; value {value!r} refused")
        try:
            value = var.check(value)
        except RangeError as e:
            if (var.causality == "input" and self.phase == "stepping" and isinstance(value, float)
                    and var.name in self.model.watched_inputs):
                # a measurement the model watches: a failed sensor sends it to its safe state
                # logged as a warning, but answered fmi2OK: strict hosts end a run on a returned
                # fmi2Warning, and the point is that the controller goes on to its safe state
                self.log(f"{e}; taken: the model's monitor judges it (safe state)", Fmi2Status.warning)
                self.values[var.name] = value
                self._inputs_fresh, self._input_dict = True, None
                return OK
            return self._refuse(f"{e}; value refused")
        if var.causality == "parameter":
            if self.phase in ("stepping", "terminated"):
                if var.fmi_variability != "tunable":
                    return self._refuse(f"{var.name} is a fixed parameter: it can only be set "
                                        f"before fmi2ExitInitializationMode; value {value!r} refused")
                try:
                    self.model.retune(var.name, value)
                except Exception as e:  # noqa: BLE001 - a refusal, not a crash of the host
                    return self._refuse(f"{var.name} = {value!r} refused: {e}")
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

    def _new_model(self, params):
        """A model for ``params``; it must be a ``model_protocol.Model``."""
        model = type(self).model_factory(params)
        missing = missing_members(model)
        if missing:
            raise TypeError(f"{type(model).__name__} is not a model the FMU can drive: it lacks "
                            f"{', '.join(missing)} (see model_protocol.Model and ModelDefaults)")
        return model

    def _ensure_model(self):
        if self.model is None or (self._model_stale and self.phase not in ("stepping", "terminated")):
            self.model = self._new_model(self._params())
            self._model_stale = False
            self._inputs_fresh = True

    def _refresh_outputs(self):
        """Outputs for the current inputs (the feedthrough runs once per change of inputs)."""
        self._ensure_model()
        model = self.model
        if self._inputs_fresh:
            model.feedthrough(self._inputs())   # its warnings go out with the next doStep
            self._inputs_fresh = False
        self._last_outputs = model.outputs

    def _output(self, name):
        try:
            self._refresh_outputs()
        except Exception as e:  # noqa: BLE001 - pythonfmu's path: never raise
            self._refuse(f"output {name} could not be computed: {e}")
        return self._last_outputs.get(name, 0)

    def _calculated(self, name):
        try:
            self._ensure_model()
            return self.model.calculated[name]
        except Exception as e:  # noqa: BLE001 - pythonfmu's path: never raise
            self._refuse(f"calculated parameter {name} could not be computed: {e}")
            return 0.0

    # --- FMI calls: getting and setting values (the project's runtime) ---------------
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
                self._refuse(f"fmi2Get{fmi_type}: {e}")
                raise FmiCallError(str(e), logged=True) from None
        outputs, model, items, pick = plan
        if model:
            try:
                if outputs:
                    self._refresh_outputs()
                else:
                    self._ensure_model()
            except Exception as e:  # noqa: BLE001 - inconsistent parameters, a failed feedthrough
                self._refuse(f"the outputs could not be computed: {e}")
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
        self._refuse("fmi2GetString: this FMU has no String variables")
        raise FmiCallError("no String variables", logged=True)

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
        if self._error is not None:
            return self._refuse_in_error_state(call)
        if self.phase == "terminated":
            return self._refuse(f"{call} after fmi2Terminate is not allowed")
        status, stored, taken = OK, self.values, False
        try:
            for (var, name, lo, hi), value in zip(self._write_plan(vrs, fmi_type), values):
                if var is None:                 # a bad value reference; name holds the error
                    return self._refuse(f"{call}: {name}")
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
        return self._refuse("fmi2SetString: this FMU has no String variables")

    # --- FMI calls: the call sequence ------------------------------------------------
    def fmi2_setup_experiment(self, start_time, stop_time, tolerance) -> int:
        status = self._expect_phase("fmi2SetupExperiment", "instantiated")
        if status == OK and not math.isfinite(start_time):
            return self._refuse(f"fmi2SetupExperiment: start time {start_time!r} is not finite")
        if status == OK:
            self.fmi2_time = start_time
        return status

    def fmi2_enter_initialization_mode(self) -> int:
        status = self._expect_phase("fmi2EnterInitializationMode", "instantiated")
        if status == OK:
            self.phase = "initialization"
        return status

    def fmi2_exit_initialization_mode(self) -> int:
        status = self._expect_phase("fmi2ExitInitializationMode", "initialization")
        if status != OK:
            return status
        try:
            self._ensure_model()
        except Exception as e:  # noqa: BLE001 - inconsistent parameters
            return self._refuse(f"parameters refused: {e}")
        self.phase = "stepping"
        return OK

    def fmi2_do_step(self, current_time, step_size) -> int:
        repeated = self._refuse_a_repeated_discard(current_time, step_size)
        if repeated is not None:
            return repeated
        status = self._do_step(current_time, step_size)
        self._discarded = (current_time, step_size, dict(self.values), self.model) if status == DISCARD else None
        return status

    def _refuse_a_repeated_discard(self, current_time, step_size):
        """ERROR for a step discarded before from the same state (the same model object: a
        restore builds a new one), inputs and parameters: it would be discarded again, and a
        host that retries it unchanged (fmusim does) would loop for ever; else None."""
        last = self._discarded
        if (last is None or self._error is not None or last[:2] != (current_time, step_size)
                or last[3] is not self.model or last[2] != self.values):
            return None
        return self._refuse(f"fmi2DoStep at t = {current_time:.9g} s of {step_size:.9g} s: this step was "
                            f"discarded before from the same state and inputs and would be again; take "
                            f"smaller steps (or restore a state saved before)")

    def _do_step(self, current_time, step_size) -> int:
        if self._error is not None:
            return self._refuse_in_error_state(f"fmi2DoStep at t = {current_time:.9g} s")
        if self.phase != "stepping":
            return self._refuse(f"fmi2DoStep called when the FMU is {self.phase}: only allowed "
                                f"after fmi2ExitInitializationMode and before fmi2Terminate")
        if not (math.isfinite(step_size) and step_size > 0 and math.isfinite(current_time)):
            return self._refuse(f"fmi2DoStep at t = {current_time!r} s: the communication step "
                                f"{step_size!r} s must be positive and finite")
        if abs(current_time - self.fmi2_time) > TIME_TOLERANCE * abs(self.fmi2_time):   # relative to t only
            return self._refuse(f"fmi2DoStep at t = {current_time:.12g} s, but the FMU is at t = "
                                f"{self.fmi2_time:.12g} s: a step must start where the last one ended "
                                f"(or at a state restored with fmi2SetFMUstate)")
        try:
            if self.model.uses_host_time:  # a source: time from the master, no drift
                self.model.advance(step_size, self._inputs(), t_end=current_time + step_size)
            else:
                self.model.advance(step_size, self._inputs())
        except FloatingPointError as e:
            self.log(f"step from t = {current_time:.9g} s of {step_size:.9g} s failed and was "
                     f"rolled back: {e}", Fmi2Status.discard)
            return DISCARD
        except Exception as e:  # noqa: BLE001 - any other failure refuses the step, not a crash of the host
            return self._refuse(f"step from t = {current_time:.9g} s of {step_size:.9g} s refused: {e}")
        self._inputs_fresh = True
        self.fmi2_time = current_time + step_size
        self._drain_messages()
        return OK

    def fmi2_terminate(self) -> int:
        status = self._expect_phase("fmi2Terminate", "stepping")
        if status != OK:
            return status
        self.phase = "terminated"
        self._drain_messages()                          # what the last outputs reported
        return OK

    def fmi2_reset(self) -> int:
        self._reset()
        return OK

    def _drain_messages(self) -> int:
        """Warnings the model raised (e.g. the controller's safe state) go to the host's log
        with status fmi2Warning (category logStatusWarning); the call that logs them still
        returns fmi2OK, since the FMU goes on (in its safe state) and strict hosts (fmusim,
        OMSimulator) end the run on a returned fmi2Warning.  Returns how many there were."""
        messages = self.model.messages
        n = 0
        while messages:
            self.log(messages.pop(0), Fmi2Status.warning)
            n += 1
        return n

    # --- FMU state: all of it, not only the registered variables ---------------------
    def _get_fmu_state(self):
        current = self.model is not None and not self._model_stale
        return {"guid": str(self.guid), "values": dict(self.values), "phase": self.phase,
                "error": self._error, "model": self.model.get_state() if current else None,
                "inputs_fresh": self._inputs_fresh, "time": self.fmi2_time}

    def _saved_here(self, state) -> bool:
        """The state carries this FMU's GUID (``_get_fmu_state`` puts it in)."""
        return isinstance(state, dict) and state.get("guid") == str(self.guid)

    def _set_fmu_state(self, state) -> int:
        """All or nothing: the restored model is built aside and only then takes over."""
        if not self._saved_here(state):
            return self._refuse("FMU state refused: it was not saved by this FMU (GUID "
                                f"{state.get('guid') if isinstance(state, dict) else None!r}, "
                                f"this FMU {str(self.guid)!r})")
        try:
            values = dict(state["values"])
            if state["model"] is None:   # saved before the model was built (or while stale)
                model, stale, fresh = None, True, self._inputs_fresh
            else:
                model, stale, fresh = self._new_model(self._params(values)), False, state["inputs_fresh"]
                model.set_state(state["model"])
            phase, error, time = state["phase"], state["error"], state["time"]
        except Exception as e:  # noqa: BLE001 - a state that does not restore is refused, the FMU as it was
            return self._refuse(f"FMU state could not be restored: {e!r}")
        self.values, self.model, self._model_stale, self._inputs_fresh = values, model, stale, fresh
        self._input_dict = None
        self.phase, self._error, self.fmi2_time = phase, error, time
        return OK

    def fmi2_get_state(self):
        return self._get_fmu_state()

    def fmi2_set_state(self, state) -> int:
        return self._set_fmu_state(state)

    def fmi2_serialize(self, state) -> bytes:
        return self._fmu_state_to_bytes(state)

    def fmi2_deserialize(self, data: bytes):
        try:
            state = self._fmu_state_from_bytes(data)
            if not self._saved_here(state):
                raise ValueError("it carries another FMU's GUID, or none")
            return state
        except ValueError as e:
            self._refuse(f"fmi2DeSerializeFMUstate: not a serialized state of this FMU: {e}")
            raise FmiCallError("not a serialized state", logged=True) from None

    # --- pythonfmu's runtime (win64, or no C compiler at build time) -----------------
    def enter_initialization_mode(self):
        self.fmi2_enter_initialization_mode()

    def exit_initialization_mode(self):
        self.fmi2_exit_initialization_mode()

    def do_step(self, current_time, step_size):
        return self.fmi2_do_step(current_time, step_size) <= WARNING

    # --- modelDescription ------------------------------------------------------------
    def to_xml(self, model_options=dict()):
        return extend_model_description(super().to_xml(model_options), list(self.declarations))
