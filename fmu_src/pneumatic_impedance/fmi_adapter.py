"""The one module that knows pythonfmu: a slave class driven by declarations.

A concrete FMU names its ``declarations`` (``declarations.Declarations``) and a
``model_factory`` (parameters dict -> model).  The model is plain Python with
``outputs`` (dict), ``advance(h, inputs)``, ``feedthrough(inputs)``,
``retune(name, value)``, ``get_state()`` and ``set_state(state)``.  This class
only copies values in and out, checks ranges and the FMI call sequence, and
writes the modelDescription extras (units, ranges, enumerations, dependencies).

No Python exception may leave this class: pythonfmu 0.7 turns one into fmi2Fatal
and frees the Python instance, after which the next call crashes the host.  So
a refused value is logged (status error, naming the variable, the value and the
allowed range) and not stored, and the FMU then refuses to step: the next
fmi2DoStep logs the reason and returns fmi2Discard.
"""
from __future__ import annotations

import hashlib
import sys
import uuid
from pathlib import Path
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from pythonfmu.default_experiment import DefaultExperiment

from . import __version__
from .declarations import UNITS, Declarations, RangeError

_TYPES = {"Real": Real, "Integer": Integer, "Boolean": Boolean}
_GLOBALS_REFS = []
"""pythonfmu 0.7.0's loader (findClass) releases a reference to the slave script's
module dict that it never took, once per fmi2Instantiate; after two or three
instances in one process the dict is freed and the host crashes.  Each instance
takes one reference here to balance it (see tests/test_fmus.py, many instances)."""
_BASE_UNITS = ("kg", "m", "s", "A", "K")


def source_digest(*roots: Path) -> str:
    """SHA-256 over the Python sources below ``roots``: changes whenever the FMU's code does."""
    h = hashlib.sha256()
    for root in roots:
        files = [root] if root.is_file() else sorted(root.rglob("*.py"))
        for f in files:
            if "__pycache__" in f.parts:
                continue
            h.update(f.name.encode())
            h.update(f.read_bytes())
    return h.hexdigest()


class DeclaredSlave(Fmi2Slave):
    """pythonfmu slave whose variables, checks and XML come from ``declarations``."""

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
        digest = source_digest(here, Path(self.script_file)) if self.script_file else source_digest(here)
        self.guid = uuid.uuid5(uuid.NAMESPACE_URL, f"{self.modelName}:{digest}")
        self.version = f"{__version__}+{digest[:10]}"
        self.default_experiment = DefaultExperiment(0.0, self.default_stop, self.default_step)
        self.values = {v.name: v.start for v in self.declarations if v.causality in ("parameter", "input")}
        self._input_names = self.declarations.names("input")
        self._parameter_names = self.declarations.names("parameter")
        self.model = None
        self._model_stale = True     # parameters changed since the model was built
        self._inputs_fresh = False   # inputs changed since the outputs were computed
        self.phase = "instantiated"  # -> initialization -> stepping
        self._error = None           # why the FMU refuses to step, if it does
        self._last_outputs = {}
        for var in self.declarations:
            self.register_variable(self._fmi_variable(var))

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

    def _refuse(self, msg: str) -> None:
        """Log an error and remember it: the FMU will not step until it is cleared."""
        self.log(msg, Fmi2Status.error)
        self._error = msg

    def _set(self, var, value):
        try:
            value = var.check(value)
        except RangeError as e:
            return self._refuse(f"{e}; value refused")
        if var.causality == "parameter":
            if self.phase == "stepping":
                if var.fmi_variability != "tunable":
                    return self._refuse(f"{var.name} is a fixed parameter: it can only be set "
                                        f"before fmi2ExitInitializationMode; value {value!r} refused")
                try:
                    self.model.retune(var.name, value)
                except Exception as e:  # noqa: BLE001 - never let an exception reach pythonfmu
                    return self._refuse(f"{var.name} = {value!r} refused: {e}")
            else:
                self._model_stale = True
        else:
            self._inputs_fresh = True
        self.values[var.name] = value

    def _inputs(self):
        return {n: self.values[n] for n in self._input_names}

    def _params(self):
        return {n: self.values[n] for n in self._parameter_names}

    def _ensure_model(self):
        if self.model is None or (self._model_stale and self.phase != "stepping"):
            self.model = type(self).model_factory(self._params())
            self._model_stale = False
            self._inputs_fresh = True

    def _output(self, name):
        try:
            self._ensure_model()
            if self._inputs_fresh:
                self.model.feedthrough(self._inputs())
                self._inputs_fresh = False
                self._drain_messages()
            self._last_outputs = self.model.outputs
        except Exception as e:  # noqa: BLE001 - never let an exception reach pythonfmu
            self._refuse(f"output {name} could not be computed: {e}")
        return self._last_outputs.get(name, 0)

    def _calculated(self, name):
        try:
            self._ensure_model()
            return self.model.calculated[name]
        except Exception as e:  # noqa: BLE001
            self._refuse(f"calculated parameter {name} could not be computed: {e}")
            return 0.0

    # --- FMI calls -------------------------------------------------------------------
    def enter_initialization_mode(self):
        self.phase = "initialization"

    def exit_initialization_mode(self):
        try:
            self._ensure_model()
        except Exception as e:  # noqa: BLE001
            self._refuse(f"parameters refused: {e}")
        self.phase = "stepping"

    def do_step(self, current_time, step_size):
        if self.phase != "stepping":
            self._refuse(f"fmi2DoStep called before fmi2ExitInitializationMode "
                         f"(state: {self.phase})")
        if self._error is not None:
            self.log(f"step from t = {current_time:.9g} s refused: {self._error}", Fmi2Status.error)
            return False
        try:
            if getattr(self.model, "uses_host_time", False):  # a source: time from the master, no drift
                self.model.advance(step_size, self._inputs(), t_end=current_time + step_size)
            else:
                self.model.advance(step_size, self._inputs())
        except FloatingPointError as e:
            self.log(f"step from t = {current_time:.9g} s of {step_size:.9g} s failed and was "
                     f"rolled back: {e}", Fmi2Status.discard)
            return False
        except Exception as e:  # noqa: BLE001
            self._refuse(f"step from t = {current_time:.9g} s of {step_size:.9g} s refused: {e}")
            return False
        self._inputs_fresh = True
        self._drain_messages()
        return True

    def _drain_messages(self):
        """Warnings the model raised (e.g. the controller's safe state) go to the host's log."""
        messages = getattr(self.model, "messages", None)
        while messages:
            self.log(messages.pop(0), Fmi2Status.warning)

    # --- FMU state: all of it, not only the registered variables ---------------------
    def _get_fmu_state(self):
        return {"values": dict(self.values), "phase": self.phase, "error": self._error,
                "model": self.model.get_state() if self.model is not None else None,
                "inputs_fresh": self._inputs_fresh}

    def _set_fmu_state(self, state):
        try:
            self.values = dict(state["values"])
            self.phase, self._error = state["phase"], state["error"]
            self.model = type(self).model_factory(self._params())
            self._model_stale = False
            if state["model"] is not None:
                self.model.set_state(state["model"])
            self._inputs_fresh = state["inputs_fresh"]
        except Exception as e:  # noqa: BLE001
            self._refuse(f"FMU state could not be restored: {e}")

    # --- modelDescription ------------------------------------------------------------
    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        decls = list(self.declarations)
        index = {v.name: i + 1 for i, v in enumerate(decls)}
        # attributes pythonfmu does not write
        for sv, var in zip(root.find("ModelVariables"), decls):
            child = sv[0]
            if var.type == "Real":
                child.set("unit", var.unit)
                for key in ("min", "max", "nominal"):
                    value = getattr(var, key)
                    if value is not None:
                        child.set(key, f"{value:.16g}")
            elif var.type == "Integer":
                for key in ("min", "max"):
                    value = getattr(var, key)
                    if value is not None:
                        child.set(key, str(int(value)))
        # UnitDefinitions and TypeDefinitions right after <CoSimulation>
        pos = list(root).index(root.find("CoSimulation")) + 1
        units = Element("UnitDefinitions")
        for name in sorted({v.unit for v in decls if v.type == "Real"}):
            u = SubElement(units, "Unit", name=name)
            SubElement(u, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        root.insert(pos, units)
        # ModelStructure with the real dependencies
        structure = root.find("ModelStructure")
        for child in list(structure):
            structure.remove(child)
        outputs = SubElement(structure, "Outputs")
        initial = SubElement(structure, "InitialUnknowns")
        params = [str(index[v.name]) for v in decls if v.causality == "parameter"]
        for var in decls:
            if var.causality == "output":
                deps = " ".join(str(index[n]) for n in var.depends_on)
                SubElement(outputs, "Unknown", index=str(index[var.name]), dependencies=deps)
        for var in decls:  # InitialUnknowns: outputs and calculated parameters, in index order
            if var.causality == "output":
                SubElement(initial, "Unknown", index=str(index[var.name]),
                           dependencies=" ".join(params + [str(index[n]) for n in var.depends_on]))
            elif var.causality == "calculatedParameter":
                SubElement(initial, "Unknown", index=str(index[var.name]), dependencies=" ".join(params))
        return root
