"""The standalone FMUs (C, no Python inside: fmu_src/fmi2_native): the ReferenceTrajectory
built by fmu_build.standalone against its Python FMU.

- its modelDescription declares the Python FMU's variables (and units, structure, default
  experiment, log categories), for every role;
- under fmpy (simulate_fmu, FMU2Slave) its outputs are the Python FMU's bit for bit;
- the same call sequences (refused values, bad value references, calls out of phase, the
  error state and the ways out) give the Python FMU's statuses and log lines;
- NULL arguments, foreign, freed and garbled states are refused, never a crash; FMU states
  round-trip through serialization and between instances; instances run in threads;
- the FMU rebuilt from its sources/ alone gives the same outputs;
- the win64 DLL (mingw) under wine prints what the linux64 binary prints, to the bound
  stated in test_win64_binary_under_wine;
- the call fuzzer (harness/interop/fuzz.py) finds no crash, hang or contradiction.
"""
import ctypes as C
import math
import os
import shutil
import struct
import subprocess
import threading
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

from fmu_src.c_compiler import find_compiler

pytestmark = pytest.mark.skipif(not find_compiler(), reason="no C compiler (cc or gcc) on PATH")

HERE = Path(__file__).resolve().parent
FMI2_HEADERS = HERE.parent / "fmu_src" / "fmi2_native"
OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3
XD, XD_DOT, XD_DDOT, PA, PB = 12, 13, 14, 15, 16
OUTPUTS = (XD, XD_DOT, XD_DDOT, PA, PB)
NOT_A_STATE = "the FMU state given is not a live state of this FMU (another FMU's, or freed)"


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    from fmu_build.standalone import build_native
    return build_native(tmp_path_factory.mktemp("native"), roles=("reference",))["reference"]


@pytest.fixture(scope="module")
def unpacked(native, tmp_path_factory):
    folder = tmp_path_factory.mktemp("native_unpacked")
    with zipfile.ZipFile(native) as z:
        z.extractall(folder)
    return folder


# --- the modelDescription -------------------------------------------------------------
def _tree(e):
    """An element as (tag, attributes, children), whitespace ignored."""
    return e.tag, dict(e.attrib), [_tree(c) for c in e]


def _md(fmu):
    return ET.fromstring(zipfile.ZipFile(fmu).read("modelDescription.xml"))


@pytest.mark.parametrize("role", ["reference", "controller", "plant"])
def test_model_description_declares_the_python_fmus_variables(fmus, role):
    from fmu_build.standalone import model_description
    from fmu_src.fmi2_native.generate import MODELS
    py = _md(fmus[role])
    nat = ET.fromstring(model_description(role, "guid-of-the-c", "v", []).encode())
    assert [_tree(sv) for sv in nat.find("ModelVariables")] == [_tree(sv) for sv in py.find("ModelVariables")]
    for tag in ("UnitDefinitions", "LogCategories", "DefaultExperiment", "ModelStructure"):
        assert _tree(nat.find(tag)) == _tree(py.find(tag)), tag
    for key in ("fmiVersion", "modelName", "description", "author", "license", "variableNamingConvention"):
        assert nat.get(key) == py.get(key), key
    assert nat.get("modelName") == MODELS[role].model_name
    cs, pcs = nat.find("CoSimulation"), py.find("CoSimulation")
    for key in ("modelIdentifier", "needsExecutionTool", "canGetAndSetFMUstate", "canSerializeFMUstate",
                "canHandleVariableCommunicationStepSize", "canBeInstantiatedOnlyOncePerProcess"):
        assert cs.get(key) == pcs.get(key), key
    assert cs.get("needsExecutionTool") == "false" and cs.get("providesDirectionalDerivative") == "false"


def test_the_fmu_holds_its_binaries_sources_and_documentation(native, fmus):
    names = set(zipfile.ZipFile(native).namelist())
    assert {"modelDescription.xml", "binaries/linux64/ReferenceTrajectory.so", "documentation/index.html",
            "sources/buildDescription.xml", "sources/fmi2_native.c", "sources/nm_context.c",
            "sources/trajectory_model.c", "sources/ref_variables.h", "sources/native_model.h",
            "sources/fmi2Functions.h", "sources/nm_fmu.h"} <= names
    assert not any(n.startswith("resources/") or n.endswith(".py") for n in names)   # no Python inside
    md, py = _md(native), _md(fmus["reference"])
    assert md.get("guid") != py.get("guid") and md.get("guid") in zipfile.ZipFile(native).read(
        "sources/nm_fmu.h").decode()
    listed = {f.get("name") for f in md.find("CoSimulation/SourceFiles")}
    build = ET.fromstring(zipfile.ZipFile(native).read("sources/buildDescription.xml"))
    c_files = {n[len("sources/"):] for n in names if n.startswith("sources/") and n.endswith(".c")}
    assert listed == {f.get("name") for f in build.iter("SourceFile")} == c_files
    if shutil.which("x86_64-w64-mingw32-gcc"):
        assert "binaries/win64/ReferenceTrajectory.dll" in names


# --- under fmpy ----------------------------------------------------------------------
CASES = ({}, {"kind": 2, "pa_amplitude": 5e4, "pa_frequency": 7.0, "t_start": 0.25},
         {"x_start": 0.1, "x_end": 0.02, "speed": 0.2, "t_start": 0.1})


@pytest.mark.parametrize("params", CASES)
def test_simulate_fmu_gives_the_python_fmus_outputs_bit_for_bit(native, fmus, params):
    import fmpy
    kw = dict(stop_time=2.0, output_interval=1e-3, start_values=params)
    a = fmpy.simulate_fmu(str(fmus["reference"]), **kw)
    b = fmpy.simulate_fmu(str(native), **kw)
    assert a.dtype.names == b.dtype.names and len(a) == len(b) == 2001
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name]), name


def _slave(fmu, folder):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave
    unzipdir = extract(str(fmu), unzipdir=str(folder))
    md = read_model_description(unzipdir)
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="x")
    s.instantiate()
    return s


def test_fmu2slave_steps_and_states_as_the_python_fmu(native, fmus, tmp_path):
    """A host that adds up uneven steps (t += h) and saves, serializes and restores states."""
    slaves = [_slave(fmus["reference"], tmp_path / "py"), _slave(native, tmp_path / "c")]
    for s in slaves:
        s.setupExperiment(startTime=0.0)
        s.setInteger([0], [2])
        s.setReal([9, 4], [3e4, 0.05])
        s.enterInitializationMode()
        s.exitInitializationMode()
    steps = [1e-3, 5e-4, 2.5e-3, 1e-3, 3e-4] * 120
    rows, blobs = [[], []], [None, None]
    for i, s in enumerate(slaves):
        t = 0.0
        for k, h in enumerate(steps):
            s.doStep(t, h)
            t += h
            rows[i].append(s.getReal(list(OUTPUTS)))
            if k == 300:
                state = s.getFMUstate()
                blobs[i] = s.serializeFMUstate(state)
                s.freeFMUstate(state)
                t_saved = t
        back = s.deSerializeFMUstate(blobs[i])
        s.setFMUstate(back)
        s.freeFMUstate(back)
        t = t_saved
        for h in steps[301:]:
            s.doStep(t, h)
            t += h
        assert s.getReal(list(OUTPUTS)) == rows[i][-1]
    assert rows[0] == rows[1]
    for s in slaves:
        s.terminate()
        s.freeInstance()


# --- the calls, through ctypes --------------------------------------------------------
class Binary:
    """An FMU binary's functions, called as a C host calls them, with the log kept."""

    def __init__(self, folder: Path, library: Path | None = None):
        from fmpy import read_model_description

        from harness.interop.fuzz import _ALLOC, _FREE, _LOGGER, SIGNATURES, _Callbacks, _libc
        md = read_model_description(str(folder))
        self.guid = md.guid.encode()
        self.lib = C.CDLL(str(library or folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"))
        self.f = {}
        for name, (res, args) in SIGNATURES.items():
            fn = getattr(self.lib, "fmi2" + name)
            fn.restype, fn.argtypes = res, args
            self.f[name] = fn
        self.log = []
        self.uri = folder.joinpath("resources").as_uri().encode()
        self._logger = _LOGGER(lambda env, name, status, cat, msg: self.log.append(
            (status, cat.decode(), msg.decode().replace("%%", "%"))))
        self.callbacks = _Callbacks(self._logger, _ALLOC(lambda n, s: _libc.calloc(n, s)), _FREE(_libc.free),
                                    None, None)

    def new(self, name=b"x", logging=0):
        c = self.f["Instantiate"](name, 1, self.guid, self.uri, C.addressof(self.callbacks), 0, logging)
        assert c
        return c

    def __getattr__(self, name):
        return self.f[name]

    def messages(self):
        out, self.log[:] = list(self.log), []
        return out


def reals(*x):
    return (C.c_double * len(x))(*x)


def vrs(*v):
    return (C.c_uint * len(v))(*v)


def ints(*x):
    return (C.c_int * len(x))(*x)


def script(b: Binary) -> list:
    """One host's calls, good and bad; every status and log line, in order."""
    out = []

    def call(name, *args):
        out.append((name, b.f[name](c, *args), b.messages()))
        return out[-1][1]

    c = b.new()
    call("SetReal", vrs(3), 1, reals(0.0))                     # speed = 0: outside (0, 100]
    call("GetReal", vrs(3), 1, reals(0.0))
    call("EnterInitializationMode")                            # refused: the error state
    call("GetBooleanStatus", 3, ints(0))
    call("Reset")
    call("SetReal", vrs(1), 1, reals(math.nan))                # not finite
    call("Reset")
    call("SetInteger", vrs(0), 1, ints(3))                     # kind 3 of 1..2
    call("Reset")
    call("SetReal", vrs(XD), 1, reals(1.0))                    # an output
    call("Reset")
    call("GetReal", vrs(99), 1, reals(0.0))                    # no such value reference
    call("Reset")
    call("GetInteger", vrs(1), 1, ints(0))                     # a Real read as an Integer
    call("Reset")
    call("SetReal", vrs(1, 99), 2, reals(0.5, 1.0))            # the first taken, then refused
    call("Reset")
    call("DoStep", 0.0, 1e-3, 1)                               # before initialization
    call("Reset")
    call("ExitInitializationMode")                             # out of phase
    call("Reset")
    call("GetString", vrs(0), 1, (C.c_char_p * 1)())
    call("Reset")
    call("SetupExperiment", 0, 0.0, math.inf, 0, 0.0)          # start time not finite
    call("Reset")
    for name in ("GetDirectionalDerivative", "SetRealInputDerivatives", "GetRealOutputDerivatives", "CancelStep"):
        if name == "GetDirectionalDerivative":
            call(name, vrs(0), 1, vrs(0), 1, reals(0.0), reals(0.0))
        elif name == "CancelStep":
            call(name)
        else:
            call(name, vrs(0), 1, ints(1), reals(0.0))
        call("Reset")
    for kind in range(4):
        call("GetStatus", kind, ints(0))
        call("GetIntegerStatus", kind, ints(0))
        call("GetStringStatus", kind, (C.c_char_p * 1)())
    call("SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
    call("SetInteger", vrs(0), 1, ints(2))
    call("EnterInitializationMode")
    call("ExitInitializationMode")
    call("SetReal", vrs(1), 1, reals(0.5))                     # a fixed parameter after initialization
    call("GetBooleanStatus", 3, ints(0))
    state, t = C.c_void_p(), C.c_double()
    call("Reset")
    call("SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
    call("EnterInitializationMode")
    call("ExitInitializationMode")
    call("DoStep", 0.0, 1e-3, 1)
    call("GetFMUstate", C.byref(state))                        # saved before the error below
    call("DoStep", 100.0, 1e12, 1)                             # not at the FMU's time
    call("DoStep", 1e-3, 1e-3, 1)                              # refused: the error state
    call("GetRealStatus", 2, C.byref(t))
    out.append(("time", t.value, []))
    call("SetFMUstate", state)                                 # the way out
    call("DoStep", 1e-3, math.nan, 1)
    call("SetFMUstate", state)
    call("DoStep", 1e-3, 1e-3, 1)
    call("GetReal", vrs(*OUTPUTS), 5, reals(*[0.0] * 5))
    call("GetRealStatus", 2, C.byref(t))
    out.append(("time", t.value, []))
    call("Terminate")
    call("SetReal", vrs(4), 1, reals(1.0))                     # after fmi2Terminate
    call("DoStep", 2e-3, 1e-3, 1)
    call("FreeFMUstate", C.byref(state))
    b.FreeInstance(c)
    return out


def test_calls_are_answered_as_the_python_fmu_answers_them(unpacked, fmus, tmp_path):
    with zipfile.ZipFile(fmus["reference"]) as z:
        z.extractall(tmp_path / "py")
    nat, py = script(Binary(unpacked)), script(Binary(tmp_path / "py"))
    assert [(n, s) for n, s, _ in nat] == [(n, s) for n, s, _ in py]
    assert nat == py
    lines = [m for _, _, log in nat for _, _, m in log]
    for expected in ("speed = 0 m/s is outside the allowed range (0, 100] m/s; value refused",
                     "x_start = nan is not finite; allowed range [-1, 11] m; value refused",
                     "kind = 3 1 is outside the allowed range [1, 2] 1; value refused",
                     "xd is a output: it cannot be set; value 1.0 refused",
                     "fmi2GetReal: no variable has value reference 99 (this FMU has 0..16)",
                     "fmi2GetInteger: x_start (value reference 1) is a Real, not a Integer",
                     "x_start is a fixed parameter: it can only be set before fmi2ExitInitializationMode; "
                     "value 0.5 refused",
                     "fmi2DoStep called when the FMU is instantiated: only allowed after "
                     "fmi2ExitInitializationMode and before fmi2Terminate",
                     "fmi2DoStep at t = 0.001 s: the communication step nan s must be positive and finite",
                     "fmi2SetReal after fmi2Terminate is not allowed",
                     "fmi2GetDirectionalDerivative: not supported by this FMU (see its modelDescription)"):
        assert expected in lines, expected
    assert any(m.startswith("fmi2DoStep at t = 100 s, but the FMU is at t = 0.001 s: a step must start where "
                            "the last one ended") for m in lines)
    assert any(m.startswith("fmi2EnterInitializationMode refused: the FMU is in its error state since: speed = 0")
               for m in lines)


def test_null_arguments_and_foreign_states_are_refused(unpacked, tmp_path):
    b = Binary(unpacked)
    c = b.new()
    null = C.cast(None, C.POINTER(C.c_uint))
    assert b.GetReal(c, null, 1, reals(0.0)) == ERROR
    assert b.messages()[-1][2] == "fmi2GetReal: no value references given (NULL)"
    assert b.Reset(c) == OK
    assert b.SetReal(c, vrs(1), 1, C.cast(None, C.POINTER(C.c_double))) == ERROR
    assert b.messages()[-1][2] == "fmi2SetReal: no values given (NULL)"
    b.Reset(c)
    assert b.GetFMUstate(c, None) == ERROR
    assert b.messages()[-1][2] == "fmi2GetFMUstate: no place for the state (NULL)"
    b.Reset(c)
    assert b.SetFMUstate(c, None) == ERROR
    assert b.messages()[-1][2] == "fmi2SetFMUstate: no FMU state given (NULL)"
    b.Reset(c)
    assert b.SerializedFMUstateSize(c, None, None) == ERROR
    assert b.GetRealStatus(c, 2, None) == ERROR and b.GetBooleanStatus(c, 3, None) == ERROR
    b.Reset(c)
    for call, args in (("DoStep", (0.0, 1e-3, 1)), ("Reset", ()), ("SetReal", (vrs(1), 1, reals(0.0)))):
        assert b.f[call](None, *args) == ERROR     # no instance: nothing to log to
    b.FreeInstance(None)
    # debug logging: categories as the modelDescription lists them; warnings and errors reach
    # the logger whatever it says (the instance above was made with loggingOn false)
    b.messages()
    cats = (C.c_char_p * 2)(b"logStatusError", b"logAll")
    assert b.SetDebugLogging(c, 1, 2, C.cast(cats, C.c_void_p)) == OK
    assert b.SetDebugLogging(c, 0, 0, None) == OK and b.messages() == []
    assert b.SetReal(c, vrs(3), 1, reals(-1.0)) == ERROR
    assert b.messages() == [(ERROR, "logStatusError",
                             "speed = -1 m/s is outside the allowed range (0, 100] m/s; value refused")]
    b.Reset(c)
    # not a state: a buffer of the host's, one freed, one of another copy of the FMU
    fake = C.create_string_buffer(4096)
    assert b.SetFMUstate(c, C.addressof(fake)) == ERROR and b.messages()[-1][2] == "fmi2SetFMUstate: " + NOT_A_STATE
    b.Reset(c)
    s = C.c_void_p()
    assert b.GetFMUstate(c, C.byref(s)) == OK
    freed = s.value
    assert b.FreeFMUstate(c, C.byref(s)) == OK and s.value is None
    assert b.SetFMUstate(c, freed) == ERROR and b.messages()[-1][2] == "fmi2SetFMUstate: " + NOT_A_STATE
    assert b.FreeFMUstate(c, C.byref(C.c_void_p(freed))) == ERROR
    b.Reset(c)
    shutil.copytree(unpacked, tmp_path / "copy")
    other = Binary(tmp_path / "copy")                 # another copy of the binary: its own states
    oc = other.new()
    os_ = C.c_void_p()
    assert other.GetFMUstate(oc, C.byref(os_)) == OK
    assert b.SetFMUstate(c, os_) == ERROR and b.messages()[-1][2] == "fmi2SetFMUstate: " + NOT_A_STATE
    b.Reset(c)
    # serialized states: another FMU's, cut short, garbled
    size = C.c_size_t()
    assert other.SerializedFMUstateSize(oc, os_, C.byref(size)) == OK
    buf = C.create_string_buffer(size.value)
    assert other.SerializeFMUstate(oc, os_, buf, size.value // 2) == ERROR   # a buffer too small
    assert "is smaller than the state's" in other.messages()[-1][2]
    other.Reset(oc)
    assert other.SerializeFMUstate(oc, os_, buf, size.value) == OK
    data = buf.raw
    back = C.c_void_p()
    assert b.DeSerializeFMUstate(c, data, len(data), C.byref(back)) == OK   # the same FMU: taken
    assert b.SetFMUstate(c, back) == OK and b.FreeFMUstate(c, C.byref(back)) == OK
    garbled = data[:300] + bytes([data[300] ^ 1]) + data[301:]
    for bad, why in ((data[:100], "shorter than the header"), (data[:-1], "bytes, its header says"),
                     (bytes(reversed(data)), "does not start with the header"), (garbled, "checksum")):
        assert b.DeSerializeFMUstate(c, bad, len(bad), C.byref(C.c_void_p())) == ERROR
        msg = b.messages()[-1][2]
        assert msg.startswith("fmi2DeSerializeFMUstate: not a serialized state of this FMU: ") and why in msg, msg
        b.Reset(c)
    py_state = b"\x00" * 64 + b'{"guid": "x"}'
    assert b.DeSerializeFMUstate(c, py_state, len(py_state), C.byref(C.c_void_p())) == ERROR
    other.FreeFMUstate(oc, C.byref(os_))
    other.FreeInstance(oc)
    b.FreeInstance(c)


def test_states_belong_to_the_fmu_and_restore_exactly(unpacked):
    """A state saved by one instance restores in another, also after the first is freed; the
    other instance then goes on bit for bit as the first did."""
    b = Binary(unpacked)
    a, z = b.new(b"a"), b.new(b"z")
    for c in (a, z):
        b.SetInteger(c, vrs(0), 1, ints(2))
        b.SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
        b.EnterInitializationMode(c)
        b.ExitInitializationMode(c)
    t, h, s = 0.0, 1e-3, C.c_void_p()
    for k in range(500):
        assert b.DoStep(a, t, h, 1) == OK
        t += h
        if k == 199:
            assert b.GetFMUstate(a, C.byref(s)) == OK
            t_saved = t
    out_a = reals(*[0.0] * 5)
    b.GetReal(a, vrs(*OUTPUTS), 5, out_a)
    b.FreeInstance(a)
    assert b.SetFMUstate(z, s) == OK
    t = t_saved
    for _ in range(300):
        assert b.DoStep(z, t, h, 1) == OK
        t += h
    out_z = reals(*[0.0] * 5)
    b.GetReal(z, vrs(*OUTPUTS), 5, out_z)
    assert list(out_z) == list(out_a)
    assert b.FreeFMUstate(z, C.byref(s)) == OK
    b.FreeInstance(z)
    assert not [m for m in b.log if m[0] != OK]


def test_instances_run_in_threads(unpacked):
    b = Binary(unpacked)

    def run(kind, steps, out, index):
        c = b.new(f"t{index}".encode())
        b.SetInteger(c, vrs(0), 1, ints(kind))
        b.SetReal(c, vrs(9), 1, reals(1e4 * index))
        b.SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0)
        b.EnterInitializationMode(c)
        b.ExitInitializationMode(c)
        t, rows, y = 0.0, [], reals(*[0.0] * 5)
        for k in range(steps):
            h = (1e-3, 5e-4, 2e-3)[k % 3]
            assert b.DoStep(c, t, h, 1) == OK
            t += h
            b.GetReal(c, vrs(*OUTPUTS), 5, y)
            rows.append(tuple(y))
            if k % 50 == 0:                      # states made and freed beside the other threads
                s = C.c_void_p()
                assert b.GetFMUstate(c, C.byref(s)) == OK and b.SetFMUstate(c, s) == OK
                assert b.FreeFMUstate(c, C.byref(s)) == OK
        b.FreeInstance(c)
        out[index] = rows

    alone, together = {}, {}
    for i in range(8):
        run(1 + i % 2, 3000, alone, i)
    threads = [threading.Thread(target=run, args=(1 + i % 2, 3000, together, i)) for i in range(8)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert together == alone


# --- built again from its sources -----------------------------------------------------
def test_rebuilt_from_its_sources_alone_it_gives_the_same_outputs(native, tmp_path):
    import fmpy
    folder = tmp_path / "fmu"
    with zipfile.ZipFile(native) as z:
        z.extractall(folder)
    cc = shutil.which("gcc") or find_compiler()[0]
    work = tmp_path / "build"
    shutil.copytree(folder / "sources", work / "sources")
    sources = sorted(str(p.relative_to(work)) for p in (work / "sources").glob("*.c"))
    done = subprocess.run([cc, "-shared", "-fPIC", *sources, "-o", "x.so"], cwd=work, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    shutil.copyfile(work / "x.so", folder / "binaries" / "linux64" / "ReferenceTrajectory.so")
    kw = dict(stop_time=1.0, output_interval=1e-3, start_values={"kind": 2, "pa_amplitude": 1e4})
    a, b = fmpy.simulate_fmu(str(native), **kw), fmpy.simulate_fmu(str(folder), **kw)
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name]), name


# --- win64 under wine -----------------------------------------------------------------
def _bits_rows(text: str) -> dict:
    rows = {}
    for line in text.splitlines():
        f = line.split()
        if len(f) == 7 and f[0] == "step":
            rows[int(f[1])] = [struct.unpack("<d", struct.pack("<Q", int(x, 16)))[0] for x in f[2:]]
    return rows


@pytest.mark.skipif(not (shutil.which("x86_64-w64-mingw32-gcc") and shutil.which("wine")),
                    reason="no mingw-w64 or no wine")
def test_win64_binary_under_wine(unpacked, tmp_path, wine_prefix):
    """The DLL needs nothing beyond KERNEL32 and msvcrt; run by a C host under wine, it prints
    the linux64 binary's log lines and, for the ramp, its outputs bit for bit.  The sine and
    the pressure demand differ where the maths libraries do: the DLL's sin and cos are
    mingw-w64's (libmingwex, the x87 fsin/fcos instructions), the .so's glibc's (those CPython
    calls).  Measured over 20,000 steps: the values of sin and cos differ by at most
    2^-52 (one unit in the last place of 1.0), so each output by at most 2^-51 of its
    amplitude (A, A w, A w^2) plus one rounding of the sum it is added to."""
    from fmu_build.standalone import ALLOWED_IMPORTS, dll_imports
    dll = unpacked / "binaries" / "win64" / "ReferenceTrajectory.dll"
    assert dll.is_file()
    imports = dll_imports(dll)
    assert imports and all(ALLOWED_IMPORTS.match(d) for d in imports), imports
    source = HERE / "c_host" / "fmi2_native_host.c"
    flags = ["-O2", "-std=c99", "-Wall", "-Wextra", f"-I{FMI2_HEADERS}"]
    host, exe = tmp_path / "host", tmp_path / "host.exe"
    for cmd in ([shutil.which("gcc") or find_compiler()[0], *flags, str(source), "-o", str(host), "-ldl"],
                ["x86_64-w64-mingw32-gcc", *flags, str(source), "-o", str(exe), "-static-libgcc"]):
        done = subprocess.run(cmd, capture_output=True, text=True)
        assert done.returncode == 0 and not done.stderr.strip(), done.stderr
    guid = ET.parse(unpacked / "modelDescription.xml").getroot().get("guid")
    env = dict(os.environ, WINEPREFIX=wine_prefix, WINEDEBUG="-all",
               WINEDLLOVERRIDES="mscoree,mshtml=")      # the session's prefix, without Mono or Gecko
    steps, h, amplitude, w, pa_amp = 20000, 1e-3, 0.05, 2 * math.pi * 1.5, 5e4
    for kind in (1, 2):
        lin = subprocess.run([str(host), str(unpacked / "binaries" / "linux64" / "ReferenceTrajectory.so"), guid,
                              str(kind), str(steps), str(h)], capture_output=True, text=True, timeout=60)
        win = subprocess.run(["wine", str(exe), str(dll), guid, str(kind), str(steps), str(h)],
                             capture_output=True, text=True, timeout=120, env=env)
        assert lin.returncode == 0 and win.returncode == 0, (lin.stdout[-500:], win.stdout[-500:], win.stderr[-500:])
        lin_lines = lin.stdout.splitlines()
        win_lines = win.stdout.replace("\r", "").splitlines()
        assert [x for x in lin_lines if not x.startswith("step")] == [x for x in win_lines if not x.startswith("step")]
        assert f"state size {lin_lines[-2].split()[2]} replay equal 1" == win_lines[-2]
        a, b = _bits_rows(lin.stdout), _bits_rows(win.stdout)
        assert len(a) == len(b) == steps + 1
        scale = (amplitude, amplitude * w, amplitude * w * w, pa_amp, 0.0)
        for k in a:
            for i in range(5):
                x, y = a[k][i], b[k][i]
                if kind == 1 and i != 3 or i == 4:
                    assert x == y, (kind, k, i)        # no sin or cos in it: the same bits
                else:
                    assert abs(x - y) <= 2.0 ** -51 * scale[i] + math.ulp(x), (kind, k, i, x, y)


# --- the call fuzzer ------------------------------------------------------------------
def test_the_fuzzer_finds_nothing(native):
    from harness.interop.fuzz import fuzz
    figures = fuzz({"plant": native, "controller": native, "reference": native}, seed=11, sequences=100,
                   batch=50, timeout=120.0)
    assert figures["sequences"] == 100 and figures["calls"] > 10000
    assert figures["crashes"] == [] and figures["hangs"] == [] and figures["contradictions"] == []
