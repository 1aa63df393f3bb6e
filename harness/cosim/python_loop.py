"""The master's stepping loop in Python, made lean: the same calls as ``Exchange.exchange``
and ``Exchange.row`` (and as the C loop), in the same order and with the same values, so
the record is bit for bit theirs.

What it saves per point against calling ``exchange(t)`` and ``row()``:

- the exchange is one flat list of operations (fills, then one raw FMI call whose status
  it checks itself), no method call per port;
- a value copied between FMUs of the same type is not converted again (a ``c_double``
  read gives a float, a ``c_int`` an int);
- a source that is a pure function of time (``pure_source``: an instance of a frozen
  dataclass, as the scenarios' ``ScenarioSource``) is read from the table of its values
  at every point the C loop uses (``stepping_loop``, shared with it); any other source is
  called at every point as it comes, so it may keep state;
- the recorded row is copied as whole arrays (one numpy copy per port read and one for
  the sources, into a block of rows), and the columns are picked out of them once per
  block of ``BLOCK`` rows, not value by value.

A failed call raises the CoSimulationError the port or the handle raises, with every
handle's ``time`` at the point, as in the plain loop.  Rows reach the record (and its
sink) in blocks of ``BLOCK``, as with ``master._Rows``; the rows complete before a failure
or an interrupt are flushed on the way out.
"""
from __future__ import annotations

from ctypes import c_double, c_int, c_void_p

import numpy as np

from .exchange import Exchange
from .fmu_handle import lean_function

BLOCK = 1024
"""Rows staged before they are copied into the record (the record's own block)."""


def pure_source(fn) -> bool:
    """Whether a source is taken for a pure function of time: an instance of a frozen
    dataclass (it compares and hashes by its parts, as ``ScenarioSource``)."""
    params = getattr(type(fn), "__dataclass_params__", None)
    return params is not None and bool(params.frozen)


class _Staged:
    """The recorded values of up to ``BLOCK`` points: per value array, its values at each
    point, and where its recorded entries go in the row."""

    def __init__(self, arrays: list, n_columns: int):
        self.copies = []     # (numpy view of a port's values, staging block)
        self.picks = []      # (staging block, columns of the row, entries of the array)
        for view, columns, entries in arrays:
            block = np.empty((BLOCK, len(view)), dtype=view.dtype)
            self.copies.append((view, block))
            self.picks.append((block, np.array(columns, dtype=np.intp), np.array(entries, dtype=np.intp)))


class PythonLoop:
    """The lean Python stepping loop of one run, planned from its ``Exchange``."""

    def __init__(self, exchange: Exchange, handles: dict, sources: dict, n_steps: int, t0: float, h: float):
        from . import stepping_loop
        self.exchange, self.handles = exchange, handles
        self.n_points, self.t0, self.h = n_steps + 1, t0, h
        calls = exchange.plan
        keys = [(src, key) for src, k in calls.source_keys.items() for key in k]
        keys += [(inst, v) for arr, v, inst in calls.columns if arr is None and (inst, v) not in keys]
        self.keys = keys
        column = {k: j for j, k in enumerate(keys)}
        real_only = all(port.kind == "Real" for writes, _ in calls.steps for port, fills, _ in writes
                        if any(src is not None for _, _, _, src in fills)) and \
            all(port.kind == "Real" for port, fills, _ in calls.late_writes
                if any(src is not None for _, _, _, src in fills))
        self.table = None
        if keys and real_only and all(pure_source(fn) for fn in sources.values()):
            try:
                table = stepping_loop.CompiledLoop._source_table(sources, keys, self.n_points, t0, h)
                self.table = table.tolist()
            except stepping_loop._Unsupported:
                self.table = None      # called at every point: a failure shows where it happens
        self.source_table = table if self.table is not None else None

        def write(port, fills, convert) -> tuple:
            from_sources, from_ports = [], []
            same = {"Real": (np.float64,), "Integer": (np.int32,), "Boolean": ()}[port.kind]
            for j, arr, key, src in fills:
                if src is not None:
                    from_sources.append((port.values, j, column[(src, key)],
                                         None if self.table is not None else convert))
                else:
                    kind = np.ctypeslib.as_array(arr).dtype.type
                    from_ports.append((port.values, j, arr, key, None if kind in same else convert))
            return tuple(from_sources), tuple(from_ports), port.function, port.arguments, port

        ops = []
        for writes, reads in calls.steps:
            ops += [write(*w) for w in writes]
            ops += [((), (), port.function, port.arguments, port) for port in reads]
        ops += [write(*w) for w in calls.late_writes]
        ops += [((), (), port.function, port.arguments, port) for port in calls.late_reads]
        self.ops = tuple(ops)
        self.steps = tuple((lean_function(hd._do_step), c_void_p(hd.fmu.component), hd) for hd in handles.values())
        by_array: dict = {}
        source_columns = []
        for j, (arr, key, inst) in enumerate(calls.columns):
            if arr is None:
                source_columns.append((j, column[(inst, key)]))
            else:
                by_array.setdefault(id(arr), (arr, [], []))
                by_array[id(arr)][1].append(j)
                by_array[id(arr)][2].append(key)
        arrays = [(np.ctypeslib.as_array(arr), cols, entries) for arr, cols, entries in by_array.values()]
        self.source_columns = (np.array([j for j, _ in source_columns], dtype=np.intp),
                               np.array([k for _, k in source_columns], dtype=np.intp))
        self.staged = _Staged(arrays, len(calls.columns))
        self.source_block = np.empty((BLOCK, len(keys)))

    def run(self, times: np.ndarray, data, progress=None) -> None:
        """Every point: the exchange, the row into ``data`` (``master._Rows``), ``times[i]``
        once the row is complete, then every FMU's doStep; ``progress(i, n_steps)`` every
        100 steps."""
        ops, steps, handles = self.ops, self.steps, self.handles.values()
        copies = self.staged.copies
        exchange, keys, table, source_block = self.exchange, self.keys, self.table, self.source_block
        current = exchange.current
        n_steps, t0, h = self.n_points - 1, self.t0, self.h
        step, no_prior = c_double(h), c_int(1)
        i, r, first = 0, 0, 0           # the point, its row in the block, the block's first point
        t = t0
        try:
            for i in range(n_steps + 1):
                t = t0 + i * h
                if table is not None:
                    row = table[i]
                else:
                    exchange.sources_at(t)
                    row = [current[src][key] for src, key in keys]
                    source_block[r] = row
                for from_sources, from_ports, fn, args, port in ops:
                    for values, j, k, convert in from_sources:
                        values[j] = row[k] if convert is None else convert(row[k])
                    for values, j, arr, key, convert in from_ports:
                        values[j] = arr[key] if convert is None else convert(arr[key])
                    status = fn(*args)
                    if status > 1:
                        self._fail(t, port.handle, port.call_name, status)
                for view, block in copies:
                    block[r] = view
                r += 1
                times[i] = t                       # the row is complete
                if r == BLOCK:
                    self._flush(data, first, r)
                    first, r = first + r, 0
                if i == n_steps:
                    break
                at = c_double(t)
                for do_step, component, hd in steps:
                    status = do_step(component, at, step, no_prior)
                    if status > 1:
                        self._fail(t, hd, "fmi2DoStep", status)
                if progress is not None and i % 100 == 0:
                    progress(i, n_steps)
        finally:
            for hd in handles:
                hd.time = t
            self._flush(data, first, r)

    def _fail(self, t: float, handle, call: str, status: int) -> None:
        for hd in self.handles.values():
            hd.time = t
        handle.failed(call, status)

    def _flush(self, data, first: int, n: int) -> None:
        """The ``n`` staged rows from point ``first`` on into the record, which passes them on
        to its sink."""
        if n == 0:
            return
        rows = data.array[first:first + n]
        for block, columns, entries in self.staged.picks:
            rows[:, columns] = block[:n][:, entries]
        cols, entries = self.source_columns
        if len(cols):
            source = (self.source_table[first:first + n] if self.source_table is not None
                      else self.source_block[:n])
            rows[:, cols] = source[:, entries]
        data.filled_to(first + n)
