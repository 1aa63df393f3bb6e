"""The master's value exchange at a communication point, planned once per run.

At each point the source values come first; then, FMU by FMU in data-flow order, the
inputs known by then are set and the FMU's outputs read (Gauss-Seidel); last, the
inputs fed by FMUs later in the order (backward links: the valve commands to the
plant).  With coupling "jacobi" only source values are set before the reads, and every
FMU-to-FMU value after all of them.  Each set and each read is one raw FMI call per
FMU and type (``fmu_handle.Port``), with no allocation.  A recorded output comes from
the exchange's own read unless it depends directly on an input set later in the
exchange (or is not an output): those are read again once the exchange is done.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Dict, List, Mapping, Sequence, Tuple

from .connections import Connection
from .fmu_handle import CoSimulationError

CONVERT = {"Real": float, "Integer": int, "Boolean": lambda x: 1 if x else 0}
"""FMI type of the destination -> how a value is written into its ctypes array."""


def _unique(names):
    return list(dict.fromkeys(names))


@dataclass(frozen=True)
class ExchangePlan:
    """What an ``Exchange`` does at every communication point, in its order: what a stepping
    loop that makes the same calls itself (``stepping_loop``, in C) reads.

    A write is ``(port, fills, convert)``: each fill ``(j, array, key, source)`` puts into
    ``port.values[j]`` the source's signal ``key`` (``source`` set, ``array`` None) or
    ``array[key]``, an output read earlier in the exchange (``source`` None), converted by
    ``convert`` to the port's FMI type; then the port's one FMI set call.  A read is a
    ``fmu_handle.Port`` whose FMI get call fills its ``values``."""

    source_keys: Mapping[str, Tuple[str, ...]]
    """Source -> the signals the exchange takes from it (sorted)."""
    steps: Tuple[tuple, ...]
    """Per FMU in data-flow order: (its writes, its reads)."""
    late_writes: Tuple[tuple, ...]
    """The writes after every FMU's reads (backward links; with "jacobi" every FMU-to-FMU value)."""
    late_reads: Tuple[object, ...]
    """Reads made again before a row is recorded (outputs depending on a late write)."""
    columns: Tuple[tuple, ...]
    """Per recorded column: ``(array, key, None)`` for an FMU's value ``array[key]``, or
    ``(None, signal, source)`` for a source's signal."""


class Exchange:
    """The exchange of one run: ``exchange(t)`` at each point, then ``row()`` to record."""

    def __init__(self, handles: dict, sources: dict, connections: Sequence[Connection],
                 order: List[str], coupling: str, record: Dict[str, List[str]]):
        self.sources = sources
        self.current: Dict[str, dict] = {}        # source name -> its values at this point
        position = {name: k for k, name in enumerate(order)}
        links = [c for c in connections if c.dst in handles and (c.src in handles or c.src in sources)]
        drivers: Dict[tuple, list] = {}
        for c in links:
            drivers.setdefault((c.dst, c.dst_var), []).append(f"{c.src}.{c.src_var}")
        for (dst, var), srcs in drivers.items():
            if len(srcs) > 1:
                raise ValueError(f"input {dst}.{var} has more than one driver: {', '.join(srcs)}")
        self._source_keys = {name: sorted({c.src_var for c in links if c.src == name}) for name in sources}

        def early(c: Connection) -> bool:
            if c.src in sources:
                return True
            return coupling == "gauss-seidel" and position[c.src] < position[c.dst]

        late_inputs = {n: {c.dst_var for c in links if c.dst == n and not early(c)} for n in handles}
        where: Dict[tuple, tuple] = {}            # (instance, variable) -> (values array, index)
        reads, self._late_reads = {}, []
        for name in order:
            hd = handles[name]
            deps, outputs = hd.output_dependencies(), set(hd.names("output"))
            recorded = _unique(record.get(name, []))
            later = [v for v in recorded if v not in outputs or deps.get(v, set()) & late_inputs[name]]
            now = _unique([c.src_var for c in links if c.src == name] + [v for v in recorded if v not in later])
            reads[name] = hd.ports(now, write=False) if now else []
            late = hd.ports(later, write=False) if later else []
            self._late_reads += late
            for port in reads[name] + late:       # late ports last: they win for the record
                for i, v in enumerate(port.names):
                    where[(name, v)] = (port.values, i)
        exchanged = {(name, v): (port.values, i) for name in order for port in reads[name]
                     for i, v in enumerate(port.names)}

        def writes(name: str, conns: list) -> list:
            if not conns:
                return []
            ports = handles[name].ports([c.dst_var for c in conns], write=True)
            by_var = {c.dst_var: c for c in conns}
            out = []
            for port in ports:
                fills = []
                for j, var in enumerate(port.names):
                    c = by_var[var]
                    if c.src in sources:
                        fills.append((j, None, c.src_var, c.src))
                    else:
                        arr, i = exchanged[(c.src, c.src_var)]
                        fills.append((j, arr, i, None))
                out.append((port, fills, CONVERT[port.kind]))
            return out

        self._steps = [(writes(n, [c for c in links if c.dst == n and early(c)]), reads[n]) for n in order]
        self._late_writes = [w for n in order for w in writes(n, [c for c in links if c.dst == n and not early(c)])]
        self.columns = []                         # per recorded column: (array, key, source)
        for inst, names in record.items():
            for v in names:
                if inst in handles:
                    arr, i = where[(inst, v)]
                    self.columns.append((arr, i, None))
                else:
                    self.columns.append((None, v, inst))
        self._plan = ExchangePlan(
            source_keys={name: tuple(keys) for name, keys in self._source_keys.items()},
            steps=tuple((tuple(w), tuple(r)) for w, r in self._steps), late_writes=tuple(self._late_writes),
            late_reads=tuple(self._late_reads), columns=tuple(self.columns))

    @property
    def plan(self) -> ExchangePlan:
        """The exchange as data (read only): the calls ``exchange(t)`` and ``row()`` make."""
        return self._plan

    def _write(self, port, fills, convert) -> None:
        values, current = port.values, self.current
        for j, arr, key, src in fills:
            values[j] = convert(arr[key] if src is None else current[src][key])
        port.transfer()

    def exchange(self, t: float) -> None:
        """Sources, then each FMU's known inputs and its outputs, then the backward links."""
        self.sources_at(t)
        for writes, reads in self._steps:
            for w in writes:
                self._write(*w)
            for port in reads:
                port.transfer()
        for w in self._late_writes:
            self._write(*w)

    def sources_at(self, t: float) -> None:
        """Every source's values at ``t`` into ``current``; a CoSimulationError names the
        signals a source did not give."""
        for name, fn in self.sources.items():
            values = self.current[name] = fn(t)
            missing = [k for k in self._source_keys[name] if k not in values]
            if missing:
                raise CoSimulationError(name, "source", t, "error",
                                        [("error", "", f"source {name!r} gave no {', '.join(missing)}")])

    def row(self) -> list:
        """The recorded values at this point (after ``exchange``)."""
        for port in self._late_reads:
            port.transfer()
        current = self.current
        return [arr[key] if src is None else current[src][key] for arr, key, src in self.columns]
