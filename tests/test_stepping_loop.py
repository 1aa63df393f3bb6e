"""The master's stepping loop in C gives what the Python loop gives, bit for bit: the same
record (columns, times, values), the same failures (error text, data kept), the same
progress calls and FMU messages; and the master falls back to the Python loop where C
cannot do what it does."""
from dataclasses import replace

import numpy as np
import pytest

from harness.cosim import stepping_loop
from harness.cosim.connections import wire
from harness.cosim.master import Setup, run
from harness.paper.experiment import setup_for
from harness.paper.scenarios import CONTACT

pytestmark = [pytest.mark.fmu, pytest.mark.skipif(isinstance(stepping_loop.library(), str),
                                                  reason="no C compiler: the master runs the Python loop")]


def both(setup):
    """The run with either loop, each checked to have run the loop it was given."""
    out = []
    for loop in ("python", "c"):
        res = run(replace(setup, loop=loop))
        assert res.settings["loop"] == loop
        out.append(res)
    return out


def assert_same(py, c):
    assert list(py.columns) == list(c.columns) and len(py.columns) > 0
    assert np.array_equal(py.time, c.time)
    for name in py.columns:
        assert np.array_equal(py[name], c[name], equal_nan=True), name
    assert py.error == c.error
    assert {k: v for k, v in py.settings.items() if k != "loop"} == \
        {k: v for k, v in c.settings.items() if k != "loop"}


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("delay", [True, False])
def test_the_c_loop_records_what_the_python_loop_records(fmus, coupling, delay):
    """Every output of both FMUs and the source's signals; without the computational delay
    the controller feeds through, so Jacobi re-reads its commands after the exchange (late reads)."""
    setup = replace(setup_for(CONTACT, fmus, duration=0.4, controller={"computational_delay": delay},
                              plant={"noise_on": True, "noise_seed": 7}), coupling=coupling)
    py, c = both(setup)
    assert py.error is None and len(py.time) == 401
    assert_same(py, c)
    assert np.ptp(c["u_valve_a"]) > 0.1 and np.ptp(c["pa"]) > 0.0    # the loop does act


@pytest.mark.native_runtime
def test_a_refused_input_mid_run_fails_alike_and_keeps_the_same_rows(fmus):
    setup = Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a"),
                  sources={"cmd": lambda t: {"u_valve_a": 5.0 if t < 0.0105 else 12.0}},
                  step=1e-3, stop_time=0.05, record={"plant": ["x", "pa"], "cmd": ["u_valve_a"]})
    py, c = both(setup)
    assert "fmi2SetReal failed with status error at t = 0.011 s" in py.error
    assert len(py.time) == 11
    assert_same(py, c)


def test_a_discarded_step_mid_run_fails_alike(fmus):
    """Chamber a at 19.5 bar, compressed by a piston driving in at 2 m/s, passes ten times the
    2 bar supply, the top of the physical range, in the step from 1 ms: the plant discards it."""
    setup = Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a", "u_valve_b"),
                  sources={"cmd": lambda t: {"u_valve_a": 5.0, "u_valve_b": 5.0}},
                  parameters={"plant": {"p_supply": 2e5, "pa0": 1.95e6, "pb0": 1.5e5, "v0": -2.0, "x0": 0.05}},
                  step=1e-3, stop_time=0.05)
    py, c = both(setup)
    assert "fmi2DoStep failed with status discard at t = 0.001 s" in py.error and "physical range" in py.error
    assert len(py.time) == 2                       # the row at 1 ms is complete, its step failed
    assert_same(py, c)


def test_progress_and_fmu_messages_come_alike_and_as_they_come(fmus):
    """A position spike trips the controller's monitor mid-run: its warning reaches the log
    callback during the run (before the progress report that follows it), in either loop."""
    seen = {}
    for loop in ("python", "c"):
        events = seen[loop] = []
        setup = replace(setup_for(CONTACT, fmus, duration=1.3, plant={"fault_x_spike_time": 1.0}),
                        loop=loop, progress=lambda i, n, e=events: e.append(("progress", i, n)),
                        log=lambda inst, status, cat, msg, e=events: e.append(("log", inst, status, msg)))
        res = run(setup)
        assert res.error is None and res.settings["loop"] == loop
    assert seen["python"] == seen["c"]
    kinds = [e[0] for e in seen["c"]]
    warnings = [k for k, e in enumerate(seen["c"]) if e[0] == "log" and e[2] == "warning"]
    assert warnings and "progress" in kinds[:warnings[0]] and "progress" in kinds[warnings[-1]:]
    assert [e[1] for e in seen["c"] if e[0] == "progress"] == list(range(0, 1300, 100)) + [1300]


def test_a_timed_run_gives_the_same_record_and_times_each_part(fmus):
    py, c = both(replace(setup_for(CONTACT, fmus, duration=0.2), timing=True))
    assert_same(py, c)
    parts = {"plant", "controller", "exchange", "record", "loop"}
    assert set(py.timing) == parts and parts < set(c.timing)
    calls = {k: v for k, v in c.timing.items() if k.startswith("call ")}
    assert set(c.timing) - parts == set(calls) and any("plant fmi2SetReal, 2 values" in k for k in calls)
    assert all(v > 0.0 for k, v in c.timing.items() if k != "record")
    assert sum(calls.values()) <= c.timing["exchange"] + c.timing["record"]
    assert c.timing["plant"] + c.timing["controller"] + c.timing["exchange"] <= c.timing["loop"]


def test_what_only_the_python_loop_does_runs_there(fmus):
    """retry_discard, and a source that lacks a value at some point (the Python loop stops
    the run right there); "auto" takes the Python loop for them, "c" says why it cannot."""
    base = Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a"),
                 sources={"cmd": lambda t: {"u_valve_a": 6.0} if t < 0.0055 else {}},
                 step=1e-3, stop_time=0.01, record={"plant": ["x"]})
    res = run(base)
    assert res.settings["loop"] == "python" and "source 'cmd' gave no u_valve_a" in res.error
    with pytest.raises(ValueError, match="loop 'c': source 'cmd' lacks a value at t = 0.006 s"):
        run(replace(base, loop="c"))
    fine = replace(base, sources={"cmd": lambda t: {"u_valve_a": 6.0}})
    assert run(fine).settings["loop"] == "c"
    assert run(replace(fine, retry_discard=2)).settings["loop"] == "python"
    with pytest.raises(ValueError, match="loop 'c': retry_discard"):
        run(replace(fine, retry_discard=2, loop="c"))
    with pytest.raises(ValueError, match="loop 'fast': choose auto, c or python"):
        run(replace(fine, loop="fast"))


def test_the_library_is_built_once_per_source_and_flags(tmp_path):
    first = stepping_loop.build(tmp_path)
    assert first.is_file() and stepping_loop.build(tmp_path) == first
    assert [p.name for p in tmp_path.iterdir()] == [first.name]     # no temporary file left


def test_a_source_over_more_points_than_one_chunk_of_its_table(fmus):
    """The source table is computed in chunks (``SOURCE_CHUNK`` points): a run longer than
    one chunk still sees the source's value of every point, as the Python loop does."""
    import math
    n = stepping_loop.SOURCE_CHUNK + 904
    setup = Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a", "u_valve_b"),
                  sources={"cmd": lambda t: {"u_valve_a": 5.0 + 3.0 * math.sin(40.0 * t), "u_valve_b": 5.0}},
                  step=1e-4, stop_time=n * 1e-4, record={"plant": ["x", "pa"], "cmd": ["u_valve_a"]})
    py, c = both(setup)
    assert py.error is None and len(py.time) == n + 1
    assert_same(py, c)
    assert np.array_equal(c["u_valve_a"], [5.0 + 3.0 * math.sin(40.0 * t) for t in c.time])


class _Sink:
    """A ``Setup.sink`` that keeps what it is given, block by block."""

    def __init__(self):
        self.names, self.blocks = None, []

    def begin(self, names):
        self.names = list(names)

    def rows(self, times, block):
        self.blocks.append(np.column_stack([times, block]))


@pytest.mark.parametrize("stop", [0.4, 2.5])        # within one block of rows, and across blocks
def test_the_c_loop_streams_its_rows_to_the_sink_as_the_python_loop_does(fmus, stop):
    sinks = {}
    for loop in ("python", "c"):
        sinks[loop] = _Sink()
        res = run(replace(setup_for(CONTACT, fmus, duration=stop), loop=loop, sink=sinks[loop]))
        assert res.error is None and res.settings["loop"] == loop
    py, c = sinks["python"], sinks["c"]
    assert py.names == c.names
    assert np.array_equal(np.vstack(py.blocks), np.vstack(c.blocks))
    assert len(np.vstack(c.blocks)) == int(round(stop / 1e-3)) + 1
    if stop > 1.1:
        assert len(c.blocks) > 1                       # streamed as it went, not all at the end


def test_equal_sources_reuse_their_table_and_give_the_same_record(fmus):
    """A second run of an equal scenario (a sweep's next case) takes the source table the
    first computed, and records the same; a different reference gets a table of its own."""
    setup = replace(setup_for(CONTACT, fmus, duration=0.3), loop="c")
    first = run(setup)
    kept = dict(stepping_loop._SOURCE_TABLES)
    again = run(replace(setup, sources={"reference": CONTACT.source()}))   # an equal, new object
    assert stepping_loop._SOURCE_TABLES.keys() == kept.keys()
    assert_same(first, again)
    other = CONTACT.with_settings(reference={"speed": 0.05})
    run(replace(setup, sources={"reference": other.source()}))
    assert len(stepping_loop._SOURCE_TABLES) == min(len(kept) + 1, stepping_loop.SOURCE_TABLES_KEPT)
    assert all(not t.flags.writeable for t in stepping_loop._SOURCE_TABLES.values())


def test_a_later_instance_of_an_fmu_takes_its_loaded_library_and_runs_alike(fmus):
    """The master frees an instance but keeps fmpy's loaded library for the next instance of
    the same unpacked FMU (loading its functions costs more than a short run)."""
    from harness.cosim import fmu_handle
    setup = setup_for(CONTACT, fmus, duration=0.2)
    first = run(setup)
    pooled = {k: list(v) for k, v in fmu_handle._LOADED_SLAVES.items() if v}
    assert pooled, "no library kept after the run"
    second = run(setup)
    assert_same(first, second)
    after = {k: list(v) for k, v in fmu_handle._LOADED_SLAVES.items() if v}
    assert any(s in after.get(k, []) for k, v in pooled.items() for s in v)   # taken and given back
