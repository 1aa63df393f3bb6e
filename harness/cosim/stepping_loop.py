"""The master's stepping loop in C (``stepping_loop.c``) for a planned exchange.

The Python loop in ``master.run`` costs a few microseconds of interpreter and ctypes work
per FMI call; this loop makes the same calls, in the same order, with the same values,
from C: the FMI functions fmpy loaded (their addresses), the ports' own value arrays of
the ``Exchange``, rows written straight into the record's array.  Results are the Python
loop's bit for bit.  A failing call stops it; the master then raises the same
``CoSimulationError`` through the FMU's handle (``FmuHandle.failed``).  FMU log messages
still reach the handle's logger as they come (the logger is a ctypes callback).

Master-side sources are Python functions of time; the loop needs their values as a table,
so they are evaluated at every communication point before the loop.  That is only the
same as calling them during the loop because a source is a pure function of time (the
scenarios' ``Scenario.source`` is).  Where the C loop cannot do what the Python loop does
(``plan`` gives the reason), the master runs the Python loop: with ``retry_discard``, a
source that fails or lacks a value at some point (the Python loop reports it where it
happens), a value conversion C does not mirror (a Real into an Integer), or no C compiler.

The library is compiled at first use with the machine's C compiler (``CC``, else cc or
gcc: ``fmu_src.c_compiler``) and kept, named by the digest of its source and flags, in the user's cache folder
(``$XDG_CACHE_HOME`` or ``~/.cache``, ``pneumatic-impedance/``), else in a temporary one.
"""
from __future__ import annotations

import ctypes
import hashlib
import os
import subprocess
import tempfile
from ctypes import POINTER, c_double, c_int, c_long, c_size_t, c_uint, c_void_p
from pathlib import Path

import numpy as np

from fmu_src.c_compiler import find_compiler

from .fmpy_private import raw_function

SOURCE = Path(__file__).resolve().parent / "stepping_loop.c"
CFLAGS = ("-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-fPIC", "-shared", "-fvisibility=hidden",
          "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra")
"""Pinned: no fused multiply-add, so t0 + i h rounds as in Python."""
OP_FILL, OP_XFER = 0, 1
KIND = {c_double: 0, c_int: 1}
SOURCE_CHUNK = 4096
"""Points whose source values are computed at a time (``CompiledLoop._source_table``)."""
SOURCE_TABLES_KEPT = 8
"""Source tables kept for reuse (each a few 100 kB for the paper's runs)."""
_SOURCE_TABLES: dict = {}
_LIBRARY: dict = {}
"""The loaded library, or the reason it could not be built (once per process)."""


class Xfer(ctypes.Structure):
    _fields_ = [("fn", c_void_p), ("component", c_void_p), ("vr", POINTER(c_uint)), ("n", c_size_t),
                ("values", c_void_p)]


class Fill(ctypes.Structure):
    _fields_ = [("dst", c_void_p), ("dst_kind", c_int), ("to_bool", c_int), ("src", c_void_p),
                ("src_kind", c_int), ("src_index", c_long)]


class Column(ctypes.Structure):
    _fields_ = [("src", c_void_p), ("src_kind", c_int), ("src_index", c_long)]


class Step(ctypes.Structure):
    _fields_ = [("fn", c_void_p), ("component", c_void_p)]


class Plan(ctypes.Structure):
    _fields_ = [("ops", POINTER(c_int)), ("n_ops", c_long), ("fills", POINTER(Fill)), ("xfers", POINTER(Xfer)),
                ("late", POINTER(c_long)), ("n_late", c_long), ("columns", POINTER(Column)),
                ("n_columns", c_long), ("steps", POINTER(Step)), ("n_steps_fmu", c_long),
                ("source", POINTER(c_double)), ("source_width", c_long), ("t0", c_double), ("h", c_double),
                ("n_points", c_long)]


class Failure(ctypes.Structure):
    _fields_ = [("what", c_int), ("index", c_long), ("status", c_int)]


def _cache_folder() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    folder = Path(base) / "pneumatic-impedance"
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if os.access(folder, os.W_OK):
            return folder
    except OSError:
        pass
    folder = Path(tempfile.gettempdir()) / f"pneumatic-impedance-{os.getuid()}"
    folder.mkdir(exist_ok=True)
    return folder


def build(folder: Path | None = None) -> Path:
    """The compiled loop (built if this source and these flags were not built before);
    RuntimeError if it cannot be built."""
    cc = find_compiler()
    if not cc:
        raise RuntimeError("no C compiler (cc or gcc) on PATH")
    digest = hashlib.sha256(SOURCE.read_bytes() + " ".join(CFLAGS).encode()).hexdigest()[:16]
    folder = Path(folder) if folder is not None else _cache_folder()
    out = folder / f"stepping_loop-{digest}.so"
    if out.is_file():
        return out
    tmp = folder / f".{out.name}.{os.getpid()}.tmp"        # concurrent builders (sweep workers) each their own
    cmd = [*cc, *CFLAGS, str(SOURCE), "-o", str(tmp)]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as e:
        raise RuntimeError(f"the C compiler {cc!r} could not be run: {e}") from None
    if done.returncode != 0:
        tmp.unlink(missing_ok=True)
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stderr}")
    tmp.replace(out)                                         # atomic: a reader sees all or nothing
    return out


def library():
    """The loaded loop library, or a str saying why there is none."""
    if "lib" not in _LIBRARY:
        try:
            lib = ctypes.PyDLL(str(build()))     # PyDLL: the GIL stays held, so FMU calls need not take it again
            sizes = (c_long * 6)()
            lib.stepping_loop_sizes(sizes)
            expected = [ctypes.sizeof(s) for s in (Plan, Fill, Xfer, Column, Step, Failure)]
            if list(sizes) != expected:
                raise RuntimeError(f"the compiled loop's layout {list(sizes)} is not {expected}")
            lib.stepping_loop_run.argtypes = (POINTER(Plan), c_long, c_long, POINTER(c_double),
                                              POINTER(c_double), POINTER(c_double), POINTER(Failure))
            lib.stepping_loop_run.restype = c_long
            _LIBRARY["lib"] = lib
        except (RuntimeError, OSError) as e:
            _LIBRARY["lib"] = f"the C stepping loop could not be built here: {e}"
    return _LIBRARY["lib"]


def _address(array, index: int = 0) -> int:
    return ctypes.addressof(array) + index * ctypes.sizeof(array._type_)


def _kind(array) -> int:
    return KIND[array._type_]


class CompiledLoop:
    """The stepping loop of one run, planned from its ``Exchange``; ``run`` does the steps."""

    def __init__(self, lib, exchange, handles: dict, sources: dict, n_steps: int, t0: float, h: float):
        self._lib, self._handles = lib, list(handles.values())
        self._exchange = exchange        # its ports' value arrays, whose addresses the plan holds
        calls = exchange.plan            # what the exchange does, in order
        keys = [(src, key) for src, k in calls.source_keys.items() for key in k]
        keys += [(inst, v) for arr, v, inst in calls.columns if arr is None and (inst, v) not in keys]
        column = {k: j for j, k in enumerate(keys)}
        self._source = self._source_table(sources, keys, n_steps + 1, t0, h)
        ops, fills, xfers, self._ports = [], [], [], []

        def xfer(port) -> int:
            self._ports.append(port)
            fn = raw_function(port.handle.fmu, port.call_name)
            xfers.append(Xfer(ctypes.cast(fn, c_void_p).value, port.handle.fmu.component,
                              ctypes.cast(port.vr, POINTER(c_uint)), port.n, _address(port.values)))
            return len(xfers) - 1

        def write(port, port_fills, _convert) -> None:
            for j, arr, key, src in port_fills:
                if src is not None:
                    if port.kind != "Real":
                        raise _Unsupported(f"a source value into the {port.kind} input {port.names[j]}")
                    f = Fill(_address(port.values, j), 0, 0, None, 0, column[(src, key)])
                else:
                    if port.kind == "Integer" and _kind(arr) == 0:
                        raise _Unsupported(f"a Real value into the Integer input {port.names[j]}")
                    f = Fill(_address(port.values, j), _kind(port.values), port.kind == "Boolean",
                             _address(arr), _kind(arr), key)
                fills.append(f)
                ops.extend((OP_FILL, len(fills) - 1))
            ops.extend((OP_XFER, xfer(port)))

        for writes, reads in calls.steps:
            for w in writes:
                write(*w)
            for port in reads:
                ops.extend((OP_XFER, xfer(port)))
        for w in calls.late_writes:
            write(*w)
        late = [xfer(port) for port in calls.late_reads]
        columns = [Column(None, 0, column[(inst, key)]) if arr is None else Column(_address(arr), _kind(arr), key)
                   for arr, key, inst in calls.columns]
        steps = [Step(ctypes.cast(hd._do_step, c_void_p).value, hd.fmu.component) for hd in self._handles]
        self._arrays = [(c_int * max(1, len(ops)))(*ops), (Fill * max(1, len(fills)))(*fills),
                        (Xfer * max(1, len(xfers)))(*xfers), (c_long * max(1, len(late)))(*late),
                        (Column * max(1, len(columns)))(*columns), (Step * max(1, len(steps)))(*steps)]
        a = self._arrays
        src = self._source.ctypes.data_as(POINTER(c_double)) if self._source is not None else None
        self._plan = Plan(a[0], len(ops) // 2, a[1], a[2], a[3], len(late), a[4], len(columns), a[5], len(steps),
                          src, len(keys), t0, h, n_steps + 1)
        self.n_columns, self.n_points = len(columns), n_steps + 1
        self.call_times: dict = {}
        """With timers: seconds spent in each exchange call (``"k: FMU fmi2GetReal, n values"``)."""

    @staticmethod
    def _source_table(sources, keys, n_points, t0, h):
        """The sources' values at every point t0 + i h (they are pure functions of time), kept
        for the next run of equal sources on the same grid (a sweep's cases, repeated runs:
        a table costs 4 us a point in Python, the loop itself 3 us)."""
        if not keys:
            return None
        try:
            key = (tuple(sorted(sources.items())), tuple(keys), n_points, t0, h)
            hash(key)
        except TypeError:        # a source that does not hash (a closure is fine: by identity)
            key = None
        table = _SOURCE_TABLES.get(key) if key is not None else None
        if table is None:
            table = CompiledLoop._computed_source_table(sources, keys, n_points, t0, h)
            table.flags.writeable = False
            if key is not None:
                if len(_SOURCE_TABLES) >= SOURCE_TABLES_KEPT:
                    del _SOURCE_TABLES[next(iter(_SOURCE_TABLES))]
                _SOURCE_TABLES[key] = table
        return table

    @staticmethod
    def _computed_source_table(sources, keys, n_points, t0, h):
        table = np.empty((n_points, len(keys)))
        names = list(dict.fromkeys(src for src, _ in keys))
        for first in range(0, n_points, SOURCE_CHUNK):   # in chunks: the values' dicts stay few
            times = [t0 + i * h for i in range(first, min(first + SOURCE_CHUNK, n_points))]
            values = {}
            for name in names:
                fn = sources[name]
                try:
                    values[name] = [fn(t) for t in times]
                except Exception as e:  # noqa: BLE001 - the Python loop reports it where it happens
                    raise _Unsupported(f"source {name!r} failed before the run: {e}") from None
            rows = table[first:first + len(times)]
            for j, (name, key) in enumerate(keys):     # every signal the exchange or the record takes
                try:
                    rows[:, j] = [v[key] for v in values[name]]   # float(value) for each, as the Python loop
                except (KeyError, TypeError, ValueError) as e:
                    try:
                        t = next((t for t, v in zip(times, values[name]) if key not in v), None)
                    except TypeError:                  # a value that is no mapping at all
                        t = None
                    raise _Unsupported(f"source {name!r} lacks a value at t = {t:g} s" if t is not None else
                                       f"source {name!r} gave a {key!r} that is no number: {e}") from None
        return table

    ROWS_BLOCK = 1024
    """With ``on_rows``: points between two reports of the complete rows."""

    def run(self, times: np.ndarray, rows: np.ndarray, spent: dict | None, progress=None,
            on_rows=None) -> int:
        """Every step: ``times`` and ``rows`` (C-contiguous float64, a row per point) are
        filled as the Python loop fills them; ``spent`` (as ``Result.timing``) is added to;
        ``on_rows(n)`` hears, every ``ROWS_BLOCK`` points, that the first n rows are complete
        (to stream them).  Returns the number of complete rows; a failed call raises its
        CoSimulationError."""
        assert rows.dtype == np.float64 and rows.flags.c_contiguous and rows.shape[1] == self.n_columns
        assert times.dtype == np.float64 and len(times) >= self.n_points and len(rows) >= self.n_points
        fmus = len(self._handles)
        timing = (c_double * (fmus + 2 + len(self._ports)))() if spent is not None else None
        failure = Failure()
        t_ptr, r_ptr = times.ctypes.data_as(POINTER(c_double)), rows.ctypes.data_as(POINTER(c_double))
        bounds = [0, 1] + list(range(101, self.n_points, 100)) if progress is not None else [0]
        if on_rows is not None:
            bounds += list(range(self.ROWS_BLOCK, self.n_points, self.ROWS_BLOCK))
        bounds = sorted(set(b for b in bounds if b < self.n_points)) + [self.n_points]
        done = 0
        try:
            for first, last in zip(bounds, bounds[1:]):
                done = self._lib.stepping_loop_run(ctypes.byref(self._plan), first, last, t_ptr, r_ptr,
                                                   timing, ctypes.byref(failure))
                if failure.what:
                    self._raise(failure, done)
                if on_rows is not None:
                    on_rows(done)
                if progress is not None and last < self.n_points and (last == 1 or (last - 1) % 100 == 0):
                    progress(last - 1, self.n_points - 1)
            for hd in self._handles:
                hd.time = self._plan.t0 + (self.n_points - 1) * self._plan.h
        finally:
            if spent is not None:
                for k, hd in enumerate(self._handles):
                    spent[hd.name] += timing[k]
                spent["exchange"] += timing[fmus]
                spent["record"] += timing[fmus + 1]
                self.call_times = {self._label(k, port): timing[fmus + 2 + k] for k, port in enumerate(self._ports)}
        return done

    @staticmethod
    def _label(k: int, port) -> str:
        return f"{k}: {port.handle.name} {port.call_name}, {port.n} values"

    def _raise(self, failure: Failure, done: int) -> None:
        # the point of the failure: a failed exchange leaves its row incomplete (done = i),
        # a failed doStep follows its complete row (done = i + 1)
        i = done if failure.what == 1 else done - 1
        t = self._plan.t0 + i * self._plan.h
        for hd in self._handles:
            hd.time = t
        if failure.what == 1:
            port = self._ports[failure.index]
            port.handle.failed(port.call_name, failure.status)
        self._handles[failure.index].failed("fmi2DoStep", failure.status)


class _Unsupported(Exception):
    """The run needs something only the Python loop does."""


def plan(exchange, handles: dict, sources: dict, n_steps: int, t0: float, h: float, retry_discard: int = 0):
    """(CompiledLoop, None) for this run, or (None, why the Python loop must run it)."""
    if retry_discard:
        return None, "retry_discard restores states and sub-steps in Python"
    lib = library()
    if isinstance(lib, str):
        return None, lib
    try:
        return CompiledLoop(lib, exchange, handles, sources, n_steps, t0, h), None
    except _Unsupported as e:
        return None, str(e)
