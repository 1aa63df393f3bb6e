"""Per-sample cost of the controller's law in C against the Python law: prints figures,
asserts nothing but that both give the same outputs.

    python -m harness.bench.controller_native [--seconds 4] [--reps 3]

The inputs of the contact experiment (Figs. 6-8, the Python plant and controller in closed
loop at 1 ms, one sample per communication step) are recorded once and replayed into
the controllers, in turns within one run (the machine is shared and noisy: read the
ratios): the Python ``ImpedanceController``, the C law through ``CompiledModel`` (the
ctypes driver: inputs written by name, messages drained), the bare C call (``nm_advance``
on inputs already in place), and the law alone (``nm_advance`` over 100 samples a call,
the time per sample: without the ctypes call's own cost).  Each ``advance`` call is timed with
``time.perf_counter_ns``; the median and the 99.9th percentile are printed, with the
ratios Python / C.
"""
from __future__ import annotations

import argparse
import ctypes
import statistics
import time

from fmu_src.fmi2_native.compiled_model import CompiledModel
from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator

from ..paper.scenarios import CONTACT

H = 1e-3


def record_inputs(seconds: float) -> list:
    """The controller's inputs at each step of the contact experiment's closed loop."""
    scenario = CONTACT
    ctrl = ImpedanceController(scenario.controller_parameters())
    plant = PlantSimulator({**scenario.plant_parameters(), "noise_on": True}, library=None)
    source = scenario.source()
    inputs = CONTROLLER_VARIABLES.defaults("input")
    out = []
    for i in range(int(round(seconds / H))):
        o = plant.outputs
        inputs.update(source(i * H), x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"],
                      f_loadcell=o["f_loadcell"])
        out.append(dict(inputs))
        ctrl.advance(H, out[-1])
        plant.step(H, ctrl.outputs["u_valve_a"], ctrl.outputs["u_valve_b"])
    return out


def time_python(recorded: list) -> tuple:
    ctrl = ImpedanceController(CONTACT.controller_parameters())
    clock, times, outputs = time.perf_counter_ns, [], []
    for u in recorded:
        t0 = clock()
        ctrl.advance(H, u)
        times.append(clock() - t0)
        outputs.append(dict(ctrl.outputs))
        del ctrl.messages[:]
    return times, outputs


def time_compiled(recorded: list) -> tuple:
    ctrl = CompiledModel("controller", CONTACT.controller_parameters())
    clock, times, outputs = time.perf_counter_ns, [], []
    for u in recorded:
        t0 = clock()
        ctrl.advance(H, u)
        times.append(clock() - t0)
        outputs.append(ctrl.outputs)
        del ctrl.messages[:]
    return times, outputs


def time_bare_call(recorded: list) -> list:
    """``nm_advance`` alone: the inputs written into the values beforehand, untimed."""
    ctrl = CompiledModel("controller", CONTACT.controller_parameters())
    lib, state, ctx, values = ctrl._lib, ctrl._state, ctypes.byref(ctrl._ctx), ctrl._values
    vrs = [(ctrl._vr[n], n) for n in CONTROLLER_VARIABLES.names("input")]
    advance, clock, times = lib.nm_advance, time.perf_counter_ns, []
    for u in recorded:
        for vr, name in vrs:
            values[vr] = u[name]
        t0 = clock()
        advance(state, ctx, H, 0.0)
        times.append(clock() - t0)
        ctrl._queue.count = 0
    return times


def time_bare_samples(recorded: list, per_call: int = 100) -> list:
    """The law alone: ``nm_advance`` over ``per_call`` samples at once (inputs held), the
    time per sample; the inputs stepped through the recording.  The monitor is off: inputs
    held that long would trip it (tracking lost), and the safe state computes nothing."""
    ctrl = CompiledModel("controller", {**CONTACT.controller_parameters(), "monitor_on": False})
    lib, state, ctx, values = ctrl._lib, ctrl._state, ctypes.byref(ctrl._ctx), ctrl._values
    vrs = [(ctrl._vr[n], n) for n in CONTROLLER_VARIABLES.names("input")]
    advance, clock, times = lib.nm_advance, time.perf_counter_ns, []
    for u in recorded[::10]:
        if ctrl.outputs["fault"]:
            raise SystemExit("the monitor tripped")
        for vr, name in vrs:
            values[vr] = u[name]
        t0 = clock()
        advance(state, ctx, per_call * H, 0.0)
        times.append((clock() - t0) / per_call)
        ctrl._queue.count = 0
    return times


def percentile(times: list, q: float) -> float:
    s = sorted(times)
    return s[min(len(s) - 1, int(q * len(s)))]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=4.0, help="length of the recorded run (s)")
    parser.add_argument("--reps", type=int, default=3, help="turns of the three controllers")
    args = parser.parse_args(argv)
    recorded = record_inputs(args.seconds)
    runs = {"python": [], "compiled": [], "bare": [], "samples": []}
    for _ in range(args.reps):
        t_py, o_py = time_python(recorded)
        t_c, o_c = time_compiled(recorded)
        if o_py != o_c:
            raise SystemExit("the C law's outputs differ from the Python law's")
        runs["python"] += t_py
        runs["compiled"] += t_c
        runs["bare"] += time_bare_call(recorded)
        runs["samples"] += time_bare_samples(recorded)
    stats = {k: (statistics.median(v), percentile(v, 0.999)) for k, v in runs.items()}
    print(f"controller advance, one 1 ms sample each: {len(recorded)} samples x {args.reps} turns "
          "(contact experiment's inputs, bit-identical outputs)")
    print(f"{'':28s}{'median':>12s}{'99.9 %':>12s}")
    names = {"python": "Python law", "compiled": "C law via CompiledModel", "bare": "C law, bare nm_advance",
             "samples": "C law, 100 samples a call"}
    for k, (med, p999) in stats.items():
        print(f"{names[k]:28s}{med / 1e3:10.2f} us{p999 / 1e3:10.2f} us")
    py_med, py_p = stats["python"]
    for k in ("compiled", "bare", "samples"):
        med, p999 = stats[k]
        print(f"Python / {names[k]:18s}  median x{py_med / med:.1f}, 99.9 % x{py_p / p999:.1f}")


if __name__ == "__main__":
    main()
