"""The controller FMU alone at its sample rate: the time budget a real-time rig sees.

A rig calls the controller once per sample period: set the sensor readings and the
demand, read the valve commands, fmi2DoStep.  This replays the inputs a closed-loop run
recorded (the contact experiment), through the same raw FMI calls as the master, and
times every sample with the nanosecond clock.  A rig cares for the worst samples as much
as for the median, so the figures are the median, the 99th and 99.9th percentiles and
the maximum, and the margins: the sample period over the 99th and 99.9th percentiles.

Through fmpy (``controller_samples``) the figure includes Python's ctypes calls; a rig's
host calls the FMU from C, which ``controller_samples_c`` does (``controller_rig.c``,
compiled with the machine's C compiler): that is the honest figure for a real-time target,
for an FMU whose code needs no Python (the standalone C FMUs).
"""
from __future__ import annotations

import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np
from fmpy import platform as fmi2_platform, read_model_description, sharedLibraryExtension

import fmu_src.fmi2_native

from ..cosim.fmu_handle import FmuHandle


def controller_samples(controller_fmu, result, parameters: dict, period: float) -> tuple:
    """Replay ``result``'s recorded controller inputs through the controller FMU alone.

    Returns (seconds per sample: set inputs, get outputs, doStep; {Real output name: values
    read at each sample}), the outputs for checking that the replay computes what the
    closed loop did."""
    with FmuHandle("controller", controller_fmu) as hd:
        inputs = hd.names("input")
        missing = [n for n in inputs if n not in result.columns]
        if missing:
            raise KeyError(f"the recorded run lacks the controller inputs {', '.join(missing)}")
        hd.call("fmi2SetupExperiment", hd.fmu.setupExperiment, startTime=0.0)
        hd.call("fmi2EnterInitializationMode", hd.fmu.enterInitializationMode)
        hd.set(parameters)
        hd.call("fmi2ExitInitializationMode", hd.fmu.exitInitializationMode)
        (set_port,) = hd.ports(inputs, write=True)
        get_ports = hd.ports(hd.names("output"), write=False)
        reals = next(port for port in get_ports if port.kind == "Real")
        rows = np.column_stack([result.columns[n] for n in inputs]).tolist()
        spent = np.empty(len(rows))
        read = np.empty((len(rows), reals.n))
        clock = time.perf_counter_ns
        values = set_port.values
        for i, row in enumerate(rows):
            c0 = clock()
            values[:] = row
            set_port.transfer()
            for port in get_ports:
                port.transfer()
            hd.step(i * period, period)
            spent[i] = clock() - c0
            read[i] = reals.values
    return spent * 1e-9, {name: read[:, j] for j, name in enumerate(reals.names)}


RIG_SOURCE = Path(__file__).resolve().parent / "controller_rig.c"
HEADERS = Path(fmu_src.fmi2_native.__file__).resolve().parent
"""The FMI 2.0 headers (the project's copy, as the standalone FMUs are built with)."""


def build_rig(folder: Path) -> Path:
    """``controller_rig.c`` compiled into ``folder``; RuntimeError without a C compiler."""
    from fmu_src.c_compiler import find_compiler
    cc = find_compiler()
    if not cc:
        raise RuntimeError("no C compiler (cc or gcc) on PATH")
    out = Path(folder) / "controller_rig"
    cmd = [*cc, "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-Wall", "-Wextra", f"-I{HEADERS}",
           str(RIG_SOURCE), "-o", str(out), "-ldl"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{done.stderr}")
    return out


def controller_samples_c(controller_fmu, result, parameters: dict, period: float, folder=None) -> tuple:
    """``controller_samples`` from a C host (``controller_rig.c``: no Python, no ctypes),
    the figure for a real-time target's host: the same calls per sample (set the inputs, get
    the outputs, doStep), timed in C.  Returns (seconds per sample, {Real output: values})."""
    folder = Path(folder) if folder is not None else Path(tempfile.mkdtemp(prefix="controller_rig_"))
    unpacked = folder / "fmu"
    with zipfile.ZipFile(controller_fmu) as z:
        z.extractall(unpacked)
    md = read_model_description(str(unpacked))
    ident = md.coSimulation.modelIdentifier
    library = unpacked / "binaries" / fmi2_platform / f"{ident}{sharedLibraryExtension}"
    by_name = {v.name: v for v in md.modelVariables}
    inputs = [v.name for v in md.modelVariables if v.causality == "input"]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    reals = [v.name for v in outputs if v.type == "Real"]
    ints = [v.name for v in outputs if v.type in ("Integer", "Enumeration")]
    missing = [n for n in inputs if n not in result.columns]
    if missing:
        raise KeyError(f"the recorded run lacks the controller inputs {', '.join(missing)}")
    if any(by_name[n].type != "Real" for n in inputs):
        raise TypeError("the C rig sets Real inputs only")
    kinds = {"Real": 0, "Integer": 1, "Enumeration": 1, "Boolean": 2}
    names = list(parameters)
    rows = np.column_stack([result.columns[n] for n in inputs]).astype(np.float64)
    job = folder / "job.bin"
    with open(job, "wb") as f:
        f.write(np.array([len(names), len(inputs), len(reals), len(ints), len(rows)], dtype=np.int32).tobytes())
        f.write(np.array([by_name[n].valueReference for n in names + inputs + reals + ints], dtype=np.uint32).tobytes())
        f.write(np.array([kinds[by_name[n].type] for n in names], dtype=np.int32).tobytes())
        f.write(np.array([period] + [float(parameters[n]) for n in names], dtype=np.float64).tobytes())
        f.write(np.ascontiguousarray(rows).tobytes())
    out = folder / "samples.bin"
    rig = build_rig(folder)
    done = subprocess.run([str(rig), str(library), md.guid, (unpacked / "resources").as_uri(), str(job), str(out)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"the C rig failed ({done.returncode}): {done.stderr.strip()}")
    data = np.fromfile(out, dtype=np.float64)
    spent, read = data[:len(rows)], data[len(rows):].reshape(len(rows), len(reals))
    return spent, {name: read[:, j] for j, name in enumerate(reals)}


def budget(samples: np.ndarray, period: float) -> dict:
    """Median, tail and maximum of the per-sample times (us) and the real-time margins."""
    q50, q99, q999 = np.percentile(samples, [50.0, 99.0, 99.9])
    return {"median_us": float(q50) * 1e6, "p99_us": float(q99) * 1e6, "p999_us": float(q999) * 1e6,
            "max_us": float(samples.max()) * 1e6, "margin_p99": period / float(q99),
            "margin_p999": period / float(q999)}
