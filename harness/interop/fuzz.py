"""Call-sequence fuzzer: random sequences of every FMI 2.0 co-simulation call on the FMUs'
binaries, as careful, sloppy and hostile hosts make them, checked against what the FMUs
promise.

    python -m harness.interop.fuzz --seed 1 --sequences 2000 [--fmu-dir DIR | --fmus python|c] [--batch 50]

Each batch of sequences runs in a child process, so a crash is a signal and a hang a
timeout.  The calls go through ctypes straight to the binary (as a C host makes them): wrong
value references and types, empty and long arrays, values out of range, NaN, bad times and
steps, NULL states, states of another instance and of another FMU, serialized states cut
short, calls out of sequence.  Every pointer passed is valid (a host that passes dangling
pointers cannot be defended against).  Checked (a breach is a *contradiction*):

- no call returns fmi2Fatal (or a status that is not one of FMI's), none logs a traceback
  (an unexpected exception: an expected refusal is one line naming its cause);
- a call refused with fmi2Error leaves the FMU in its error state: the calls that change
  it are refused until fmi2Reset or fmi2SetFMUstate restores it;
- a value refused at fmi2SetXXX is not stored;
- fmi2SetFMUstate of a state saved (or serialized and read back) gives exactly the values
  read when it was saved;
- a careful call (right phase, right references, in-range values, the FMU's time) is not
  refused;
- the same sequence run again on fresh instances gives the same statuses and values.

Prints sequences, calls, crashes, hangs and contradictions (each with its seed, sequence
and call, to replay).  ``--no-foreign-states`` leaves out the states of other instances.
"""
from __future__ import annotations

import argparse
import ctypes as C
import json
import math
import random
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

OK, WARNING, DISCARD, ERROR, FATAL = 0, 1, 2, 3, 4
CHANGING = ("SetupExperiment", "EnterInitializationMode", "ExitInitializationMode", "Terminate",
            "DoStep", "SetReal", "SetInteger", "SetBoolean")
"""Calls the error state refuses."""
ROLES = ("plant", "controller", "reference")

_LOGGER = C.CFUNCTYPE(None, C.c_void_p, C.c_char_p, C.c_int, C.c_char_p, C.c_char_p)
_ALLOC = C.CFUNCTYPE(C.c_void_p, C.c_size_t, C.c_size_t)
_FREE = C.CFUNCTYPE(None, C.c_void_p)


class _Callbacks(C.Structure):
    _fields_ = [("logger", _LOGGER), ("allocateMemory", _ALLOC), ("freeMemory", _FREE),
                ("stepFinished", C.c_void_p), ("componentEnvironment", C.c_void_p)]


_libc = C.CDLL(None)
_libc.calloc.restype, _libc.calloc.argtypes = C.c_void_p, [C.c_size_t, C.c_size_t]
_libc.free.argtypes = [C.c_void_p]
_LOG: list = []


def _log(env, name, status, category, message):
    message = message or b""
    _LOG.append((status, message[:300], b"Traceback" in message))


CALLBACKS = _Callbacks(_LOGGER(_log), _ALLOC(lambda n, s: _libc.calloc(n, s)), _FREE(_libc.free), None, None)
P, VR, D, I = C.c_void_p, C.POINTER(C.c_uint), C.POINTER(C.c_double), C.POINTER(C.c_int)  # noqa: E741 - C types, I: int *
SIGNATURES = {
    "Instantiate": (P, [C.c_char_p, C.c_int, C.c_char_p, C.c_char_p, C.c_void_p, C.c_int, C.c_int]),
    "FreeInstance": (None, [P]), "SetDebugLogging": (C.c_int, [P, C.c_int, C.c_size_t, C.c_void_p]),
    "GetTypesPlatform": (C.c_char_p, []), "GetVersion": (C.c_char_p, []),
    "SetupExperiment": (C.c_int, [P, C.c_int, C.c_double, C.c_double, C.c_int, C.c_double]),
    "EnterInitializationMode": (C.c_int, [P]), "ExitInitializationMode": (C.c_int, [P]),
    "Terminate": (C.c_int, [P]), "Reset": (C.c_int, [P]),
    "GetReal": (C.c_int, [P, VR, C.c_size_t, D]), "SetReal": (C.c_int, [P, VR, C.c_size_t, D]),
    "GetInteger": (C.c_int, [P, VR, C.c_size_t, I]), "SetInteger": (C.c_int, [P, VR, C.c_size_t, I]),
    "GetBoolean": (C.c_int, [P, VR, C.c_size_t, I]), "SetBoolean": (C.c_int, [P, VR, C.c_size_t, I]),
    "GetString": (C.c_int, [P, VR, C.c_size_t, C.POINTER(C.c_char_p)]),
    "SetString": (C.c_int, [P, VR, C.c_size_t, C.POINTER(C.c_char_p)]),
    "GetFMUstate": (C.c_int, [P, C.POINTER(P)]), "SetFMUstate": (C.c_int, [P, P]),
    "FreeFMUstate": (C.c_int, [P, C.POINTER(P)]),
    "SerializedFMUstateSize": (C.c_int, [P, P, C.POINTER(C.c_size_t)]),
    "SerializeFMUstate": (C.c_int, [P, P, C.c_char_p, C.c_size_t]),
    "DeSerializeFMUstate": (C.c_int, [P, C.c_char_p, C.c_size_t, C.POINTER(P)]),
    "GetDirectionalDerivative": (C.c_int, [P, VR, C.c_size_t, VR, C.c_size_t, D, D]),
    "SetRealInputDerivatives": (C.c_int, [P, VR, C.c_size_t, I, D]),
    "GetRealOutputDerivatives": (C.c_int, [P, VR, C.c_size_t, I, D]),
    "DoStep": (C.c_int, [P, C.c_double, C.c_double, C.c_int]), "CancelStep": (C.c_int, [P]),
    "GetStatus": (C.c_int, [P, C.c_int, I]), "GetRealStatus": (C.c_int, [P, C.c_int, D]),
    "GetIntegerStatus": (C.c_int, [P, C.c_int, I]), "GetBooleanStatus": (C.c_int, [P, C.c_int, I]),
    "GetStringStatus": (C.c_int, [P, C.c_int, C.POINTER(C.c_char_p)]),
}


class Fmu:
    """One unpacked FMU: its binary's functions and its variables."""

    def __init__(self, role: str, folder: Path):
        from fmpy import read_model_description
        self.role, self.folder = role, folder
        md = read_model_description(str(folder))
        self.guid = md.guid.encode()
        self.uri = folder.joinpath("resources").as_uri().encode()
        lib = C.CDLL(str(folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"))
        self.f = {}
        for name, (res, args) in SIGNATURES.items():
            fn = getattr(lib, "fmi2" + name)
            fn.restype, fn.argtypes = res, args
            self.f[name] = fn
        self.vars = md.modelVariables
        self.reals = [v for v in self.vars if v.type == "Real"]
        self.settable = [v for v in self.vars if v.causality in ("parameter", "input")]
        self.n = len(self.vars)


def unpack(fmus: dict, into: Path) -> dict:
    out = {}
    for role, path in fmus.items():
        folder = into / role
        with zipfile.ZipFile(path) as z:
            z.extractall(folder)
        out[role] = str(folder)
    return out


class Instance:
    """An instance and what the fuzzer knows it should be (phase, error state, time, values)."""

    def __init__(self, fmu: Fmu, c, name: str):
        self.fmu, self.c, self.name = fmu, c, name
        self.phase, self.error, self.time = "instantiated", False, 0.0
        self.states = []          # [(state pointer, snapshot of all Real values or None)]
        self.discarded = None     # (time, step) of the last discarded doStep


def _arr(ctype, values):
    return (ctype * max(1, len(values)))(*values)


def _bits(x: float):
    return "nan" if x != x else x.hex()


class Sequence:
    """One random call sequence over the three FMUs; ``trace`` records what came back."""

    def __init__(self, fmus: dict, seed: str, length: int, foreign: bool):
        self.fmus, self.rng, self.length, self.foreign = fmus, random.Random(seed), length, foreign
        self.trace, self.contradictions, self.calls = [], [], 0
        self._seen = len(_LOG)       # log entries already judged
        self.instances: list = []

    def fail(self, what: str) -> None:
        self.contradictions.append(f"call {self.calls}: {what}")

    def status(self, call: str, inst: Instance, st: int, careful: bool = False) -> int:
        self.calls += 1
        self.trace.append((call, st))
        if any(traceback for _, _, traceback in _LOG[self._seen:]):
            self.fail(f"fmi2{call} on {inst.fmu.role} logged a traceback (an unexpected exception)")
        self._seen = len(_LOG)
        if st not in (OK, WARNING, DISCARD, ERROR):
            self.fail(f"fmi2{call} on {inst.fmu.role} returned status {st} (fmi2Fatal or not a status)")
        if inst.error and call in CHANGING and st != ERROR:
            self.fail(f"fmi2{call} on {inst.fmu.role} in its error state (since fmi2{inst.error}) "
                      f"returned {st}, not fmi2Error")
        if careful and not inst.error and st >= ERROR:
            msg = _LOG[-1][1] if _LOG else b""
            self.fail(f"careful fmi2{call} on {inst.fmu.role} ({inst.phase}) refused: {msg!r}")
        if st == ERROR and not inst.error:
            inst.error = call
        return st

    def all_reals(self, inst: Instance):
        vrs = [v.valueReference for v in inst.fmu.reals]
        out = _arr(C.c_double, [0.0] * len(vrs))
        st = self.status("GetReal", inst, inst.fmu.f["GetReal"](inst.c, _arr(C.c_uint, vrs), len(vrs), out))
        return [_bits(x) for x in out[:len(vrs)]] if st <= WARNING else None

    # --- the calls -------------------------------------------------------------------
    def run(self) -> None:
        r = self.rng
        for _ in range(self.length):
            if not self.instances or (len(self.instances) < 3 and r.random() < 0.04):
                self.instantiate()
                continue
            inst = r.choice(self.instances)
            action = r.choices(
                ["careful", "set", "get", "step", "state", "serialize", "reset", "free", "odd"],
                [40, 12, 10, 8, 10, 5, 2, 2, 6])[0]
            getattr(self, "do_" + action)(inst)
        for inst in list(self.instances):
            self.free(inst)

    def instantiate(self) -> None:
        fmu = self.fmus[self.rng.choice(ROLES)]
        name = f"{fmu.role}{len(self.instances)}"
        c = fmu.f["Instantiate"](name.encode(), 1, fmu.guid, fmu.uri, C.addressof(CALLBACKS), 0, 1)
        self.calls += 1
        self.trace.append(("Instantiate", c is not None))
        if c is None:
            self.fail(f"fmi2Instantiate of {fmu.role} returned NULL")
            return
        self.instances.append(Instance(fmu, c, name))

    def free(self, inst: Instance) -> None:
        for state, _ in inst.states:
            self.status("FreeFMUstate", inst, inst.fmu.f["FreeFMUstate"](inst.c, C.byref(P(state))))
        inst.fmu.f["FreeInstance"](inst.c)
        self.calls += 1
        self.instances.remove(inst)

    def do_free(self, inst: Instance) -> None:
        if len(self.instances) > 1:
            self.free(inst)

    def do_careful(self, inst: Instance) -> None:
        """The next call of a careful host in the instance's phase."""
        f, r = inst.fmu.f, self.rng
        if inst.error:
            self.status("Reset", inst, f["Reset"](inst.c))
            inst.phase, inst.error, inst.time = "instantiated", False, 0.0
        elif inst.phase == "instantiated":
            self.status("SetupExperiment", inst, f["SetupExperiment"](inst.c, 0, 0.0, 0.0, 0, 0.0), True)
            self.status("EnterInitializationMode", inst, f["EnterInitializationMode"](inst.c), True)
            inst.phase = "initialization"
        elif inst.phase == "initialization":
            if self.status("ExitInitializationMode", inst, f["ExitInitializationMode"](inst.c)) <= WARNING:
                inst.phase = "stepping"
        elif inst.phase == "stepping":
            if r.random() < 0.02:
                if self.status("Terminate", inst, f["Terminate"](inst.c), True) <= WARNING:
                    inst.phase = "terminated"
                return
            h = r.choice((1e-3, 1e-3, 5e-4, 2.5e-3))
            if inst.discarded is not None and inst.discarded[0] == inst.time:
                h = inst.discarded[1] / 4            # a careful host does not repeat a discarded step
            st = self.status("DoStep", inst, f["DoStep"](inst.c, inst.time, h, 1), True)
            inst.discarded = (inst.time, h) if st == DISCARD else None
            if st <= WARNING:
                inst.time += h
        else:
            self.status("Reset", inst, f["Reset"](inst.c), True)
            inst.phase, inst.time = "instantiated", 0.0

    def _value_for(self, var, hostile: bool):
        r = self.rng
        if hostile:
            return r.choice((math.nan, math.inf, -math.inf, 1e300, -1e300, 0.0, -1.0, 2.0 ** 31 - 1))
        lo = float(var.min) if var.min is not None else -1e3
        hi = float(var.max) if var.max is not None else 1e3
        if var.type == "Boolean":
            return r.random() < 0.5
        if var.type == "Integer":
            return r.randint(int(lo), int(hi))
        return r.choice((lo, hi, float(var.start) if var.start else lo, r.uniform(lo, hi)))

    def do_set(self, inst: Instance) -> None:
        r, fmu = self.rng, inst.fmu
        var = r.choice(fmu.settable)
        hostile = r.random() < 0.3
        allowed = var.causality == "input" or (inst.phase in ("instantiated", "initialization")
                                                or var.variability == "tunable")
        value = self._value_for(var, hostile)
        kind = var.type if var.type != "Enumeration" else "Integer"
        if kind == "Real":
            arr, fn = _arr(C.c_double, [float(value)]), "SetReal"
        else:
            if isinstance(value, float) and not math.isfinite(value):
                value = -1
            arr, fn = _arr(C.c_int, [int(max(-2 ** 31, min(2 ** 31 - 1, value)))]), "Set" + kind
        before = self._read_one(inst, var)
        st = self.status(fn, inst, fmu.f[fn](inst.c, _arr(C.c_uint, [var.valueReference]), 1, arr),
                         careful=allowed and not hostile and inst.phase != "terminated"
                         and not (var.causality == "input" and inst.phase == "stepping" and False))
        if st == ERROR and before is not None:
            after = self._read_one(inst, var)
            if after != before:
                self.fail(f"refused {var.name} = {value!r} was stored ({before} -> {after})")

    def _read_one(self, inst: Instance, var):
        kind = "Integer" if var.type == "Enumeration" else var.type
        out = _arr(C.c_double if kind == "Real" else C.c_int, [0])
        st = self.status("Get" + kind, inst,
                         inst.fmu.f["Get" + kind](inst.c, _arr(C.c_uint, [var.valueReference]), 1, out))
        return (_bits(out[0]) if kind == "Real" else out[0]) if st <= WARNING else None

    def do_get(self, inst: Instance) -> None:
        r, fmu = self.rng, inst.fmu
        kind = r.choice(("Real", "Real", "Integer", "Boolean", "String"))
        n = r.choice((0, 1, 3, 40))
        vrs = [r.randrange(fmu.n + 3) if r.random() < 0.2 else r.choice(fmu.vars).valueReference
               for _ in range(n)]
        fn = "Get" + kind
        out = (_arr(C.c_char_p, [None] * n) if kind == "String"
               else _arr(C.c_double if kind == "Real" else C.c_int, [0] * n))
        good = all(vr < fmu.n and (fmu.vars[vr].type == kind
                                   or (kind == "Integer" and fmu.vars[vr].type == "Enumeration"))
                   for vr in vrs) and kind != "String"
        st = self.status(fn, inst, fmu.f[fn](inst.c, _arr(C.c_uint, vrs), n, out),
                         careful=good and inst.phase == "stepping")   # before: the parameters may not fit
        if st <= WARNING and kind != "String":
            self.trace.append(tuple(_bits(x) if kind == "Real" else x for x in out[:n]))

    def do_step(self, inst: Instance) -> None:
        r = self.rng
        t = r.choice((inst.time, inst.time, inst.time + 1.0, -1.0, math.nan, 100.0))
        h = r.choice((1e-3, 0.0, -1e-3, math.inf, math.nan, 1e30, 1e12, 1e-12, 10.0))
        st = self.status("DoStep", inst, inst.fmu.f["DoStep"](inst.c, t, h, r.randint(0, 1)))
        if st <= WARNING:
            inst.time = t + h

    def _other_state(self, inst: Instance):
        """(state, what was saved with it) of another instance (of this FMU or another), or None."""
        others = [(s, saved, o.fmu is inst.fmu) for o in self.instances if o is not inst for s, saved in o.states]
        return self.rng.choice(others) if others else None

    def do_state(self, inst: Instance) -> None:
        r, f = self.rng, inst.fmu.f
        choice = r.random()
        if choice < 0.4 or not inst.states:
            state = P()
            snap = self.all_reals(inst)
            if self.status("GetFMUstate", inst, f["GetFMUstate"](inst.c, C.byref(state))) <= WARNING:
                inst.states.append((state.value, (snap, inst.phase, inst.error, inst.time)))
        elif choice < 0.8:
            state, (snap, phase, error, time) = r.choice(inst.states)
            if self.status("SetFMUstate", inst, f["SetFMUstate"](inst.c, state)) <= WARNING:
                inst.phase, inst.error, inst.time = phase, error, time
                now = self.all_reals(inst)
                if snap is not None and now != snap:
                    self.fail(f"fmi2SetFMUstate on {inst.fmu.role} did not restore the values read when saved")
        elif choice < 0.9:
            self.status("SetFMUstate", inst, f["SetFMUstate"](inst.c, None))
        elif self.foreign:
            picked = self._other_state(inst)
            if picked is not None:
                other, (snap, phase, error, time), same_fmu = picked
                if r.random() < 0.5:
                    st = f["SetFMUstate"](inst.c, other)
                    self.status("SetFMUstate", inst, st)
                    if st <= WARNING:      # taken: states portable between instances of one FMU
                        if not same_fmu:
                            self.fail(f"fmi2SetFMUstate on {inst.fmu.role} took a state of another FMU")
                        inst.phase, inst.error, inst.time = phase, error, time
                        if snap is not None and self.all_reals(inst) != snap:
                            self.fail(f"fmi2SetFMUstate on {inst.fmu.role} of another instance's state "
                                      "did not give the values read when it was saved")
                else:
                    holder = P(other)
                    self.status("FreeFMUstate", inst, f["FreeFMUstate"](inst.c, C.byref(holder)))
                    if holder.value is None:          # freed: forget it everywhere
                        for o in self.instances:
                            o.states = [(s, x) for s, x in o.states if s != other]
        else:
            state, _ = inst.states.pop(r.randrange(len(inst.states)))
            self.status("FreeFMUstate", inst, f["FreeFMUstate"](inst.c, C.byref(P(state))))

    def do_serialize(self, inst: Instance) -> None:
        r, f = self.rng, inst.fmu.f
        if not inst.states:
            return
        state, saved = r.choice(inst.states)
        size = C.c_size_t(0)
        st = self.status("SerializedFMUstateSize", inst, f["SerializedFMUstateSize"](inst.c, state, C.byref(size)))
        if st > WARNING:
            return
        n = size.value
        short = r.random() < 0.2
        buf = C.create_string_buffer(max(1, n // 2 if short else n))
        st = self.status("SerializeFMUstate", inst,
                         f["SerializeFMUstate"](inst.c, state, buf, len(buf) if short else n))
        if st > WARNING:
            return
        data = buf.raw[:n]
        if r.random() < 0.3:                         # cut short or garbled
            data = data[:r.randrange(max(1, n))] if r.random() < 0.5 else bytes(reversed(data))
        back = P()
        st = self.status("DeSerializeFMUstate", inst, f["DeSerializeFMUstate"](inst.c, data, len(data), C.byref(back)))
        if st <= WARNING:
            inst.states.append((back.value, saved))

    def do_reset(self, inst: Instance) -> None:
        self.status("Reset", inst, inst.fmu.f["Reset"](inst.c), careful=True)
        inst.phase, inst.error, inst.time = "instantiated", False, 0.0

    def do_odd(self, inst: Instance) -> None:
        """The calls these FMUs do not support, status queries, and calls out of sequence."""
        r, f, c = self.rng, inst.fmu.f, inst.c
        call = r.choice(("GetDirectionalDerivative", "SetRealInputDerivatives", "GetRealOutputDerivatives",
                         "CancelStep", "GetStatus", "GetRealStatus", "GetIntegerStatus", "GetBooleanStatus",
                         "GetStringStatus", "SetString", "SetDebugLogging", "EnterInitializationMode",
                         "ExitInitializationMode", "Terminate", "SetupExperiment", "Version"))
        vr, d, i = _arr(C.c_uint, [0]), _arr(C.c_double, [0.0]), _arr(C.c_int, [1])
        if call == "GetDirectionalDerivative":
            st = f[call](c, vr, 1, vr, 1, d, d)
        elif call in ("SetRealInputDerivatives", "GetRealOutputDerivatives"):
            st = f[call](c, vr, 1, i, d)
        elif call == "CancelStep":
            st = f[call](c)
        elif call in ("GetStatus", "GetIntegerStatus", "GetBooleanStatus"):
            st = f[call](c, r.randint(0, 3), i)
        elif call == "GetRealStatus":
            st = f[call](c, r.randint(0, 3), d)
        elif call == "GetStringStatus":
            st = f[call](c, r.randint(0, 3), _arr(C.c_char_p, [None]))
        elif call == "SetString":
            st = f[call](c, vr, 1, _arr(C.c_char_p, [b"x"]))
        elif call == "SetDebugLogging":
            st = f[call](c, r.randint(0, 1), 0, None)
        elif call == "SetupExperiment":
            st = f[call](c, 1, r.choice((1e-6, math.nan)), r.choice((0.0, math.nan, math.inf)), 1, 1.0)
        elif call == "Version":
            self.calls += 2
            if f["GetVersion"]() != b"2.0" or f["GetTypesPlatform"]() != b"default":
                self.fail("fmi2GetVersion/fmi2GetTypesPlatform are not 2.0/default")
            return
        else:
            st = f[call](c)
        self.status(call, inst, st)
        if call in ("EnterInitializationMode", "ExitInitializationMode", "Terminate") and st <= WARNING:
            inst.phase = {"EnterInitializationMode": "initialization", "ExitInitializationMode": "stepping",
                          "Terminate": "terminated"}[call]


def run_batch(folders: dict, seed: int, first: int, count: int, length: int, foreign: bool) -> dict:
    """Sequences ``first`` .. ``first + count - 1`` of ``seed``, each run twice (reruns identical)."""
    fmus = {role: Fmu(role, Path(folder)) for role, folder in folders.items()}
    calls, contradictions = 0, []
    for k in range(first, first + count):
        print(f"sequence {k}", flush=True)
        traces = []
        for run in range(2):
            seq = Sequence(fmus, f"{seed}:{k}", length, foreign)
            seq.run()
            calls += seq.calls
            if run == 0:                     # the rerun repeats them
                contradictions += [f"seed {seed} sequence {k} {c}" for c in seq.contradictions]
            traces.append(seq.trace)
        if traces[0] != traces[1]:
            at = next(i for i, (a, b) in enumerate(zip(traces[0], traces[1])) if a != b) \
                if any(a != b for a, b in zip(traces[0], traces[1])) else min(map(len, traces))
            contradictions.append(f"seed {seed} sequence {k}: rerun differs at trace entry {at}")
        _LOG.clear()
    return {"calls": calls, "contradictions": contradictions}


def fuzz(fmus: dict, seed: int, sequences: int, batch: int = 50, length: int = 120,
         timeout: float = 120.0, foreign: bool = True, echo=None, prepare=None) -> dict:
    """Run ``sequences`` sequences in child processes of ``batch`` each; returns the figures.
    ``prepare(folders)`` may change the unpacked FMUs first (the tests plant defects)."""
    figures = {"sequences": 0, "calls": 0, "crashes": [], "hangs": [], "contradictions": []}
    with tempfile.TemporaryDirectory(prefix="fmi_fuzz_") as tmp:
        folders = unpack(fmus, Path(tmp))
        if prepare is not None:
            prepare(folders)
        for first in range(0, sequences, batch):
            count = min(batch, sequences - first)
            cmd = [sys.executable, "-m", "harness.interop.fuzz", "--child", json.dumps(folders), str(seed),
                   str(first), str(count), str(length), "1" if foreign else "0"]
            try:
                done = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout,
                                      cwd=str(Path(__file__).resolve().parents[2]))
            except subprocess.TimeoutExpired as e:
                last = (e.stdout or b"").decode(errors="replace").strip().splitlines()[-1:] or ["?"]
                figures["hangs"].append(f"seed {seed} {last[0]}: no answer within {timeout:g} s")
                figures["sequences"] += count
                continue
            lines = done.stdout.strip().splitlines()
            figures["sequences"] += count
            if done.returncode != 0 or not lines or not lines[-1].startswith("{"):
                last = [ln for ln in lines if ln.startswith("sequence")][-1:] or ["?"]
                figures["crashes"].append(f"seed {seed} {last[0]}: exit status {done.returncode} "
                                          f"{done.stderr.strip().splitlines()[-1:] or ''}")
                continue
            out = json.loads(lines[-1])
            figures["calls"] += out["calls"]
            figures["contradictions"] += out["contradictions"]
            if echo:
                echo(f"{figures['sequences']} sequences, {figures['calls']} calls, "
                     f"{len(figures['crashes'])} crashes, {len(figures['hangs'])} hangs, "
                     f"{len(figures['contradictions'])} contradictions")
    return figures


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--child":
        folders, seed, first, count, length, foreign = json.loads(argv[1]), *map(int, argv[2:7])
        print(json.dumps(run_batch(folders, seed, first, count, length, bool(foreign))), flush=True)
        return 0
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--sequences", type=int, default=200)
    parser.add_argument("--batch", type=int, default=50, help="sequences per child process")
    parser.add_argument("--length", type=int, default=120, help="calls per sequence (about)")
    parser.add_argument("--timeout", type=float, default=300.0, help="seconds a batch may take")
    parser.add_argument("--fmu-dir", help="folder of built FMUs (default: build them)")
    parser.add_argument("--fmus", choices=("python", "c"), default="python",
                        help="which of the project's FMUs to build and fuzz where no --fmu-dir is given: the "
                             "Python FMUs (default) or the standalone C FMUs")
    parser.add_argument("--no-foreign-states", action="store_true",
                        help="leave out states of other instances and of other FMUs")
    args = parser.parse_args(argv)
    if args.fmu_dir:
        names = {"plant": "PneumaticPlant", "controller": "ImpedanceController", "reference": "ReferenceTrajectory"}
        fmus = {role: Path(args.fmu_dir) / f"{n}.fmu" for role, n in names.items()}
        context = None
    else:
        import build_fmu
        context = tempfile.TemporaryDirectory(prefix="fmi_fuzz_fmus_")
        fmus = build_fmu.build(context.name) if args.fmus == "python" else \
            build_fmu.current_standalone_fmus(Path(context.name) / "c", win64=False)[0]
    try:
        figures = fuzz(fmus, args.seed, args.sequences, args.batch, args.length, args.timeout,
                       not args.no_foreign_states, echo=lambda s: print(s, flush=True))
    finally:
        if context is not None:
            context.cleanup()
    print(f"sequences {figures['sequences']}, calls {figures['calls']}, crashes {len(figures['crashes'])}, "
          f"hangs {len(figures['hangs'])}, contradictions {len(figures['contradictions'])}")
    for kind in ("crashes", "hangs", "contradictions"):
        for line in figures[kind][:20]:
            print(f"{kind[:-1] if kind != 'crashes' else 'crash'}: {line}")
    return 0 if not (figures["crashes"] or figures["hangs"] or figures["contradictions"]) else 1


if __name__ == "__main__":
    sys.exit(main())
