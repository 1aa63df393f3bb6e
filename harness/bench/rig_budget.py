"""The controller FMU alone at its sample rate: the time budget a real-time rig sees.

A rig calls the controller once per sample period: set the sensor readings and the
demand, read the valve commands, fmi2DoStep.  This replays the inputs a closed-loop run
recorded (the contact experiment), through the same raw FMI calls as the master, and
times every sample with the nanosecond clock.  A rig cares for the worst samples as much
as for the median, so the figures are the median, the 99th and 99.9th percentiles and
the maximum, and the margins: the sample period over the 99th and 99.9th percentiles.
"""
from __future__ import annotations

import time

import numpy as np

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


def budget(samples: np.ndarray, period: float) -> dict:
    """Median, tail and maximum of the per-sample times (us) and the real-time margins."""
    q50, q99, q999 = np.percentile(samples, [50.0, 99.0, 99.9])
    return {"median_us": float(q50) * 1e6, "p99_us": float(q99) * 1e6, "p999_us": float(q999) * 1e6,
            "max_us": float(samples.max()) * 1e6, "margin_p99": period / float(q99),
            "margin_p999": period / float(q999)}
