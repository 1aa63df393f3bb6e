"""The lean Python stepping loop (``harness.cosim.python_loop``) takes a pure source's values
from the table and calls any other source at every point, as it comes; its record is the
plain loop's (timed runs take the plain one) bit for bit."""
from dataclasses import dataclass, replace

import numpy as np
import pytest

from harness.cosim.connections import wire
from harness.cosim.master import Setup, run
from harness.cosim.python_loop import pure_source
from harness.paper.experiment import setup_for
from harness.paper.scenarios import CONTACT

pytestmark = pytest.mark.fmu


@dataclass(frozen=True)
class Held:
    value: float

    def __call__(self, t):
        return {"u_valve_a": self.value, "u_valve_b": 5.0}


def test_which_sources_are_taken_for_pure_functions_of_time():
    assert pure_source(CONTACT.source()) and pure_source(Held(5.0))
    assert not pure_source(lambda t: {}) and not pure_source(print)


def test_a_source_with_state_is_called_at_every_point_in_order(fmus):
    seen = []

    def counting(t):
        seen.append(t)
        return {"u_valve_a": 5.0 + 0.1 * len(seen), "u_valve_b": 5.0}
    setup = Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a", "u_valve_b"),
                  sources={"cmd": counting}, step=1e-3, stop_time=0.02, loop="python",
                  record={"plant": ["x"], "cmd": ["u_valve_a"]})
    res = run(setup)
    assert res.error is None and res.settings["loop"] == "python"
    # the initialisation's two exchanges, then one call per point
    assert seen[2:] == [i * 1e-3 for i in range(21)]
    assert np.array_equal(res["u_valve_a"], 5.0 + 0.1 * np.arange(3, 24))


def test_the_lean_loop_records_what_the_timed_plain_loop_records(fmus):
    setup = replace(setup_for(CONTACT, fmus, duration=1.1, plant={"noise_on": True, "noise_seed": 3}),
                    loop="python")
    lean, plain = run(setup), run(replace(setup, timing=True))
    assert list(lean.columns) == list(plain.columns)
    assert np.array_equal(lean.time, plain.time)
    for name in lean.columns:
        assert np.array_equal(lean[name], plain[name], equal_nan=True), name


@dataclass(frozen=True)
class Step:
    before: float
    after: float
    at: float

    def __call__(self, t):
        return {"u_valve_a": self.before if t < self.at else self.after}


@pytest.mark.native_runtime
def test_a_refused_input_from_a_pure_source_fails_where_it_happens_and_keeps_the_rows(fmus):
    setup = Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a"),
                  sources={"cmd": Step(5.0, 12.0, 0.0105)}, step=1e-3, stop_time=0.05, loop="python",
                  record={"plant": ["x", "pa"], "cmd": ["u_valve_a"]})
    res = run(setup)
    assert "fmi2SetReal failed with status error at t = 0.011 s" in res.error
    assert len(res.time) == 11 and np.array_equal(res["u_valve_a"], np.full(11, 5.0))
    c = run(replace(setup, loop="c"))
    assert c.error == res.error and np.array_equal(c["x"], res["x"])
