"""The master: integer ticks, data-flow order, CSV layout, failures that keep the data."""
import csv

import numpy as np
import pytest

from harness.cosim.connections import wire
from harness.paper.wiring import CLOSED_LOOP
from harness.cosim.master import Setup, run
from harness.cosim.results import write_csv, write_json

pytestmark = pytest.mark.fmu


def test_time_is_counted_in_integer_ticks(fmus):
    res = run(Setup(fmus={"plant": fmus["plant"]}, connections=[], step=1e-4, stop_time=0.1,
                    record={"plant": ["x"]}))
    assert res.error is None
    assert np.array_equal(res.time, np.arange(1001) * 1e-4)


@pytest.mark.native_runtime
def test_an_fmu_failure_stops_the_run_names_fmu_call_time_and_log_and_keeps_the_data(fmus, tmp_path):
    setup = Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a"),
                  sources={"cmd": lambda t: {"u_valve_a": 5.0 if t < 0.0105 else 12.0}},
                  step=1e-3, stop_time=0.05, record={"plant": ["x", "pa"]})
    res = run(setup)
    assert res.error is not None
    for part in ("'plant'", "fmi2SetReal", "status error", "t = 0.011", "u_valve_a = 12 V", "[0, 10]"):
        assert part in res.error
    # the exchange at 0.011 s failed: the data end with the last complete row, at 0.010 s
    assert res.time[-1] == pytest.approx(0.010) and len(res["x"]) == 11
    write_csv(res, tmp_path / "r.csv")
    write_json(res, tmp_path / "r.json")
    rows = list(csv.reader(open(tmp_path / "r.csv")))
    assert rows[0] == ["time", "x", "pa"] and len(rows) == 12
    assert "u_valve_a" in (tmp_path / "r.json").read_text()


def test_the_closed_loop_is_ordered_plant_before_controller(fmus):
    from harness.cosim.fmu_handle import FmuHandle
    from harness.cosim.master import data_flow_order
    handles = {"controller": FmuHandle("controller", fmus["controller"]),
               "plant": FmuHandle("plant", fmus["plant"])}
    try:
        assert data_flow_order(handles, CLOSED_LOOP) == ["plant", "controller"]
    finally:
        for h in handles.values():
            h.close()


def test_two_runs_with_the_same_settings_and_noise_seed_give_identical_csvs(fmus, tmp_path):
    from harness.paper.experiment import setup_for
    from harness.paper.scenarios import CONTACT
    paths = []
    for k in range(2):
        res = run(setup_for(CONTACT, fmus, duration=2.0, plant={"noise_on": True, "quantization_on": True,
                                                                "noise_seed": 42}))
        assert res.error is None
        paths.append(write_csv(res, tmp_path / f"run{k}.csv"))
    assert paths[0].read_bytes() == paths[1].read_bytes()
    other = run(setup_for(CONTACT, fmus, duration=2.0, plant={"noise_on": True, "noise_seed": 43}))
    assert not np.array_equal(other["x_meas"], res["x_meas"])   # the seed matters


def test_on_discard_the_master_restores_all_fmus_and_substeps_the_one_that_discarded(fmus, tmp_path):
    import sys
    from pathlib import Path
    from pythonfmu.builder import FmuBuilder
    script = Path(__file__).resolve().parent / "fmus" / "picky_integrator_fmu.py"
    before = list(sys.path)
    picky = FmuBuilder.build_FMU(script, dest=tmp_path, canGetAndSetFMUstate=True)
    sys.path[:] = before
    sys.modules.pop("picky_integrator_fmu", None)
    setup = Setup(fmus={"plant": fmus["plant"], "picky": picky}, connections=[], step=1e-3, stop_time=0.01,
                  record={"picky": ["x"], "plant": ["x"]}, retry_discard=3)
    res = run(setup)
    assert res.error is None
    assert res["picky.x"][-1] == pytest.approx(0.01, rel=1e-12)      # every step redone, none lost
    assert res.retries[0] == (0.0, "picky", 2) and res.retries[1] == (0.0, "picky", 4)
    assert len(res.retries) == 20                                      # 2 retries in each of 10 steps
    # without retry the run stops at the first step, with the FMU named
    res = run(Setup(fmus={"picky": picky}, connections=[], step=1e-3, stop_time=0.01, record={"picky": ["x"]}))
    assert "FMU 'picky': fmi2DoStep failed with status discard" in res.error


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
def test_recorded_values_are_those_the_fmus_exchanged_at_that_instant(fmus, coupling):
    """The plant's recorded inputs (read back from it after the exchange) equal what the
    controller sent; the controller's recorded inputs equal the plant's recorded sensor
    outputs (Gauss-Seidel: same instant; Jacobi: the controller receives the plant's
    outputs of the same instant too, the plant the controller's outputs read before)."""
    from dataclasses import replace
    from harness.paper.experiment import setup_for
    from harness.paper.scenarios import CONTACT
    setup = replace(setup_for(CONTACT, fmus, duration=0.3, controller={"computational_delay": True}),
                    coupling=coupling,
                    record={"plant": ["x_meas", "u_valve_a", "u_valve_b"],
                            "controller": ["x_meas", "u_valve_a", "u_valve_b"]})
    res = run(setup)
    assert res.error is None
    assert np.array_equal(res["plant.x_meas"], res["controller.x_meas"])
    # with computational_delay the controller's outputs do not depend on the instant's inputs,
    # so what the plant received equals the controller's recorded outputs in both couplings
    assert np.array_equal(res["plant.u_valve_a"], res["controller.u_valve_a"])
    assert np.array_equal(res["plant.u_valve_b"], res["controller.u_valve_b"])
    assert np.ptp(res["plant.u_valve_a"]) > 0.1          # the commands do move


def test_a_feedthrough_output_is_recorded_after_the_exchange_that_changes_it(fmus):
    """Controller without computational delay (direct feedthrough): Gauss-Seidel sends and
    records the same commands; Jacobi sends the commands read before the instant's inputs
    were set, and records those after (re-read), which differ."""
    from dataclasses import replace
    from harness.paper.experiment import setup_for
    from harness.paper.scenarios import CONTACT
    record = {"plant": ["u_valve_a"], "controller": ["u_valve_a"]}
    direct = {"computational_delay": False}
    gs = run(replace(setup_for(CONTACT, fmus, duration=0.3, controller=direct), record=record))
    jac = run(replace(setup_for(CONTACT, fmus, duration=0.3, controller=direct), record=record,
                      coupling="jacobi"))
    assert gs.error is None and jac.error is None
    assert np.array_equal(gs["plant.u_valve_a"], gs["controller.u_valve_a"])
    assert not np.array_equal(jac["plant.u_valve_a"], jac["controller.u_valve_a"])


def test_an_input_with_two_drivers_is_refused_before_the_run(fmus):
    conns = wire("cmd", "plant", "u_valve_a") + wire("cmd2", "plant", "u_valve_a")
    setup = Setup(fmus={"plant": fmus["plant"]}, connections=conns, step=1e-3, stop_time=0.01,
                  sources={"cmd": lambda t: {"u_valve_a": 5.0}, "cmd2": lambda t: {"u_valve_a": 6.0}})
    with pytest.raises(ValueError, match="plant.u_valve_a has more than one driver"):
        run(setup)


def test_a_source_that_omits_a_connected_signal_stops_the_run_and_keeps_the_data(fmus):
    setup = Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a"),
                  sources={"cmd": lambda t: {"u_valve_a": 6.0} if t < 0.0055 else {}},
                  step=1e-3, stop_time=0.01, record={"plant": ["x"]})
    res = run(setup)
    assert "source 'cmd' gave no u_valve_a" in res.error and "t = 0.006" in res.error
    assert len(res.time) == 6                            # rows 0 .. 5 ms
