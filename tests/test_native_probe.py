"""The FMI layer in C (fmu_src/fmi2_native/fmi2_native.c) against the Python adapter
(fmi_adapter.DeclaredSlave) on a probe model (tests/native_probe/probe_model.c) that has
what the reference trajectory lacks: inputs, one of them watched; a tunable parameter and a
refused retune; a calculated parameter; parameters refused together; Integer and Boolean
inputs and outputs; a feedthrough; a discarded step; messages.

The same model C runs behind both: as a native FMU (the layer, through ctypes) and as the
Python adapter's model (compiled_model.CompiledModel).  The same calls must give the same
statuses, values and log lines."""
import ctypes as C
import math
from pathlib import Path

import pytest

from fmu_src.c_compiler import find_compiler
from fmu_src.pneumatic_impedance.declarations import Declarations, Var

pytestmark = pytest.mark.skipif(not find_compiler(), reason="no C compiler (cc or gcc) on PATH")

HERE = Path(__file__).resolve().parent
PROBE = Declarations((
    Var("gain", "parameter", "1", "gain", 1.0, 0.0, 10.0, variability="tunable"),
    Var("offset", "parameter", "m", "offset", 0.0, -5.0, 5.0),
    Var("mode", "parameter", "1", "mode", 1, type="Integer", labels=("a", "b", "c")),
    Var("watch", "parameter", "1", "a Boolean parameter", True, type="Boolean"),
    Var("u", "input", "1", "the watched input", 0.0, -1.0, 1.0),
    Var("n", "input", "1", "an Integer input", 1, 0, 5, type="Integer"),
    Var("double_gain", "calculatedParameter", "1", "2 gain"),
    Var("y", "output", "m", "gain u + offset + the integral of n u", depends_on=("u",)),
    Var("count", "output", "1", "steps taken", type="Integer"),
    Var("flag", "output", "1", "u > 0", type="Boolean"),
))
VR = {v.name: i for i, v in enumerate(PROBE)}
TYPES = {v.name: v.type for v in PROBE}


@pytest.fixture(scope="module")
def probe(tmp_path_factory):
    """The probe as a role of generate.MODELS while the module runs; its native FMU."""
    from fmu_build.standalone import build_one
    from fmu_src.fmi2_native.generate import MODELS, NativeModel
    mp = pytest.MonkeyPatch()
    mp.setitem(MODELS, "probe", NativeModel("Probe", "PROBE", PROBE, (HERE / "native_probe" / "probe_model.c",)))
    try:
        yield build_one("probe", tmp_path_factory.mktemp("probe"), win64=False)
    finally:
        mp.undo()


class PythonHost:
    """The Python adapter, called as the project's runtime calls it."""

    def __init__(self):
        from fmu_src.fmi2_native.compiled_model import CompiledModel
        from fmu_src.pneumatic_impedance.fmi_adapter import DeclaredSlave, FmiCallError

        class Probe(DeclaredSlave):
            declarations = PROBE
            model_factory = staticmethod(lambda p: CompiledModel("probe", p))

        self.slave, self.error = Probe(instance_name="x"), FmiCallError

    def log(self):
        q = self.slave.log_queue
        out = [(int(m.status), m.category, m.msg) for m in q]
        q.clear()
        return out

    def set(self, names, values):
        kind = TYPES[names[0]]
        fn = getattr(self.slave, f"fmi2_set_{kind.lower()}")
        box = {"Real": float, "Integer": int, "Boolean": bool}[kind]     # as the runtime boxes them
        return fn(tuple(VR[n] for n in names), [box(x) for x in values]), None

    def get(self, names, kind=None):
        kind = kind or TYPES[names[0]]
        try:
            return 0, list(getattr(self.slave, f"fmi2_get_{kind.lower()}")(tuple(VR.get(n, 99) for n in names)))
        except self.error:
            return 3, None

    def call(self, name, *args):
        s = self.slave
        if name == "DoStep":
            return s.fmi2_do_step(*args), None
        if name == "SetupExperiment":
            return s.fmi2_setup_experiment(args[0], None, None), None
        if name == "Terminated":
            return 0, s.fmi2_terminated
        if name == "Time":
            return 0, s.fmi2_time
        if name == "GetFMUstate":
            return 0, s.fmi2_get_state()
        if name == "SetFMUstate":
            return s.fmi2_set_state(args[0]), None
        if name == "RoundTrip":               # serialized and read back
            return 0, s.fmi2_deserialize(s.fmi2_serialize(args[0]))
        method = {"Enter": "fmi2_enter_initialization_mode", "Exit": "fmi2_exit_initialization_mode",
                  "Terminate": "fmi2_terminate", "Reset": "fmi2_reset"}[name]
        return getattr(s, method)(), None


class NativeHost:
    """The native FMU's binary, through ctypes."""

    def __init__(self, binary):
        self.b, self.c = binary, binary.new()

    def log(self):
        return [(s, cat, m) for s, cat, m in self.b.messages()]

    def set(self, names, values):
        kind = TYPES[names[0]]
        arr = (C.c_double if kind == "Real" else C.c_int)
        vrs = (C.c_uint * len(names))(*(VR[n] for n in names))
        return self.b.f[f"Set{kind}"](self.c, vrs, len(names), (arr * len(values))(*values)), None

    def get(self, names, kind=None):
        kind = kind or TYPES[names[0]]
        arr = (C.c_double if kind == "Real" else C.c_int) * len(names)
        out = arr()
        st = self.b.f[f"Get{kind}"](self.c, (C.c_uint * len(names))(*(VR.get(n, 99) for n in names)), len(names),
                                    out)
        if st != 0:
            return st, None
        return st, [x if kind == "Real" else bool(x) if kind == "Boolean" else x for x in out]

    def call(self, name, *args):
        b, c = self.b, self.c
        if name == "DoStep":
            return b.DoStep(c, args[0], args[1], 1), None
        if name == "SetupExperiment":
            return b.SetupExperiment(c, 0, 0.0, args[0], 0, 0.0), None
        if name == "Terminated":
            v = (C.c_int * 1)()
            b.GetBooleanStatus(c, 3, v)
            return 0, bool(v[0])
        if name == "Time":
            t = C.c_double()
            b.GetRealStatus(c, 2, C.byref(t))
            return 0, t.value
        if name == "GetFMUstate":
            s = C.c_void_p()
            return b.GetFMUstate(c, C.byref(s)), s
        if name == "SetFMUstate":
            return b.SetFMUstate(c, args[0]), None
        if name == "RoundTrip":
            size = C.c_size_t()
            b.SerializedFMUstateSize(c, args[0], C.byref(size))
            buf = C.create_string_buffer(size.value)
            b.SerializeFMUstate(c, args[0], buf, size.value)
            back = C.c_void_p()
            return b.DeSerializeFMUstate(c, buf.raw, size.value, C.byref(back)), back
        fn = {"Enter": "EnterInitializationMode", "Exit": "ExitInitializationMode", "Terminate": "Terminate",
              "Reset": "Reset"}[name]
        return b.f[fn](c), None


def session(host) -> list:
    """The calls; per call (what, status, value read, log lines)."""
    out = []

    def rec(what, result):
        st, value = result
        if what[0] in ("GetFMUstate", "RoundTrip"):
            value = None
        out.append((what, st, value, host.log()))
        return result

    def setup(**params):
        rec(("Reset",), host.call("Reset"))
        rec(("SetupExperiment",), host.call("SetupExperiment", 0.0))
        for name, value in params.items():
            rec(("set", name, value), host.set([name], [value]))
        rec(("Enter",), host.call("Enter"))
        rec(("Exit",), host.call("Exit"))

    def step(t, h):
        return rec(("DoStep", t, h), host.call("DoStep", t, h))[0]

    def get_all():
        for kind in ("Real", "Integer", "Boolean"):
            names = [v.name for v in PROBE if v.type == kind]
            rec(("get", kind), host.get(names))

    get_all()                                           # before initialization: the model is built
    rec(("set", "gain", 11.0), host.set(["gain"], [11.0]))   # out of range
    rec(("get", "gain"), host.get(["gain"]))                 # not stored
    rec(("Terminated",), host.call("Terminated"))
    rec(("set", "gain", 4.0), host.set(["gain"], [4.0]))     # refused: the error state
    setup(offset=4.5, mode=3)                                # refused together
    rec(("get", "calc"), host.get(["double_gain"]))
    setup(gain=2.0, n=2)
    get_all()
    rec(("set", "u", 0.5), host.set(["u"], [0.5]))
    get_all()                                                # the feedthrough: y = gain u + offset
    t = 0.0
    for _ in range(6):                                       # a message at the 5th step
        step(t, 0.1)
        t += 0.1
    get_all()
    state = rec(("GetFMUstate",), host.call("GetFMUstate"))[1]
    rec(("set", "gain", 3.0), host.set(["gain"], [3.0]))     # retuned
    rec(("get", "calc"), host.get(["double_gain"]))
    rec(("set", "gain", 9.5), host.set(["gain"], [9.5]))     # the model refuses it
    rec(("Terminated",), host.call("Terminated"))
    rec(("SetFMUstate",), host.call("SetFMUstate", state))   # the way out
    rec(("Terminated",), host.call("Terminated"))
    get_all()
    rec(("set", "offset", 1.0), host.set(["offset"], [1.0]))  # fixed
    rec(("Reset",), host.call("Reset"))
    setup(gain=2.0)
    rec(("set", "n", 7), host.set(["n"], [7]))               # an Integer input out of range
    rec(("SetFMUstate",), host.call("SetFMUstate", state))
    rec(("set", "flag", 1), host.set(["flag"], [1]))         # an output
    rec(("SetFMUstate",), host.call("SetFMUstate", state))
    rec(("set", "count", 2), host.set(["count"], [2]))
    rec(("SetFMUstate",), host.call("SetFMUstate", state))
    rec(("set", "u", 0.25), host.set(["u"], [0.25]))
    rec(("set", "n", 3), host.set(["n"], [3]))
    t = 0.6
    st = step(t, 1.0)                                        # discarded, rolled back
    rec(("Time",), host.call("Time"))
    get_all()
    step(t, 1.0)                                             # the same again: refused
    rec(("Terminated",), host.call("Terminated"))
    rec(("SetFMUstate",), host.call("SetFMUstate", state))
    step(t, 1.0)                                             # restored: a new attempt, discarded
    step(t, 0.25)                                            # smaller: taken
    t += 0.25
    rec(("set", "u", math.nan), host.set(["u"], [math.nan]))  # watched: taken with a warning
    rec(("set", "u", 3.0), host.set(["u"], [3.0]))
    get_all()
    step(t, 0.1)                                             # the probe's safe state
    t += 0.1
    get_all()
    back = rec(("RoundTrip",), host.call("RoundTrip", state))[1]
    rec(("SetFMUstate",), host.call("SetFMUstate", back))
    get_all()
    t = 0.6
    for _ in range(4):
        step(t, 0.1)
        t += 0.1
    rec(("Terminate",), host.call("Terminate"))              # the 10th step's message is out already
    rec(("get", "bad vr"), host.get(["nope"], "Real"))
    rec(("get", "wrong type"), host.get(["gain"], "Integer"))
    assert st == 2
    return out


def test_the_fuzzer_finds_nothing_on_the_probe(probe):
    """The fuzzer's calls on a model with inputs, tunables and discards."""
    from harness.interop.fuzz import fuzz
    figures = fuzz({"plant": probe, "controller": probe, "reference": probe}, seed=5, sequences=100, batch=50)
    assert figures["sequences"] == 100 and figures["calls"] > 10000
    assert figures["crashes"] == [] and figures["hangs"] == [] and figures["contradictions"] == []


def test_the_layer_answers_as_the_python_adapter(probe, tmp_path):
    import zipfile

    from tests.test_native_fmu import Binary
    with zipfile.ZipFile(probe) as z:
        z.extractall(tmp_path / "probe")
    native, python = session(NativeHost(Binary(tmp_path / "probe"))), session(PythonHost())
    for a, b in zip(native, python):
        assert a == b
    assert len(native) == len(python)
    lines = [m for *_, log in native for _, _, m in log]
    warnings = [m for *_, log in native for s, cat, m in log if s == 1 and cat == "logStatusWarning"]
    for expected in ("gain = 11 1 is outside the allowed range [0, 10] 1; value refused",
                     "parameters refused: offset = 4.5 cannot go with mode 3",
                     "gain = 9.5 refused: gain 9.5 is refused by the probe",
                     "n = 7 1 is outside the allowed range [0, 5] 1; value refused",
                     "flag is a output: it cannot be set; value True refused",
                     "count is a output: it cannot be set; value 2 refused",
                     "offset is a fixed parameter: it can only be set before fmi2ExitInitializationMode; "
                     "value 1.0 refused",
                     "step from t = 0.6 s of 1 s failed and was rolled back: a step of 1 s is too long for the probe"):
        assert expected in lines, expected
    assert any("this step was discarded before from the same state and inputs" in m for m in lines)
    assert "5 steps taken" in warnings and "10 steps taken" in warnings
    assert "u = nan is not finite; allowed range [-1, 1] 1; taken: the model's monitor judges it (safe state)" \
        in warnings
    assert "u = 3: the probe goes to its safe state" in warnings
