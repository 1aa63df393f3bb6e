"""A thin handle on one FMU instance through fmpy's FMU2Slave: value references
by name, one place that checks every call and turns a failure into an error that
names the FMU, the call, the time and the FMU's own log text."""
from __future__ import annotations

import atexit
import hashlib
import io
import shutil
import tempfile
import zipfile
from ctypes import CFUNCTYPE, addressof, byref, c_double, c_int, c_size_t, c_uint, c_void_p, cast
from pathlib import Path

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (FMU2Slave, fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                       fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
from fmpy import calloc, free

from .fmpy_private import raw_function

STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
C_TYPES = {"Real": c_double, "Integer": c_int, "Boolean": c_int}
_UNPACKED: dict = {}
"""SHA-256 of an .fmu file -> (folder it is unpacked in, its model description), once per
process: later instances of the same FMU skip unpacking, and the FMU's runtime, which
names the loaded code after that folder, finds its code already loaded.  A rebuilt FMU
has other bytes, hence its own folder and its own code.  An FMU that can be instantiated
only once per process gets a folder (a library) of its own for every instance."""


def _unpack(data: bytes) -> tuple:
    folder = tempfile.mkdtemp(prefix="fmu_")
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        z.extractall(folder)
    return folder, read_model_description(folder)


_DIGESTS: dict = {}
"""(path, size, mtime, inode, device) of an .fmu file -> its SHA-256, so that a later
instance of an unchanged file skips reading and hashing it (a rewritten or replaced file
has another mtime or inode, hence is hashed again)."""


def _file_key(path: Path):
    st = path.stat()
    return str(path.resolve()), st.st_size, st.st_mtime_ns, st.st_ino, st.st_dev


def _unpacked(path: Path) -> tuple:
    """(folder, model description, shared): ``shared`` folders stay for later instances."""
    key = _file_key(path)
    hit = _UNPACKED.get(_DIGESTS.get(key))
    if hit is not None and _library(*hit).is_file():
        return hit + (True,)
    data = path.read_bytes()                 # hashed and unpacked from the same bytes
    digest = hashlib.sha256(data).hexdigest()
    if _file_key(path) == key:               # unchanged while it was read
        _DIGESTS[key] = digest
    hit = _UNPACKED.get(digest)
    if hit is not None and _library(*hit).is_file():
        return hit + (True,)
    folder, md = _unpack(data)
    if md.coSimulation is not None and md.coSimulation.canBeInstantiatedOnlyOncePerProcess:
        return folder, md, False
    _UNPACKED[digest] = (folder, md)
    return folder, md, True


_LOADED_SLAVES: dict = {}
"""(unpacked folder, instance name) -> fmpy FMU2Slaves whose instance was freed, their library
still loaded: fmpy loads each of the FMI functions anew per FMU2Slave (4 ms, more than a 4 s
run of the standalone FMUs takes), so a later instance of the same FMU takes one of these."""


def _loaded_slave(folder: str, name: str):
    """An FMU2Slave of ``folder`` for instance ``name`` with its library loaded, or None."""
    free = _LOADED_SLAVES.get((folder, name))
    try:
        return free.pop() if free else None
    except IndexError:        # another thread took the last one
        return None


_LIBRARIES: dict = {}
"""Unpacked folder -> the path of its binary found there (searched once per folder)."""


def _library(folder: str, md) -> Path:
    found = _LIBRARIES.get(folder)
    if found is None:
        binaries = Path(folder) / "binaries"
        hits = list(binaries.glob(f"*/{md.coSimulation.modelIdentifier}.*")) if md.coSimulation else []
        found = hits[0] if hits else binaries / "missing"
        if hits:
            _LIBRARIES[folder] = found
    return found


@atexit.register
def _remove_unpacked() -> None:
    for folder, _ in _UNPACKED.values():
        shutil.rmtree(folder, ignore_errors=True)


class CoSimulationError(RuntimeError):
    """An FMU call failed; carries the FMU instance, the call, the time and the log."""

    def __init__(self, fmu: str, call: str, time: float, status: str, log: list):
        self.fmu, self.call, self.time, self.status, self.log = fmu, call, time, status, log
        text = "; ".join(msg for _, _, msg in log[-5:]) or "(the FMU logged nothing)"
        super().__init__(f"FMU '{fmu}': {call} failed with status {status} at t = {time:.9g} s: {text}")


class FmuHandle:
    """One instantiated co-simulation FMU."""

    def __init__(self, name: str, path: Path | str, on_log=None):
        """``on_log(instance, status, category, message)``, if given, sees every message the
        FMU logs as it comes (the master passes it on so a caller can stream them)."""
        self.name = name
        self.on_log = on_log
        self.path = Path(path)
        self._unzipdir, self.md, self._shared = _unpacked(self.path)
        self.variables = {v.name: v for v in self.md.modelVariables}
        self.log: list = []
        self._callbacks = fmi2CallbackFunctions()  # kept alive as long as the instance
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            self.fmu = _loaded_slave(self._unzipdir, name) if self._shared else None
            if self.fmu is None:
                self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self._unzipdir,
                                     modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        except Exception as e:  # noqa: BLE001 - fmpy's "Cannot find shared library", an OSError of dlopen
            raise CoSimulationError(name, "loading its binary", 0.0, "error",
                                    [("error", "", str(e).splitlines()[0] if str(e) else type(e).__name__)]) from None
        self.time = 0.0
        self.call("instantiate", self.fmu.instantiate, callbacks=self._callbacks, loggingOn=True)
        self.fmu.setDebugLogging(True, [])
        self._do_step = raw_function(self.fmu, "fmi2DoStep")   # raw ctypes function, for step()
        self._slot = None                                   # the state kept by save_state()
        self._has_failed = False                            # a call failed: no fmi2Terminate at close
        self._stepping = False                              # initialization done: fmi2Terminate allowed

    def _logger(self, env, instance, status, category, message):
        # an FMI log message is a printf format: the FMU writes a literal '%' as '%%'
        entry = (STATUS[status] if 0 <= status < len(STATUS) else str(status),
                 (category or b"").decode(errors="replace"),
                 (message or b"").decode(errors="replace").replace("%%", "%"))
        self.log.append(entry)
        if self.on_log is not None:
            try:
                self.on_log(self.name, *entry)
            except Exception:  # noqa: BLE001 - a caller's printer must not break the FMU's call
                pass

    # --- calls -----------------------------------------------------------------------
    def call(self, what: str, fn, *args, **kwargs):
        """Run one FMI call; failures become CoSimulationError."""
        try:
            result = fn(*args, **kwargs)
            if fn == self.fmu.exitInitializationMode:
                self._stepping = True
            return result
        except FMICallException as e:
            raise self._failure(e.function, e.status) from e
        except OSError as e:  # a crash inside the FMU's library
            raise CoSimulationError(self.name, what, self.time, "crash", self.log + [("", "", str(e))]) from e

    def _failure(self, call: str, status: int) -> CoSimulationError:
        self._has_failed = True
        return CoSimulationError(self.name, call, self.time,
                                 STATUS[status] if 0 <= status < len(STATUS) else str(status), self.log)

    def failed(self, call: str, status: int):
        """Raise the CoSimulationError of a raw call that returned ``status``."""
        raise self._failure(call, status)

    def step(self, t: float, h: float) -> None:
        """fmi2DoStep without fmpy's per-call wrapper (the master's hot path)."""
        status = self._do_step(self.fmu.component, t, h, 1)
        if status > 1:
            self.failed("fmi2DoStep", status)

    def save_state(self) -> None:
        """fmi2GetFMUstate into the one state this handle keeps (the previous one is freed
        first: some FMUs, pythonfmu's among them, overwrite a state passed for reuse and leak it)."""
        if self._slot is None:
            self._slot = c_void_p()
        elif self._slot.value:
            raw_function(self.fmu, "fmi2FreeFMUstate")(self.fmu.component, byref(self._slot))
        status = raw_function(self.fmu, "fmi2GetFMUstate")(self.fmu.component, byref(self._slot))
        if status > 1:
            self.failed("fmi2GetFMUstate", status)

    def restore_state(self) -> None:
        """fmi2SetFMUstate to the state of the last save_state()."""
        status = raw_function(self.fmu, "fmi2SetFMUstate")(self.fmu.component, self._slot)
        if status > 1:
            self.failed("fmi2SetFMUstate", status)

    def ports(self, names, write: bool) -> list:
        """``names`` as one Port per FMI type (Real, Integer, Boolean), in order of first use."""
        by_kind: dict = {}
        for name in names:
            by_kind.setdefault(self.kind(name), []).append(name)
        return [Port(self, kind, group, write) for kind, group in by_kind.items()]

    def vr(self, name: str) -> int:
        try:
            return self.variables[name].valueReference
        except KeyError:
            raise KeyError(f"FMU '{self.name}' has no variable {name!r}") from None

    def kind(self, name: str) -> str:
        t = self.variables[name].type
        return "Integer" if t == "Enumeration" else t

    def set(self, values: dict) -> None:
        """Set variables by name, grouped by type."""
        groups: dict = {}
        for name, value in values.items():
            groups.setdefault(self.kind(name), ([], []))
            groups[self.kind(name)][0].append(self.vr(name))
            groups[self.kind(name)][1].append(value)
        for kind, (vrs, vals) in groups.items():
            if kind == "Real":
                self.call("fmi2SetReal", self.fmu.setReal, vrs, [float(v) for v in vals])
            elif kind == "Integer":
                self.call("fmi2SetInteger", self.fmu.setInteger, vrs, [int(v) for v in vals])
            elif kind == "Boolean":
                self.call("fmi2SetBoolean", self.fmu.setBoolean, vrs, [bool(v) for v in vals])
            else:
                raise TypeError(f"{self.name}: cannot set {kind} variables")

    def get(self, names) -> list:
        """Values of variables by name (in order)."""
        out = [None] * len(names)
        by_kind: dict = {}
        for i, name in enumerate(names):
            by_kind.setdefault(self.kind(name), []).append(i)
        for kind, idx in by_kind.items():
            vrs = [self.vr(names[i]) for i in idx]
            getter = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger,
                      "Boolean": self.fmu.getBoolean}[kind]
            for i, v in zip(idx, self.call(f"fmi2Get{kind}", getter, vrs)):
                out[i] = v
        return out

    def names(self, causality: str) -> list:
        return [v.name for v in self.md.modelVariables if v.causality == causality]

    def output_dependencies(self) -> dict:
        """Output name -> set of input names it depends on directly (modelDescription); an
        output without a ``dependencies`` attribute depends on every input (FMI 2.0)."""
        inputs = set(self.names("input"))
        deps = {}
        for unknown in self.md.outputs:
            listed = unknown.dependencies
            deps[unknown.variable.name] = (inputs if listed is None
                                           else {d.name for d in listed} & inputs)
        return deps

    def __enter__(self) -> "FmuHandle":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._stepping and not self._has_failed:   # else fmi2Terminate would only be refused
            try:                                      # (in initialization, or in the error state)
                self.fmu.terminate()
            except Exception:  # noqa: BLE001 - closing goes on: the instance is freed below whatever this did
                pass
        try:
            if self._slot is not None and self._slot.value:
                raw_function(self.fmu, "fmi2FreeFMUstate")(self.fmu.component, byref(self._slot))
            self.fmu.fmi2FreeInstance(self.fmu.component)
        finally:
            if self._shared:          # a shared folder stays for later instances (_UNPACKED),
                _LOADED_SLAVES.setdefault((self._unzipdir, self.name), []).append(self.fmu)   # its library too
            else:
                self.fmu.freeLibrary()
                shutil.rmtree(self._unzipdir, ignore_errors=True)


_LEAN = CFUNCTYPE(c_int)


def lean_function(fn):
    """The C function of the ctypes function ``fn`` (fmpy's, whose argtypes check and convert
    every argument at every call) without argtypes: called with ctypes objects of the
    function's own C types (``c_void_p``, ``c_size_t``, ``c_double``, ``c_int``), it passes
    them on as they are; returns the C int it returns (an fmi2Status)."""
    lean = _LEAN(cast(fn, c_void_p).value)
    lean.argtypes = None
    return lean


class Port:
    """A fixed list of variables of one FMU and one type, exchanged through pre-allocated
    ctypes arrays by the raw fmi2Get/fmi2Set function: no allocation per call (fmpy's
    wrappers build two arrays and a list each time)."""

    def __init__(self, handle: FmuHandle, kind: str, names: list, write: bool):
        if kind not in C_TYPES:
            raise TypeError(f"{handle.name}: cannot exchange {kind} variables")
        self.handle, self.kind, self.names, self.n = handle, kind, list(names), len(names)
        self.vr = (c_uint * self.n)(*[handle.vr(n) for n in names])
        self.values = (C_TYPES[kind] * self.n)()
        self.call_name = f"fmi2{'Set' if write else 'Get'}{kind}"
        fn = lean_function(raw_function(handle.fmu, self.call_name))
        # the arguments converted once, as the C types they are passed as: ctypes then only
        # passes them on (with no argtypes to check them against: half the cost of a call)
        args = (c_void_p(handle.fmu.component), c_void_p(addressof(self.vr)), c_size_t(self.n),
                c_void_p(addressof(self.values)))
        self.function, self.arguments = fn, args
        """The raw call and its converted arguments: ``function(*arguments)`` is the FMI call
        and returns its status (for a stepping loop that checks the status itself)."""
        self._call = lambda: fn(*args)

    def transfer(self) -> None:
        """Read the FMU's values into ``values``, or write ``values`` to it."""
        status = self._call()
        if status > 1:
            self.handle.failed(self.call_name, status)
