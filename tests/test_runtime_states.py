"""FMU states between instances, the error state of every fmi2Error, and the status
queries, through raw FMI calls as a C host makes them.

FMU states belong to the FMU, not to the instance that saved them: any instance of the
same FMU can restore, serialize or free them, also after the one that saved them was freed;
a state of another FMU, or one already freed, is refused with fmi2Error and a message."""
import ctypes
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from harness.cosim.fmpy_private import raw_function, raw_functions
from harness.cosim.fmu_handle import FmuHandle

pytestmark = [pytest.mark.fmu, pytest.mark.native_runtime]
INPUTS = dict(x_meas=0.05, pa_meas=2.5e5, pb_meas=2.2e5, xd=0.06, pa_demand=2e5, pb_demand=2e5)
OUTPUTS = ["u_valve_a", "u_valve_b", "fd", "pad", "pbd"]
STIFF = {"moving_mass": 1e-3, "viscous_friction": 1e5, "max_internal_steps": 5000}
"""A 1 g piston under 1e5 N s/m: the plant's 1 ms step is discarded (tests/test_illegal_calls.py)."""


def _stepping(fmus, role, name=None):
    h = FmuHandle(name or role, fmus[role])
    h.call("setup", h.fmu.setupExperiment, startTime=0.0)
    h.call("enter", h.fmu.enterInitializationMode)
    h.call("exit", h.fmu.exitInitializationMode)
    return h


def _raw(h, name):
    return raw_function(h.fmu, name)


def _in_error_state(h, t):
    """The next doStep is refused because of the error state (nothing else changed)."""
    status = _raw(h, "fmi2DoStep")(h.fmu.component, t, 1e-3, 1)
    return status == 3 and "error state since" in h.log[-1][2]


def _run_child(code: str, fmus) -> subprocess.CompletedProcess:
    """``code`` in a fresh Python (a crash is a signal there, not the end of the test run)."""
    head = textwrap.dedent(f"""
        import ctypes, sys
        from harness.cosim.fmu_handle import FmuHandle
        fmus = {({k: str(v) for k, v in fmus.items()})!r}
        def stepping(role, name):
            h = FmuHandle(name, fmus[role])
            h.fmu.setupExperiment(startTime=0.0); h.fmu.enterInitializationMode(); h.fmu.exitInitializationMode()
            return h
        from harness.cosim.fmpy_private import raw_function
        def raw(h, name):
            return raw_function(h.fmu, name)
    """)
    return subprocess.run([sys.executable, "-c", head + textwrap.dedent(code)], capture_output=True, text=True,
                          timeout=120)


def test_a_state_freed_through_another_instance_and_both_instances_freed_is_no_crash(fmus):
    done = _run_child("""
        a, b = stepping("controller", "a"), stepping("controller", "b")
        s = ctypes.c_void_p()
        assert raw(a, "fmi2GetFMUstate")(a.fmu.component, ctypes.byref(s)) == 0
        assert raw(b, "fmi2FreeFMUstate")(b.fmu.component, ctypes.byref(s)) == 0 and not s.value
        b.fmu.freeInstance(); a.fmu.freeInstance()
        print("survived")
    """, fmus)
    assert done.returncode == 0 and done.stdout.strip() == "survived", (done.returncode, done.stderr[-2000:])


def test_a_state_outlives_the_instance_that_saved_it_and_is_freed_through_another(fmus):
    """The owner is freed first: the state stays usable (restore, serialize) through another
    instance of the same FMU and is freed through it; freeing it twice is refused, not a crash."""
    done = _run_child("""
        a, b = stepping("controller", "a"), stepping("controller", "b")
        a.set(dict(x_meas=0.05, xd=0.06))
        for k in range(5):
            a.step(k * 1e-3, 1e-3)
        s = ctypes.c_void_p()
        assert raw(a, "fmi2GetFMUstate")(a.fmu.component, ctypes.byref(s)) == 0
        a.fmu.freeInstance()
        assert raw(b, "fmi2SetFMUstate")(b.fmu.component, s) == 0
        b.step(5e-3, 1e-3)                                  # from where a was
        size = ctypes.c_size_t()
        assert raw(b, "fmi2SerializedFMUstateSize")(b.fmu.component, s, ctypes.byref(size)) == 0 and size.value
        again = ctypes.c_void_p(s.value)
        assert raw(b, "fmi2FreeFMUstate")(b.fmu.component, ctypes.byref(s)) == 0
        assert raw(b, "fmi2FreeFMUstate")(b.fmu.component, ctypes.byref(again)) == 3     # freed already
        assert "not a live state of this FMU" in b.log[-1][2]
        assert raw(b, "fmi2SetFMUstate")(b.fmu.component, again) == 3
        b.fmu.freeInstance()
        print("survived")
    """, fmus)
    assert done.returncode == 0 and done.stdout.strip() == "survived", (done.returncode, done.stderr[-2000:])


def test_a_state_restored_into_another_instance_of_the_same_fmu_goes_on_exactly_as_its_owner(fmus):
    with _stepping(fmus, "controller", "a") as a, _stepping(fmus, "controller", "b") as b:
        for k in range(30):
            a.set(dict(INPUTS, x_meas=0.05 + 1e-4 * k))
            a.step(k * 1e-3, 1e-3)
        s = ctypes.c_void_p()
        assert _raw(a, "fmi2GetFMUstate")(a.fmu.component, ctypes.byref(s)) == 0
        b.set(dict(INPUTS, xd=0.02))                        # b has been elsewhere
        b.step(0.0, 1e-3)
        assert _raw(b, "fmi2SetFMUstate")(b.fmu.component, s) == 0
        assert b.get(OUTPUTS) == a.get(OUTPUTS)
        for k in range(30, 60):
            for h in (a, b):
                h.set(dict(INPUTS, x_meas=0.05 + 1e-4 * k))
                h.step(k * 1e-3, 1e-3)
            assert b.get(OUTPUTS) == a.get(OUTPUTS)         # bit for bit
        assert len({a.get(["u_valve_a"])[0], *a.get(["u_valve_b"])}) > 1
        assert _raw(b, "fmi2FreeFMUstate")(b.fmu.component, ctypes.byref(s)) == 0


def test_a_state_of_another_fmu_is_refused_with_a_message_and_not_read(fmus):
    with _stepping(fmus, "plant") as p, _stepping(fmus, "controller") as c:
        s = ctypes.c_void_p()
        assert _raw(p, "fmi2GetFMUstate")(p.fmu.component, ctypes.byref(s)) == 0
        for call, args in (("fmi2SetFMUstate", (s,)), ("fmi2FreeFMUstate", (ctypes.byref(s),)),
                           ("fmi2SerializedFMUstateSize", (s, ctypes.byref(ctypes.c_size_t())))):
            assert _raw(c, call)(c.fmu.component, *args) == 3
            assert c.log[-1][0] == "error" and "not a live state of this FMU" in c.log[-1][2], c.log[-1]
        assert s.value                                      # not freed by the controller
        assert _raw(p, "fmi2FreeFMUstate")(p.fmu.component, ctypes.byref(s)) == 0


# --- every fmi2Error enters the error state -------------------------------------------------
def _calls(h):
    """(name, call) of refusals the runtime itself makes; each returns fmi2Error."""
    c, f = h.fmu.component, raw_functions(h.fmu)
    vr, n = (ctypes.c_uint * 1)(h.vr("u_valve_a")), 1
    real, order = (ctypes.c_double * 1)(), (ctypes.c_int * 1)(1)
    state = ctypes.c_void_p()
    assert f["fmi2GetFMUstate"](c, ctypes.byref(state)) == 0
    h._keep = state
    tiny = (ctypes.c_char * 1)()
    return [
        ("fmi2CancelStep", lambda: f["fmi2CancelStep"](c)),
        ("fmi2GetDirectionalDerivative", lambda: f["fmi2GetDirectionalDerivative"](c, vr, n, vr, n, real, real)),
        ("fmi2SetRealInputDerivatives", lambda: f["fmi2SetRealInputDerivatives"](c, vr, n, order, real)),
        ("fmi2GetRealOutputDerivatives", lambda: f["fmi2GetRealOutputDerivatives"](c, vr, n, order, real)),
        ("fmi2SetFMUstate", lambda: f["fmi2SetFMUstate"](c, None)),
        ("fmi2GetFMUstate", lambda: f["fmi2GetFMUstate"](c, None)),
        ("fmi2SerializeFMUstate", lambda: f["fmi2SerializeFMUstate"](c, state, tiny, 1)),
        ("fmi2SerializedFMUstateSize",
         lambda: f["fmi2SerializedFMUstateSize"](c, None, ctypes.byref(ctypes.c_size_t()))),
        ("fmi2SerializedFMUstateSize", lambda: f["fmi2SerializedFMUstateSize"](c, state, None)),
        ("fmi2DeSerializeFMUstate", lambda: f["fmi2DeSerializeFMUstate"](c, tiny, 1, None)),
        ("fmi2SetString", lambda: f["fmi2SetString"](c, vr, n, (ctypes.c_char_p * 1)(b"\xff\xfe"))),
        ("fmi2GetRealStatus", lambda: f["fmi2GetRealStatus"](c, 2, None)),
        ("fmi2GetBooleanStatus", lambda: f["fmi2GetBooleanStatus"](c, 3, None)),
    ]


@pytest.mark.parametrize("index", range(13))
def test_every_error_the_runtime_returns_enters_the_error_state_with_a_one_line_message(fmus, index):
    with _stepping(fmus, "plant") as h:
        h.step(0.0, 1e-3)
        name, call = _calls(h)[index]
        assert call() == 3
        status, _, message = h.log[-1]
        assert status == "error" and message.startswith(name) and "\n" not in message, h.log[-1]
        assert "Traceback" not in message and "internal error" not in message
        assert _in_error_state(h, 1e-3)
        assert _raw(h, "fmi2SetFMUstate")(h.fmu.component, h._keep) == 0   # the way out
        h.step(1e-3, 1e-3)


# --- status queries and a discarded step ---------------------------------------------------------
def test_status_queries_answer_as_fmi2_says(fmus):
    with _stepping(fmus, "controller") as h:
        c, f = h.fmu.component, raw_functions(h.fmu)
        h.step(0.0, 1e-3)
        status = ctypes.c_int(-1)
        assert f["fmi2GetStatus"](c, 0, ctypes.byref(status)) == 2          # fmi2DoStepStatus: Discard
        assert h.log[-1][0] == "discard" and "never returns fmi2Pending" in h.log[-1][2]
        assert f["fmi2GetStringStatus"](c, 1, ctypes.byref(ctypes.c_char_p())) == 2
        assert f["fmi2GetIntegerStatus"](c, 0, ctypes.byref(ctypes.c_int())) == 2
        t, terminated = ctypes.c_double(), ctypes.c_int(-1)
        assert f["fmi2GetRealStatus"](c, 2, ctypes.byref(t)) == 0 and t.value == 1e-3
        assert f["fmi2GetBooleanStatus"](c, 3, ctypes.byref(terminated)) == 0 and terminated.value == 0
        h.step(1e-3, 1e-3)                                  # a Discard is not the error state


def _plant_at_a_discard(fmus):
    """A stiff plant stepped by 1 ms until a step is discarded: (handle, time of that step)."""
    h = FmuHandle("plant", fmus["plant"])
    h.call("setup", h.fmu.setupExperiment, startTime=0.0)
    h.call("enter", h.fmu.enterInitializationMode)
    h.set(STIFF)
    h.call("exit", h.fmu.exitInitializationMode)
    for k in range(20):
        h.set(PUSH)
        status = _raw(h, "fmi2DoStep")(h.fmu.component, k * 1e-3, 1e-3, 1)
        if status == 2:
            return h, k * 1e-3
        assert status == 0
    raise AssertionError("no step was discarded")


PUSH = {"u_valve_a": 10.0, "u_valve_b": 0.0}


def test_a_discarded_step_requested_again_unchanged_ends_in_an_error_so_retry_loops_end(fmus):
    """As fmusim does after fmi2Discard: read fmi2LastSuccessfulTime and fmi2Terminated, set the
    same inputs again and repeat the same step.  The repeat is refused with fmi2Error and the
    reason; fmi2Terminated is then true."""
    h, t = _plant_at_a_discard(fmus)
    with h:
        c, f = h.fmu.component, raw_functions(h.fmu)
        t_now, terminated = ctypes.c_double(), ctypes.c_int(-1)
        status = 2
        for k in range(6):
            assert f["fmi2GetRealStatus"](c, 2, ctypes.byref(t_now)) == 0 and t_now.value == t   # rolled back
            assert f["fmi2GetBooleanStatus"](c, 3, ctypes.byref(terminated)) == 0
            if terminated.value or status == 3:
                break
            h.set(PUSH)
            status = f["fmi2DoStep"](c, t, 1e-3, 1)
        assert (k, status, terminated.value) == (1, 3, 1)   # the first repeat refused, and it says so
        assert "discarded before from the same state and inputs" in h.log[-1][2]
        assert "take smaller steps" in h.log[-1][2]
        assert all(np.isfinite(h.get(["x", "pa", "pb"])))


def test_after_a_discard_a_smaller_step_a_restore_or_other_inputs_are_new_attempts(fmus):
    h, t = _plant_at_a_discard(fmus)
    with h:
        c, f = h.fmu.component, raw_functions(h.fmu)
        before = ctypes.c_void_p()
        assert f["fmi2GetFMUstate"](c, ctypes.byref(before)) == 0
        assert f["fmi2DoStep"](c, t, 0.25e-3, 1) in (0, 2)  # smaller: run, not refused
        assert f["fmi2SetFMUstate"](c, before) == 0
        assert f["fmi2DoStep"](c, t, 1e-3, 1) == 2          # after a restore: run again (and discarded)
        h.set({"u_valve_a": 5.0, "u_valve_b": 5.0})         # other inputs: run again
        assert f["fmi2DoStep"](c, t, 1e-3, 1) in (0, 2)
        assert not any("discarded before" in m for _, _, m in h.log)
