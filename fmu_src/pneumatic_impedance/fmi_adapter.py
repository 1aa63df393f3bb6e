"""The module that knows the FMI calls: a slave class driven by declarations.

A concrete FMU names its ``declarations`` (``declarations.Declarations``) and a
``model_factory`` (parameters dict -> model).  The model is plain Python, a
``model_protocol.Model`` (outputs, advance, feedthrough, retune, get_state,
set_state, and the optional parts that ``ModelDefaults`` gives).  This class
only copies values in and out and checks ranges (``value_access``), checks the FMI
call sequence (``call_sequence``), and writes the modelDescription extras (units,
ranges, dependencies).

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
import sys
import uuid
from pathlib import Path

from pythonfmu import Fmi2Slave
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from . import __version__
from .call_sequence import DISCARD, ERROR, OK, WARNING, CallSequence, FmiCallError
from .declarations import Declarations
from .model_description import extend_model_description
from .model_protocol import missing_members
from .value_access import PLAN_CACHE_LENGTH, PLAN_CACHE_SIZE, ValueAccess, _remember

__all__ = ["DeclaredSlave", "FmiCallError", "OK", "WARNING", "DISCARD", "ERROR", "TIME_TOLERANCE",
           "PLAN_CACHE_SIZE", "PLAN_CACHE_LENGTH", "_remember", "source_digest", "loaded_code_digest"]
TIME_TOLERANCE = 1e-9
"""A doStep's current time may differ from the FMU's time by this fraction of the FMU's
time (a master that adds up steps drifts by rounding); never by a fraction of the step."""
_GLOBALS_REFS = []
"""pythonfmu 0.7.0's loader (findClass) releases a reference to the slave script's
module dict that it never took, once per fmi2Instantiate; after two or three
instances in one process the dict is freed and the host crashes.  Each instance
takes one reference here to balance it (see tests/test_fmus.py, many instances)."""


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


class DeclaredSlave(ValueAccess, Fmi2Slave):
    """Slave whose variables, checks and XML come from ``declarations``: the values through
    ``ValueAccess``, the call sequence in ``sequence`` (a ``CallSequence``); this class owns
    the model and the FMI calls that move the instance on (initialisation, doStep, the FMU
    state)."""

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
        self.sequence = CallSequence(self.log)
        self._init_values()
        self._reset()
        for var in self.declarations:
            self.register_variable(self._fmi_variable(var))

    def _reset(self):
        """Back to the freshly instantiated FMU (fmi2Instantiate, fmi2Reset)."""
        self._reset_values()
        self.sequence.reset()
        self.model = None
        self._model_stale = True     # parameters changed since the model was built
        self.fmi2_time = 0.0         # the FMU's time: start time, then end of the last step
        self._discarded = None       # (time, step, inputs, model) of a step just discarded

    @property
    def phase(self) -> str:
        """Where the FMU is in the call sequence (``CallSequence.phase``)."""
        return self.sequence.phase

    # --- the error state ---------------------------------------------------------------
    def fmi2_enter_error_state(self, msg: str) -> None:
        """The runtime refused a call itself (an unsupported function, a NULL argument, a
        foreign FMU state): the same error state as the slave's own refusals."""
        self.sequence.refuse(msg)

    @property
    def fmi2_terminated(self) -> bool:
        """fmi2GetBooleanStatus(fmi2Terminated): the FMU cannot go on (its error state)."""
        return self.sequence.error is not None

    # --- the model ---------------------------------------------------------------------
    def _new_model(self, params):
        """A model for ``params``; it must be a ``model_protocol.Model``."""
        model = type(self).model_factory(params)
        missing = missing_members(model)
        if missing:
            raise TypeError(f"{type(model).__name__} is not a model the FMU can drive: it lacks "
                            f"{', '.join(missing)} (see model_protocol.Model and ModelDefaults)")
        return model

    def _ensure_model(self):
        if self.model is None or (self._model_stale and self.sequence.phase not in ("stepping", "terminated")):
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

    # --- FMI calls: the call sequence ------------------------------------------------
    def fmi2_setup_experiment(self, start_time, stop_time, tolerance) -> int:
        status = self.sequence.expect("fmi2SetupExperiment", "instantiated")
        if status == OK and not math.isfinite(start_time):
            return self.sequence.refuse(f"fmi2SetupExperiment: start time {start_time!r} is not finite")
        if status == OK:
            self.fmi2_time = start_time
        return status

    def fmi2_enter_initialization_mode(self) -> int:
        status = self.sequence.expect("fmi2EnterInitializationMode", "instantiated")
        if status == OK:
            self.sequence.enter("initialization")
        return status

    def fmi2_exit_initialization_mode(self) -> int:
        status = self.sequence.expect("fmi2ExitInitializationMode", "initialization")
        if status != OK:
            return status
        try:
            self._ensure_model()
        except Exception as e:  # noqa: BLE001 - inconsistent parameters
            return self.sequence.refuse(f"parameters refused: {e}")
        self.sequence.enter("stepping")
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
        if (last is None or self.sequence.error is not None or last[:2] != (current_time, step_size)
                or last[3] is not self.model or last[2] != self.values):
            return None
        return self.sequence.refuse(f"fmi2DoStep at t = {current_time:.9g} s of {step_size:.9g} s: this step was "
                            f"discarded before from the same state and inputs and would be again; take "
                            f"smaller steps (or restore a state saved before)")

    def _do_step(self, current_time, step_size) -> int:
        status = self.sequence.expect_step(current_time)
        if status != OK:
            return status
        if not (math.isfinite(step_size) and step_size > 0 and math.isfinite(current_time)):
            return self.sequence.refuse(f"fmi2DoStep at t = {current_time!r} s: the communication step "
                                f"{step_size!r} s must be positive and finite")
        if abs(current_time - self.fmi2_time) > TIME_TOLERANCE * abs(self.fmi2_time):   # relative to t only
            return self.sequence.refuse(f"fmi2DoStep at t = {current_time:.12g} s, but the FMU is at t = "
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
            return self.sequence.refuse(f"step from t = {current_time:.9g} s of {step_size:.9g} s refused: {e}")
        self._inputs_fresh = True
        self.fmi2_time = current_time + step_size
        self._drain_messages()
        return OK

    def fmi2_terminate(self) -> int:
        status = self.sequence.expect("fmi2Terminate", "stepping")
        if status != OK:
            return status
        self.sequence.enter("terminated")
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
        return {"guid": str(self.guid), "values": dict(self.values), "phase": self.sequence.phase,
                "error": self.sequence.error, "model": self.model.get_state() if current else None,
                "inputs_fresh": self._inputs_fresh, "time": self.fmi2_time}

    def _saved_here(self, state) -> bool:
        """The state carries this FMU's GUID (``_get_fmu_state`` puts it in)."""
        return isinstance(state, dict) and state.get("guid") == str(self.guid)

    def _set_fmu_state(self, state) -> int:
        """All or nothing: the restored model is built aside and only then takes over."""
        if not self._saved_here(state):
            return self.sequence.refuse("FMU state refused: it was not saved by this FMU (GUID "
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
            return self.sequence.refuse(f"FMU state could not be restored: {e!r}")
        self.values, self.model, self._model_stale, self._inputs_fresh = values, model, stale, fresh
        self._input_dict = None
        self.sequence.phase, self.sequence.error, self.fmi2_time = phase, error, time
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
            self.sequence.refuse(f"fmi2DeSerializeFMUstate: not a serialized state of this FMU: {e}")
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
