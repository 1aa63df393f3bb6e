"""The plant's trajectory does not depend on the communication step (0.1, 1, 5 ms):
each agrees with an independent scipy DOP853 solution at rtol 1e-11.

Stated tolerance: |x - x_ref| <= 2 um, |v - v_ref| <= 2 mm/s, |p - p_ref| <= 20 Pa over a
0.6 s run with wall contacts, stick phases and flow reversals, at the plant's default
rtol = 1e-6.  (Measured: 0.34 um, 0.10 mm/s, 2.0 Pa.)  The reference integrates the spools
as ODEs; the plant evaluates their closed-form response: this also checks that.
"""
import numpy as np
import pytest

from harness.cosim.connections import wire
from harness.cosim.master import Setup, run
from harness.bench.reference_solver import DURATION, HOLD, PLANT, commands, reference_run


@pytest.fixture(scope="module")
def reference():
    t, y = reference_run(PLANT, commands, HOLD, DURATION)
    return t, y


@pytest.mark.fmu
@pytest.mark.parametrize("step", [1e-4, 1e-3, 5e-3])
def test_communication_step_does_not_change_the_trajectory(fmus, reference, step):
    t_ref, y_ref = reference
    setup = Setup(fmus={"plant": fmus["plant"]},
                  connections=wire("valves", "plant", "u_valve_a", "u_valve_b"),
                  parameters={"plant": PLANT},
                  sources={"valves": lambda t: dict(zip(("u_valve_a", "u_valve_b"), commands(t)))},
                  step=step, stop_time=DURATION, record={"plant": ["x", "v", "pa", "pb", "stuck", "f_contact"]})
    res = run(setup)
    assert res.error is None
    per = int(round(HOLD / step))
    idx = np.arange(0, len(res.time), per)
    assert np.allclose(res.time[idx], t_ref, atol=1e-12)
    assert np.max(np.abs(res["x"][idx] - y_ref[:, 0])) <= 2e-6
    assert np.max(np.abs(res["v"][idx] - y_ref[:, 1])) <= 2e-3
    assert np.max(np.abs(res["pa"][idx] - y_ref[:, 2])) <= 20.0
    assert np.max(np.abs(res["pb"][idx] - y_ref[:, 3])) <= 20.0
    # the run really exercises the discontinuities
    assert res["f_contact"].max() > 10.0 and res["stuck"].max() == 1 and res["v"].min() < -0.1
