"""Fixed-step co-simulation master on fmpy's FMU2Slave.

Time counts in integer ticks (t_i = t0 + i h, no accumulated float drift).  At
each communication point the master reads outputs and sets inputs in data-flow
order: an FMU whose outputs depend directly on its inputs (the controller) is
served after the FMUs that feed it, so its outputs are those of the current
instant (Gauss-Seidel in the order of the dependencies the FMUs declare).
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Optional, Sequence

import numpy as np

from .collector import collector_paused
from .connections import Connection
from .exchange import Exchange
from .fmu_handle import CoSimulationError, FmuHandle

Source = Callable[[float], Dict[str, float]]


@dataclass
class Setup:
    """Everything one co-simulation run needs."""

    fmus: Dict[str, Path]
    connections: Sequence[Connection]
    parameters: Dict[str, Dict[str, object]] = field(default_factory=dict)
    sources: Dict[str, Source] = field(default_factory=dict)
    step: float = 1e-3
    stop_time: float = 4.0
    start_time: float = 0.0
    record: Optional[Dict[str, List[str]]] = None
    """Instance -> variables to record; default: every output of every FMU and every source signal."""
    progress: Optional[Callable[[int, int], None]] = None
    retry_discard: int = 0
    """On fmi2Discard: restore every FMU's state saved before the step and redo the step with
    the discarding FMU in 2, 4, ... 2**retry_discard sub-steps (0: no retry, the run stops).
    Saving the states costs time every step, hence off by default."""
    timing: bool = False
    """Measure the wall time of every FMU's doStep (``Result.timing``), for the benchmark."""
    coupling: str = "gauss-seidel"
    """"gauss-seidel": outputs read in data-flow order, so a direct-feedthrough FMU sees the
    current instant's inputs; "jacobi": every output read before any input is set (as
    parallel masters such as Ecos do), which delays feedthrough paths by one step."""
    order: Optional[Sequence[str]] = None
    """The FMU instances in the order the master serves them: at each communication point it
    sets their inputs and reads their outputs in this order (an input fed by an FMU later in
    the order is set after the reads, so a feedthrough FMU listed before its source reads
    that source's previous values), and it calls their fmi2DoStep in this order.  None: the
    data-flow order of the declared dependencies (``data_flow_order``), doStep in the order
    of ``fmus``."""
    log: Optional[Callable[[str, str, str, str], None]] = None
    """Called with (instance, status, category, message) for every message an FMU logs, as it
    comes (e.g. to print warnings and errors on stderr); None: kept in the error text only."""
    sink: Optional[object] = None
    """Receives the recorded rows as the run goes: ``begin(names)`` once ("time" first), then
    ``rows(times, block)`` for each block of complete rows, the last ones also when the run
    ends early (``results.RunFiles`` streams them to disk)."""
    loop: str = "auto"
    """The stepping loop: "c" (``stepping_loop``: the same calls from C, bit-identical, a
    ValueError where it cannot run this setup), "python", or "auto" (C where it can)."""


@dataclass
class Result:
    """Recorded signals; ``error`` is set when the run stopped early."""

    time: np.ndarray
    columns: Dict[str, np.ndarray]
    settings: dict
    error: Optional[str] = None
    wall_time: float = 0.0
    timing: Optional[Dict[str, float]] = None
    """Seconds spent in each FMU's doStep, in the value exchange (``exchange``: sets and
    gets, which includes a feedthrough FMU's computation at the instant), in reading the
    recorded values (``record``) and in the whole stepping loop (``loop``); with the C loop
    also in each exchange call (``call K: FMU fmi2GetReal, N values``, K its place in the exchange)."""
    retries: List[tuple] = field(default_factory=list)
    """(time, FMU, sub-steps) of every step redone after an fmi2Discard."""
    loop_time: float = 0.0
    """Seconds in the stepping loop alone (``wall_time`` adds loading and initialising the FMUs)."""

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]


def data_flow_order(handles: Dict[str, FmuHandle], connections: Sequence[Connection]) -> List[str]:
    """FMU instances ordered so that each comes after those feeding its direct-feedthrough inputs."""
    needs = {name: set() for name in handles}
    for name, h in handles.items():
        feedthrough = set().union(*h.output_dependencies().values()) if h.md.outputs else set()
        for c in connections:
            if c.dst == name and c.src in handles and c.dst_var in feedthrough:
                needs[name].add(c.src)
    order: List[str] = []
    while needs:
        ready = [n for n, d in needs.items() if d <= set(order)]
        if not ready:
            raise ValueError(f"algebraic loop between FMUs {sorted(needs)}: every one has "
                             "direct feedthrough from another")
        for n in sorted(ready, key=list(handles).index):
            order.append(n)
            del needs[n]
    return order


def _column_names(record: Dict[str, List[str]]) -> Dict[tuple, str]:
    """CSV column per (instance, variable): the bare name where unique, else instance.variable."""
    count: Dict[str, int] = {}
    for names in record.values():
        for n in names:
            count[n] = count.get(n, 0) + 1
    return {(inst, n): (n if count[n] == 1 else f"{inst}.{n}")
            for inst, names in record.items() for n in names}


def run(setup: Setup) -> Result:
    """Co-simulate ``setup``; never raises for an FMU failure (see ``Result.error``).  The
    cyclic garbage collector is paused meanwhile (``collector``)."""
    with collector_paused():
        return _run(setup)


@dataclass
class _Progress:
    """What a run has done so far: the result is made of it also when the run stops early."""

    times: np.ndarray
    """The time of every complete row, NaN for the rows not reached."""
    handles: Dict[str, FmuHandle] = field(default_factory=dict)
    columns: Dict[tuple, str] = field(default_factory=dict)
    data: Optional["_Rows"] = None
    spent: Optional[Dict[str, float]] = None
    retries: list = field(default_factory=list)
    loop: str = "python"
    loop0: Optional[float] = None
    """When the stepping loop began (None: it never did)."""


def _run(setup: Setup) -> Result:
    wall0 = _time.perf_counter()
    n_steps = _checked_steps(setup)
    done = _Progress(np.full(n_steps + 1, np.nan))
    error = None
    loop_time = None
    try:
        plan = _instantiate(setup, done, n_steps)
        _initialise(setup, done.handles, plan)
        _step(setup, done, plan, n_steps)
    except CoSimulationError as e:
        error = str(e)
    finally:
        if done.loop0 is not None:
            loop_time = _time.perf_counter() - done.loop0
        for hd in done.handles.values():
            hd.close()
        if done.data is not None:
            if done.loop == "c":    # the C loop wrote its rows into the table itself
                done.data.filled_to(int(np.count_nonzero(~np.isnan(done.times))))
            done.data.table()       # the rows recorded so far reach the sink, also on an interrupt
    return _result(setup, done, error, _time.perf_counter() - wall0, loop_time or 0.0)


def _checked_steps(setup: Setup) -> int:
    """The number of communication steps; a ValueError for a setup that cannot run, before
    any FMU is loaded."""
    h = setup.step
    if setup.loop not in ("auto", "c", "python"):
        raise ValueError(f"loop {setup.loop!r}: choose auto, c or python")
    if setup.coupling not in ("gauss-seidel", "jacobi"):
        raise ValueError(f"coupling {setup.coupling!r}: choose gauss-seidel or jacobi")
    n_steps = int(round((setup.stop_time - setup.start_time) / h))
    if n_steps < 1 or abs(n_steps * h - (setup.stop_time - setup.start_time)) > 1e-9 * h * n_steps:
        raise ValueError(f"stop_time - start_time = {setup.stop_time - setup.start_time:g} s "
                         f"is not a whole number of steps of {h:g} s")
    return n_steps


def _instantiate(setup: Setup, done: _Progress, n_steps: int) -> Exchange:
    """Load every FMU into ``done.handles`` (filled as they load, so that the ones loaded are
    closed whatever fails next), set up the recorded table and plan the value exchange; the
    handles end up in the order the master serves them."""
    handles = done.handles
    for name, path in setup.fmus.items():
        handles[name] = FmuHandle(name, path, setup.log)
    record = setup.record or {
        **{n: hd.names("output") for n, hd in handles.items()},
        **{s: sorted({c.src_var for c in setup.connections if c.src == s}) for s in setup.sources}}
    done.columns = _column_names(record)
    if setup.sink is not None:
        setup.sink.begin(["time", *done.columns.values()])
    done.data = _Rows(n_steps + 1, len(done.columns), _sink_rows(setup, n_steps))
    if setup.order is None:
        order = data_flow_order(handles, setup.connections)
    else:
        order = list(setup.order)
        if sorted(order) != sorted(handles):
            raise ValueError(f"order {order}: name every FMU instance once ({', '.join(handles)})")
        served = {name: handles[name] for name in order}   # doStep in this order too
        handles.clear()
        handles.update(served)
    return Exchange(handles, setup.sources, setup.connections, order, setup.coupling, record)


def _initialise(setup: Setup, handles: Dict[str, FmuHandle], plan: Exchange) -> None:
    """Bring every FMU to the start time: the experiment set up, the parameters set in
    initialisation mode, and the values exchanged there until the outputs of the start time
    are consistent, before any FMU leaves initialisation mode."""
    t0 = setup.start_time
    for name, hd in handles.items():
        hd.call("fmi2SetupExperiment", hd.fmu.setupExperiment, startTime=t0, stopTime=setup.stop_time)
        hd.call("fmi2EnterInitializationMode", hd.fmu.enterInitializationMode)
        if setup.parameters.get(name):
            hd.set(setup.parameters[name])
    for _ in range(2):  # outputs do not depend on inputs of their own FMU beyond data-flow order
        plan.exchange(t0)
    for hd in handles.values():
        hd.call("fmi2ExitInitializationMode", hd.fmu.exitInitializationMode)


def _step(setup: Setup, done: _Progress, plan: Exchange, n_steps: int) -> None:
    """The stepping loop, in C where ``setup.loop`` lets it and the C loop can run this setup,
    else in Python (the same calls, bit-identical results); the rows go into ``done.data``."""
    clock = _time.perf_counter
    spent = done.spent = {name: 0.0 for name in done.handles}
    spent.update(exchange=0.0, record=0.0)
    compiled = _compiled_loop(setup, plan, done.handles, n_steps)
    done.loop0 = clock()
    if compiled is not None:
        done.loop = "c"
        try:
            compiled.run(done.times, done.data.table(), spent if setup.timing else None, setup.progress,
                         on_rows=done.data.filled_to if setup.sink is not None else None)
        finally:
            spent.update({f"call {k}": v for k, v in compiled.call_times.items()})
    else:
        _python_loop(setup, done, plan, n_steps)
    spent["loop"] = clock() - done.loop0
    if setup.progress is not None:
        setup.progress(n_steps, n_steps)


def _python_loop(setup: Setup, done: _Progress, plan: Exchange, n_steps: int) -> None:
    """The stepping loop in Python: at each communication point the value exchange and one
    recorded row, then every FMU's doStep (redone in sub-steps after an fmi2Discard where
    ``setup.retry_discard`` asks for it); the timed branches apart, so that an untimed run
    pays no clock reads.  An untimed run without retries takes ``python_loop.PythonLoop``:
    the same calls with less interpreter work per point."""
    handles, data, spent, times = done.handles, done.data, done.spent, done.times
    if not setup.timing and not setup.retry_discard:   # the same calls, leaner (``python_loop``)
        from .python_loop import PythonLoop
        PythonLoop(plan, handles, setup.sources, n_steps, setup.start_time, setup.step).run(
            times, data, setup.progress)
        return
    clock = _time.perf_counter
    exchange, h, t0 = plan.exchange, setup.step, setup.start_time
    for i in range(n_steps + 1):
        t = t0 + i * h
        for hd in handles.values():
            hd.time = t
        if setup.timing:
            c0 = clock()
            exchange(t)
            c1 = clock()
            data.append(plan.row())
            spent["exchange"] += c1 - c0
            spent["record"] += clock() - c1
        else:
            exchange(t)
            data.append(plan.row())
        times[i] = t            # the row is complete
        if i == n_steps:
            break
        if setup.retry_discard:
            _step_with_retry(handles, t, h, setup.retry_discard, done.retries)
            continue
        for name, hd in handles.items():
            if setup.timing:
                c0 = clock()
                hd.step(t, h)
                spent[name] += clock() - c0
            else:
                hd.step(t, h)
        if setup.progress is not None and i % 100 == 0:
            setup.progress(i, n_steps)


def _result(setup: Setup, done: _Progress, error: Optional[str], wall_time: float, loop_time: float) -> Result:
    """The rows recorded (all, or those before the run stopped) and the run's settings."""
    rows = ~np.isnan(done.times)
    n_rows = int(rows.sum())
    table = done.data.table() if done.data is not None else None
    cols = {} if table is None else {name: table[:n_rows, j] for j, name in enumerate(done.columns.values())}
    settings = {"fmus": {k: str(v) for k, v in setup.fmus.items()}, "parameters": setup.parameters,
                "connections": [list(c) for c in setup.connections], "step": setup.step,
                "start_time": setup.start_time, "stop_time": setup.stop_time, "coupling": setup.coupling,
                "steps_done": n_rows - 1, "loop": done.loop}
    return Result(done.times[rows], cols, settings, error, wall_time,
                  done.spent if setup.timing else None, done.retries, loop_time)


def _compiled_loop(setup: Setup, plan: Exchange, handles: dict, n_steps: int):
    """The C stepping loop for this run (``stepping_loop``), or None: the Python loop runs."""
    if setup.loop == "python":
        return None
    from . import stepping_loop
    compiled, why = stepping_loop.plan(plan, handles, setup.sources, n_steps, setup.start_time, setup.step,
                                       setup.retry_discard)
    if compiled is None and setup.loop == "c":
        raise ValueError(f"loop 'c': {why}")
    return compiled


class _Rows:
    """The recorded table: complete rows appended as lists and copied into the array in
    blocks (one numpy assignment per block instead of one per row; memory stays the array's)."""

    BLOCK = 1024

    def __init__(self, n_rows: int, n_cols: int, sink=None):
        self.array = np.full((n_rows, n_cols), np.nan)
        self.pending: list = []
        self.filled = 0
        self.sink = sink

    def append(self, row: list) -> None:
        self.pending.append(row)
        if len(self.pending) == self.BLOCK:
            self._flush()

    def _flush(self) -> None:
        if self.pending:
            start, self.filled = self.filled, self.filled + len(self.pending)
            self.array[start:self.filled] = self.pending
            self.pending = []
            if self.sink is not None:
                self.sink(start, self.array[start:self.filled])

    def filled_to(self, n: int) -> None:
        """Rows up to ``n`` were written into ``array`` directly (the C loop): the sink gets them."""
        if n > self.filled:
            start, self.filled = self.filled, n
            if self.sink is not None:
                self.sink(start, self.array[start:n])

    def table(self) -> np.ndarray:
        self._flush()
        return self.array


def _sink_rows(setup: Setup, n_steps: int):
    """``_Rows``' block callback for ``setup.sink``: the block with its times t0 + i h."""
    if setup.sink is None:
        return None
    times = setup.start_time + np.arange(n_steps + 1) * setup.step   # as the loop's t0 + i * h
    return lambda start, block: setup.sink.rows(times[start:start + len(block)], block)


def _step_with_retry(handles, t: float, h: float, levels: int, retries: list) -> None:
    """One macro step; on fmi2Discard restore all FMUs and sub-step the one that discarded."""
    for hd in handles.values():
        hd.save_state()
    substeps = {name: 1 for name in handles}
    for level in range(levels + 1):
        try:
            for name, hd in handles.items():
                n = substeps[name]
                for k in range(n):
                    hd.step(t + k * h / n, h / n)
            return
        except CoSimulationError as e:
            if e.status != "discard" or level == levels:
                raise
            for hd in handles.values():
                hd.restore_state()
            substeps[e.fmu] *= 2
            retries.append((t, e.fmu, substeps[e.fmu]))
