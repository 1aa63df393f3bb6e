"""A model's C run directly through ctypes, as a ``model_protocol.Model``.

``CompiledModel`` drives the C of one model (``native_model.h``) the way the FMI layer does
(values by value reference, the state copied back on a discarded step), behind the same
interface as the Python model it mirrors.  The tests run it beside the Python model, and
under the Python FMU adapter, and require the same results bit for bit.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from pathlib import Path

from ..c_compiler import find_compiler
from .generate import HERE, MODELS, PACKAGE, NativeModel, write_header

CFLAGS = ("-O2", "-std=c99", "-fno-builtin", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra")
"""As the plant's compiled step (plant/compiled.py): no fused multiply-add, libm's own
functions, no value-changing optimisation: the C computes what CPython computes."""
INCLUDE_DIRS = (HERE, PACKAGE / "native")
COMMON_SOURCES = (HERE / "nm_context.c",)
NM_OK, NM_DISCARD, NM_ERROR = 0, 2, 3
MAX_MESSAGES, MESSAGE_LENGTH, ERROR_LENGTH = 32, 1024, 1024


class CompileError(RuntimeError):
    """The model's C could not be compiled."""


class NmVariable(ctypes.Structure):
    _fields_ = [("name", ctypes.c_char_p), ("type", ctypes.c_int), ("causality", ctypes.c_int),
                ("variability", ctypes.c_int), ("min", ctypes.c_double), ("max", ctypes.c_double),
                ("start", ctypes.c_double), ("unit", ctypes.c_char_p), ("range_text", ctypes.c_char_p)]


class NmMessages(ctypes.Structure):
    _fields_ = [("count", ctypes.c_int), ("dropped", ctypes.c_int),
                ("text", (ctypes.c_char * MESSAGE_LENGTH) * MAX_MESSAGES)]


class NmContext(ctypes.Structure):
    _fields_ = [("values", ctypes.POINTER(ctypes.c_double)), ("messages", ctypes.POINTER(NmMessages)),
                ("error", ctypes.c_char * ERROR_LENGTH)]


def model_sources(model: NativeModel, generated: Path) -> list:
    """The C files of ``model``'s library (its header written into ``generated``)."""
    write_header(model, generated)
    return [*model.sources, *COMMON_SOURCES]


def compile_direct(role: str, folder: Path | None = None) -> Path:
    """Compile ``role``'s model with the direct entry points (``nm_direct.c``) into a shared
    library in ``folder`` (by default a cache folder named after the sources' digest)."""
    model = MODELS[role]
    cc = find_compiler()
    if not cc:
        raise CompileError("no C compiler (cc or gcc) on PATH")
    with tempfile.TemporaryDirectory(prefix="nm-gen-") as scratch:
        generated = Path(scratch)
        sources = [*model_sources(model, generated), HERE / "nm_direct.c"]
        digest = hashlib.sha256()
        # everything the compiler reads: the sources, the generated header and the headers and C
        # beside the sources and in the include folders (a model's C may include another .c of
        # its folder, as the plant's includes simulator.c)
        folders = {*INCLUDE_DIRS, generated, PACKAGE / "plant" / "native", *(Path(f).parent for f in sources)}
        for f in [*sources, *sorted(p for d in folders for p in Path(d).glob("*.[ch]"))]:
            digest.update(Path(f).read_bytes())
        folder = Path(folder) if folder else Path(tempfile.gettempdir()) / "pneumatic-nm" / digest.hexdigest()[:16]
        folder.mkdir(parents=True, exist_ok=True)
        out = folder / f"{model.model_name}_direct.so"
        if out.exists():
            return out
        tmp = out.with_suffix(f".{os.getpid()}.tmp")     # one per process: processes may compile at once
        cmd = [*cc, *CFLAGS, "-fPIC", "-shared", "-fvisibility=hidden",
               *(f"-I{d}" for d in (generated, *INCLUDE_DIRS)), *map(str, sources), "-o", str(tmp), "-lm"]
        done = subprocess.run(cmd, capture_output=True, text=True)
        if done.returncode != 0:
            raise CompileError(f"{role} model did not compile:\n{done.stderr}")
        tmp.replace(out)
        return out


class CompiledModel:
    """The C model of ``role`` for ``params`` (a ``model_protocol.Model``)."""

    _libraries = {}

    def __init__(self, role: str, params: dict | None = None, library: Path | None = None):
        spec = MODELS[role]
        self.declarations = decls = spec.declarations
        key = (role, library)
        lib = self._libraries.get(key)
        if lib is None:
            lib = self._libraries[key] = ctypes.CDLL(str(library or compile_direct(role)))
            lib.nm_state_size.restype = ctypes.c_size_t
            lib.nm_advance.argtypes = [ctypes.c_void_p, ctypes.POINTER(NmContext), ctypes.c_double,
                                       ctypes.c_double]
            lib.nm_retune.argtypes = [ctypes.c_void_p, ctypes.POINTER(NmContext), ctypes.c_int,
                                      ctypes.c_double]
            lib.nm_watches.argtypes = [ctypes.c_void_p, ctypes.c_int]
            lib.nm_uses_host_time.restype = ctypes.c_int
        self._lib = lib
        if lib.nm_n_variables() != len(decls.variables):
            raise CompileError(f"{role}: the library has {lib.nm_n_variables()} variables, the "
                               f"declarations {len(decls.variables)}")
        self._names = [v.name for v in decls]
        self._vr = {n: i for i, n in enumerate(self._names)}
        self._kinds = {v.name: v.type for v in decls}
        self._outputs = [v.name for v in decls if v.causality == "output"]
        self._calculated = [v.name for v in decls if v.causality == "calculatedParameter"]
        values = decls.checked(params or {})
        self._values = (ctypes.c_double * len(decls.variables))()
        for name, value in values.items():
            self._values[self._vr[name]] = float(value)
        self._state = ctypes.create_string_buffer(lib.nm_state_size())
        self._queue = NmMessages()
        self._ctx = NmContext(self._values, ctypes.pointer(self._queue))
        self._messages = []
        self.uses_host_time = bool(lib.nm_uses_host_time())
        self._call(lib.nm_instantiate, self._state, ctypes.byref(self._ctx), roll_back=False)

    # --- the calls --------------------------------------------------------------------
    def _call(self, fn, *args, roll_back=True):
        before = (self._state.raw, bytes(self._values)) if roll_back else None
        status = fn(*args)
        if status == NM_OK:
            return
        text = self._ctx.error.decode()
        if status == NM_DISCARD:
            if before is not None:
                ctypes.memmove(self._state, before[0], len(before[0]))
                ctypes.memmove(self._values, before[1], len(before[1]))
            raise FloatingPointError(text)
        raise ValueError(text)

    def _drain(self):
        q = self._queue
        self._messages.extend(q.text[i].value.decode() for i in range(q.count))
        if q.dropped:
            self._messages.append(f"{q.dropped} further messages dropped")
        q.count = q.dropped = 0

    def _set_inputs(self, inputs):
        for name, value in inputs.items():
            self._values[self._vr[name]] = float(value)

    def _value(self, name):
        x = self._values[self._vr[name]]
        return x if self._kinds[name] == "Real" else int(x)

    @property
    def messages(self) -> list:
        """The model's warnings not yet taken (the adapter pops them after each doStep)."""
        self._drain()
        return self._messages

    @property
    def outputs(self) -> dict:
        return {n: self._value(n) for n in self._outputs}

    @property
    def calculated(self) -> dict:
        return {n: self._value(n) for n in self._calculated}

    @property
    def watched_inputs(self) -> tuple:
        return tuple(n for n in self.declarations.names("input")
                     if self._lib.nm_watches(self._state, self._vr[n]))

    def advance(self, h: float, inputs: dict, t_end: float | None = None) -> None:
        self._set_inputs(inputs)
        try:
            self._call(self._lib.nm_advance, self._state, ctypes.byref(self._ctx), float(h),
                       0.0 if t_end is None else float(t_end))
        finally:
            self._drain()

    def feedthrough(self, inputs: dict) -> dict:
        self._set_inputs(inputs)
        self._call(self._lib.nm_feedthrough, self._state, ctypes.byref(self._ctx))
        return self.outputs

    def retune(self, name: str, value) -> None:
        var = self.declarations[name]
        value = var.check(value)
        self._call(self._lib.nm_retune, self._state, ctypes.byref(self._ctx), self._vr[name], float(value))
        self._values[self._vr[name]] = float(value)

    def get_state(self) -> dict:
        """The C state's bytes and the values (inputs, tunable parameters, outputs)."""
        return {"state": self._state.raw.hex(), "values": list(self._values)}

    def set_state(self, s: dict) -> None:
        raw = bytes.fromhex(s["state"])
        ctypes.memmove(self._state, raw, len(raw))
        for i, x in enumerate(s["values"]):
            self._values[i] = x

    def state_bytes(self) -> bytes:
        return self._state.raw
