"""Illegal FMI calls get fmi2Error with a message naming the call, and the host survives.

FMI 2.0: after fmi2Error only fmi2GetXXX, fmi2SetFMUstate (to a state saved before
the error), fmi2Reset and fmi2FreeInstance are meaningful; the FMUs enforce that.
"""
import ctypes
from dataclasses import replace

import numpy as np
import pytest

from harness.cosim.fmpy_private import raw_function
from harness.cosim.fmu_handle import CoSimulationError, FmuHandle

pytestmark = [pytest.mark.fmu, pytest.mark.native_runtime]


def _handle(fmus, role, phase="stepping"):
    h = FmuHandle(role, fmus[role])
    if phase in ("initialization", "stepping"):
        h.call("setup", h.fmu.setupExperiment, startTime=0.0)
        h.call("enter", h.fmu.enterInitializationMode)
    if phase == "stepping":
        h.call("exit", h.fmu.exitInitializationMode)
    return h


def _refused(h, fn, *args, match):
    """The call fails with fmi2Error and a message matching ``match``."""
    with pytest.raises(CoSimulationError, match=match) as e:
        h.call(getattr(fn, "__name__", "call"), fn, *args)
    assert e.value.status == "error", e.value
    return e.value


@pytest.mark.parametrize("role", ["plant", "controller"])
def test_do_step_before_initialization_is_an_error(fmus, role):
    with _handle(fmus, role, phase="instantiated") as h:
        _refused(h, h.fmu.doStep, 0.0, 1e-3, match="fmi2DoStep called when the FMU is instantiated")
        h.call("fmi2Reset", h.fmu.reset)                 # fmi2Reset leaves the error state
        h.call("setup", h.fmu.setupExperiment, startTime=0.0)
        h.call("enter", h.fmu.enterInitializationMode)
        h.call("exit", h.fmu.exitInitializationMode)
        h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)


@pytest.mark.parametrize("step", [0.0, -1e-3, float("nan"), float("inf")])
def test_a_communication_step_that_is_not_positive_and_finite_is_an_error(fmus, step):
    with _handle(fmus, "plant") as h:
        _refused(h, h.fmu.doStep, 0.0, step, match="must be positive and finite")
        assert all(np.isfinite(h.get(["x", "pa", "pb"])))


def test_a_step_that_is_not_a_multiple_of_the_sample_period_is_taken_on_the_sample_grid(fmus):
    """A host at 2.5 ms drives the 1 ms controller: the samples inside each step run with
    the held inputs, and the same happens whether the host steps 2.5 ms or 0.5 ms."""
    inputs = dict(x_meas=0.05, pa_meas=2.5e5, pb_meas=2.2e5, xd=0.06, pa_demand=2e5, pb_demand=2e5)
    with _handle(fmus, "controller") as coarse, _handle(fmus, "controller") as fine:
        for k in range(20):
            u = dict(inputs, x_meas=0.05 + 1e-4 * k)
            coarse.set(u)
            fine.set(u)
            assert coarse.get(["u_valve_a", "u_valve_b"]) == fine.get(["u_valve_a", "u_valve_b"])
            coarse.call("fmi2DoStep", coarse.fmu.doStep, k * 2.5e-3, 2.5e-3)
            for j in range(5):
                fine.call("fmi2DoStep", fine.fmu.doStep, k * 2.5e-3 + j * 0.5e-3, 0.5e-3)


@pytest.mark.parametrize("role, name", [("plant", "bore"), ("controller", "mass_est")])
def test_setting_a_fixed_parameter_after_initialization_is_an_error(fmus, role, name):
    with _handle(fmus, role) as h:
        _refused(h, h.fmu.setReal, [h.vr(name)], [0.02 if name == "bore" else 0.7],
                 match=f"{name} is a fixed parameter")


def test_stepping_again_after_an_error_is_an_error_until_a_saved_state_is_restored(fmus):
    with _handle(fmus, "plant") as h:
        h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)
        saved = h.fmu.getFMUstate()
        x_saved = h.get(["x"])
        _refused(h, h.fmu.setReal, [h.vr("u_valve_a")], [11.0], match=r"u_valve_a = 11 V .*\[0, 10\]")
        err = _refused(h, h.fmu.doStep, 1e-3, 1e-3, match="error state since: u_valve_a = 11 V")
        assert "fmi2SetFMUstate" in str(err)             # the message says how to get out
        _refused(h, h.fmu.setReal, [h.vr("u_valve_a")], [6.0], match="error state")
        assert h.get(["x"]) == x_saved                  # outputs stay readable
        h.fmu.setFMUstate(saved)
        h.set({"u_valve_a": 6.0})
        h.call("fmi2DoStep", h.fmu.doStep, 1e-3, 1e-3)
        h.fmu.freeFMUstate(saved)


def test_wrong_value_references_types_and_causalities_are_errors(fmus):
    with _handle(fmus, "plant") as h:
        n = len(h.md.modelVariables)
        _refused(h, h.fmu.getReal, [n + 5], match=f"no variable has value reference {n + 5}")
        _refused(h, h.fmu.getInteger, [h.vr("x")], match="x .* is a Real, not a Integer")
        h.call("fmi2Reset", h.fmu.reset)
        _refused(h, h.fmu.setReal, [n + 7], [1.0], match=f"fmi2SetReal: no variable has value reference {n + 7}")
        assert not any("internal error" in msg for _, _, msg in h.log)
        h.call("fmi2Reset", h.fmu.reset)
        h.call("setup", h.fmu.setupExperiment, startTime=0.0)
        _refused(h, h.fmu.setReal, [h.vr("x")], [0.01], match="x is a output: it cannot be set")


def test_the_call_sequence_is_checked(fmus):
    with _handle(fmus, "controller", phase="initialization") as h:
        _refused(h, h.fmu.enterInitializationMode, match="fmi2EnterInitializationMode is not allowed now")
        h.call("fmi2Reset", h.fmu.reset)
        _refused(h, h.fmu.exitInitializationMode, match="fmi2ExitInitializationMode is not allowed now")
        h.call("fmi2Reset", h.fmu.reset)
        h.call("setup", h.fmu.setupExperiment, startTime=0.0)
        h.call("enter", h.fmu.enterInitializationMode)
        h.call("exit", h.fmu.exitInitializationMode)
        h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)
        h.call("fmi2Terminate", h.fmu.terminate)
        _refused(h, h.fmu.doStep, 1e-3, 1e-3, match="FMU is terminated")


def test_a_state_that_is_not_the_fmus_is_refused_at_deserialization(fmus):
    with _handle(fmus, "plant") as h:
        _refused(h, h.fmu.deSerializeFMUstate, b"\x00garbage", match="not a serialized state")


def test_another_fmus_serialized_state_is_refused_and_leaves_this_one_as_it_was(fmus):
    """The plant's state bytes fed to the controller: refused by the GUID they carry, at
    deserialization; nothing of them reaches the controller, whose own saved state still
    brings it back exactly."""
    with _handle(fmus, "plant") as plant, _handle(fmus, "controller") as ctrl:
        plant.call("fmi2DoStep", plant.fmu.doStep, 0.0, 1e-3)
        foreign = plant.fmu.serializeFMUstate(plant.fmu.getFMUstate())
        ctrl.call("fmi2DoStep", ctrl.fmu.doStep, 0.0, 1e-3)
        own = ctrl.fmu.getFMUstate()
        before = ctrl.get(["u_valve_a", "u_valve_b", "fd"])
        _refused(ctrl, ctrl.fmu.deSerializeFMUstate, foreign, match="another FMU's GUID")
        ctrl.fmu.setFMUstate(own)                         # leaves the error state
        assert ctrl.get(["u_valve_a", "u_valve_b", "fd"]) == before
        ctrl.call("fmi2DoStep", ctrl.fmu.doStep, 1e-3, 1e-3)


def test_the_step_that_trips_the_monitor_logs_a_warning_and_returns_fmi2ok(fmus):
    """Standalone with default inputs the chambers cannot follow the demands: the monitor
    trips (pressure tracking lost); that doStep logs the reason with status fmi2Warning and
    category logStatusWarning, and returns fmi2OK like every other step (strict hosts such
    as fmusim end a run on a returned fmi2Warning; the FMU goes on in its safe state)."""
    with _handle(fmus, "controller") as h:
        do_step = raw_function(h.fmu, "fmi2DoStep")
        statuses, tripped = [], None
        for i in range(200):
            statuses.append(do_step(h.fmu.component, i * 1e-3, 1e-3, 1))
            if tripped is None and any(s == "warning" for s, _, _ in h.log):
                tripped = i
        assert set(statuses) == {0}
        assert h.get(["fault"]) == [4]
        warnings = [(c, m) for s, c, m in h.log if s == "warning"]
        assert len(warnings) == 1 and "pa_meas" in warnings[0][1] and "safe state" in warnings[0][1]
        assert warnings[0][0] == "logStatusWarning"
        assert 0.09 < tripped * 1e-3 < 0.12            # tracking_fault_timeout 0.1 s


def test_a_modeldescription_of_other_code_is_refused_at_instantiation(fmus):
    """A GUID that does not match the bundled code: fmi2Instantiate returns NULL with a message."""
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    md = read_model_description(str(fmus["plant"]))
    folder = extract(str(fmus["plant"]))
    messages = []
    fmu = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=folder,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="wrong")
    try:
        with pytest.raises(Exception, match="instantiate"):
            fmu.instantiate(loggingOn=True, callbacks=_callbacks(messages))
        assert any("does not match this FMU's code" in m for m in messages)
    finally:
        fmu.freeLibrary()


def _callbacks(messages):
    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE
    cb = fmi2CallbackFunctions()
    cb.logger = fmi2CallbackLoggerTYPE(lambda env, name, status, cat, msg: messages.append(msg.decode()))
    cb.allocateMemory = ctypes.cast(None, type(cb.allocateMemory))
    cb.freeMemory = ctypes.cast(None, type(cb.freeMemory))
    _callbacks.keep = cb                            # alive while the library may call it
    return cb


def test_with_pythonfmus_binary_a_refusal_still_stops_the_next_step(tmp_path):
    """The fallback runtime (no C compiler, win64): pythonfmu cannot return fmi2Error from
    fmi2SetReal, so the refusal is logged and the next fmi2DoStep is refused (fmi2Discard)."""
    import build_fmu
    fmus = build_fmu.build(tmp_path, runtime="pythonfmu")
    with _handle(fmus, "plant") as h:
        h.set({"u_valve_a": 12.0})                      # accepted by pythonfmu's binary ...
        assert h.log[-1][0] == "error" and "u_valve_a = 12 V" in h.log[-1][2]
        with pytest.raises(CoSimulationError, match="u_valve_a = 12 V") as e:
            h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)
        assert e.value.status == "discard"              # ... and the step refused
        assert all(np.isfinite(h.get(["x", "pa", "pb"])))


def test_a_tunable_parameter_can_be_changed_while_stepping(fmus):
    with _handle(fmus, "controller") as h:
        h.set({"x_meas": 0.05, "xd": 0.05, "pa_meas": 2e5, "pb_meas": 2e5})
        h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)
        assert sum(h.get(["pad", "pbd"])) == pytest.approx(4e5)      # (22) with the default Psum
        h.set({"psum": 3e5})
        h.call("fmi2DoStep", h.fmu.doStep, 1e-3, 1e-3)
        assert h.get(["psum"]) == [3e5]
        assert sum(h.get(["pad", "pbd"])) == pytest.approx(3e5)      # the law uses the new value


def test_a_step_that_does_not_start_where_the_last_one_ended_is_an_error(fmus):
    with _handle(fmus, "plant") as h:
        h.call("fmi2DoStep", h.fmu.doStep, 0.0, 1e-3)
        _refused(h, h.fmu.doStep, 2e-3, 1e-3, match="but the FMU is at t = 0.001 s")
        import ctypes as c
        t = c.c_double()
        assert raw_function(h.fmu, "fmi2GetRealStatus")(h.fmu.component, 2, c.byref(t)) == 0
        assert t.value == pytest.approx(1e-3)            # fmi2LastSuccessfulTime


def test_a_bad_value_reference_in_a_getter_enters_the_error_state(fmus):
    with _handle(fmus, "plant") as h:
        n = len(h.md.modelVariables)
        _refused(h, h.fmu.getReal, [n + 1], match=f"no variable has value reference {n + 1}")
        _refused(h, h.fmu.doStep, 0.0, 1e-3, match="error state since: fmi2GetReal")


def test_after_a_refused_value_nothing_later_in_the_same_call_is_taken(fmus):
    with _handle(fmus, "plant") as h:
        _refused(h, h.fmu.setReal, [h.vr("u_valve_a"), h.vr("u_valve_b")], [11.0, 7.0], match="u_valve_a = 11")
        assert h.get(["u_valve_b"]) == [5.0]


def test_a_state_saved_in_initialization_keeps_the_parameters_set_before_it(fmus):
    with _handle(fmus, "plant", phase="initialization") as h:
        assert h.get(["x"]) == [pytest.approx(0.075)]    # builds the model with the default x0
        h.set({"x0": 0.01})
        state = h.fmu.getFMUstate()
        h.fmu.setFMUstate(state)
        h.call("exit", h.fmu.exitInitializationMode)
        assert h.get(["x"]) == [pytest.approx(0.01)]


def test_a_serialized_state_restores_into_a_state_the_host_passes_for_reuse(fmus):
    with _handle(fmus, "plant") as h:
        h.set({"u_valve_a": 7.0})
        for k in range(50):
            h.call("fmi2DoStep", h.fmu.doStep, k * 1e-3, 1e-3)
        state = h.fmu.getFMUstate()
        data = h.fmu.serializeFMUstate(state)
        x_then = h.get(["x", "pa"])
        for k in range(50, 80):
            h.call("fmi2DoStep", h.fmu.doStep, k * 1e-3, 1e-3)
        assert h.get(["x", "pa"]) != x_then
        again = h.fmu.deSerializeFMUstate(data, state)     # into the existing state
        h.fmu.setFMUstate(again)
        assert h.get(["x", "pa"]) == x_then
        h.fmu.freeFMUstate(again)


STIFF = {"moving_mass": 1e-3, "viscous_friction": 1e5, "max_internal_steps": 5000}
"""A 1 g piston under 1e5 N s/m of viscous friction (a time constant of 10 ns): far too stiff
for 1 ms steps of the explicit integrator within 5000 internal steps."""


def test_a_step_the_plant_cannot_integrate_is_discarded_with_a_message_and_rolled_back(fmus):
    with FmuHandle("plant", fmus["plant"]) as h:
        h.call("setup", h.fmu.setupExperiment, startTime=0.0)
        h.call("enter", h.fmu.enterInitializationMode)
        h.set(STIFF)
        h.call("exit", h.fmu.exitInitializationMode)
        h.set({"u_valve_a": 10.0, "u_valve_b": 0.0})
        names = ["x", "v", "pa", "pb", "spool_a"]
        t, before = 0.0, None
        with pytest.raises(CoSimulationError, match="budget ran out.*too stiff") as e:
            for k in range(10):
                before = h.fmu.serializeFMUstate(h.fmu.getFMUstate())   # all of the state
                h.call("fmi2DoStep", h.fmu.doStep, t, 1e-3)
                t += 1e-3
        assert e.value.status == "discard"
        after = h.fmu.serializeFMUstate(h.fmu.getFMUstate())
        assert after == before                           # rolled back: time, states, mode, step size
        assert all(np.isfinite(h.get(names)))


def test_the_master_substeps_a_discarded_step_and_reports_it(fmus, tmp_path):
    from harness.cosim.connections import wire
    from harness.cosim.master import Setup, run
    setup = Setup(fmus={"plant": fmus["plant"]}, connections=wire("cmd", "plant", "u_valve_a", "u_valve_b"),
                  sources={"cmd": lambda t: {"u_valve_a": 10.0, "u_valve_b": 0.0}},
                  parameters={"plant": STIFF}, step=1e-3, stop_time=0.004, record={"plant": ["x", "pa"]},
                  retry_discard=4)
    res = run(setup)
    assert res.error is None and res.retries                 # recovered, and said so
    assert {fmu for _, fmu, _ in res.retries} == {"plant"}
    assert [n for _, _, n in res.retries[:3]] == [2, 4, 8]   # 1 ms fails, 0.5 and 0.25 ms too
    assert np.all(np.isfinite(res["x"])) and 101325.0 * 0.999 <= res["pa"].min()
    import json
    from harness.cosim.results import write_json
    doc = json.loads(write_json(res, tmp_path / "r.json").read_text())
    assert [r["substeps"] for r in doc["retries"]] == [n for _, _, n in res.retries]
    no_retry = run(replace(setup, retry_discard=0))
    assert "status discard" in no_retry.error and "too stiff" in no_retry.error


def test_without_a_c_compiler_the_build_falls_back_to_pythonfmus_binary_with_a_warning(tmp_path, monkeypatch):
    import zipfile
    import build_fmu
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    with pytest.warns(UserWarning) as caught:      # the runtime's fallback, and the plant's Python step
        fmus = build_fmu.build(tmp_path / "fallback", runtime="auto")
    assert any("keep pythonfmu's binary" in str(w.message) for w in caught)
    with pytest.warns(UserWarning, match="Python step"):
        reference = build_fmu.build(tmp_path / "pythonfmu", runtime="pythonfmu")
    for role in ("plant", "controller"):
        with zipfile.ZipFile(fmus[role]) as a, zipfile.ZipFile(reference[role]) as b:
            so = [n for n in a.namelist() if n.startswith("binaries/linux64/")]
            assert a.read(so[0]) == b.read(so[0])       # pythonfmu's library, unchanged
    with pytest.raises(Exception, match="could not be run"):
        build_fmu.build(tmp_path / "strict", runtime="native")
    monkeypatch.delenv("CC")
    monkeypatch.setenv("PATH", str(tmp_path))            # no cc, no gcc
    with pytest.raises(Exception, match="no C compiler"):
        build_fmu.build(tmp_path / "no-path", runtime="native")


@pytest.mark.parametrize("name, value, code", [("x_meas", float("nan"), 1), ("pa_meas", float("inf"), 1),
                                               ("pb_meas", -float("inf"), 1), ("x_meas", 20.0, 2)])
def test_a_failed_sensor_sends_the_controller_to_its_safe_state_not_into_an_error(fmus, name, value, code):
    """Measurements the monitor watches are taken whatever their value, with a warning and
    the variable in the log; the sample that reads it vents both chambers and reports the
    fault, one sample period later (computational delay): a rig keeps a controller that
    commands its safe state instead of one that stopped."""
    inputs = dict(x_meas=0.05, pa_meas=2.5e5, pb_meas=2.2e5, xd=0.05, pa_demand=2.5e5, pb_demand=2.2e5)
    with _handle(fmus, "controller") as h:
        set_real = raw_function(h.fmu, "fmi2SetReal")
        for k in range(5):
            h.set(inputs)
            h.call("fmi2DoStep", h.fmu.doStep, k * 1e-3, 1e-3)
        vr = (ctypes.c_uint * 1)(h.vr(name))
        assert set_real(h.fmu.component, vr, 1, (ctypes.c_double * 1)(value)) == 0   # fmi2OK, and ...
        assert name in h.log[-1][2] and h.log[-1][0] == "warning"
        assert h.get(["fault"]) == [0]                   # the reading's sample is still to come
        n_warnings = sum(s == "warning" for s, _, _ in h.log)
        assert raw_function(h.fmu, "fmi2DoStep")(h.fmu.component, 5e-3, 1e-3, 1) == 0   # goes on ...
        assert sum(s == "warning" for s, _, _ in h.log) > n_warnings                # ... and says why
        assert h.get(["u_valve_a", "u_valve_b", "fault"]) == [0.0, 0.0, code]
        outputs = [v.name for v in h.md.modelVariables if v.causality == "output" and v.type == "Real"]
        assert all(np.isfinite(h.get(outputs)))
        h.set(inputs)                                     # latched: good values do not undo it
        h.call("fmi2DoStep", h.fmu.doStep, 6e-3, 1e-3)
        assert h.get(["u_valve_a", "u_valve_b", "fault"]) == [0.0, 0.0, code]


def test_with_the_monitor_off_a_non_finite_measurement_is_refused(fmus):
    with _handle(fmus, "controller", phase="initialization") as h:
        h.set({"monitor_on": False})
        h.call("exit", h.fmu.exitInitializationMode)
        _refused(h, h.fmu.setReal, [h.vr("x_meas")], [float("nan")], match="x_meas = nan is not finite")
