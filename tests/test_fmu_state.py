"""FMU state: get/set and serialize/deserialize cover all internal state."""
import numpy as np
import pytest

from harness.paper.wiring import CLOSED_LOOP
from harness.cosim.fmu_handle import FmuHandle
from harness.paper.scenarios import CONTACT

pytestmark = pytest.mark.fmu


class Loop:
    """Both FMUs stepped by hand, so the test can save and restore between steps."""

    def __init__(self, fmus, plant_params=None, instance=""):
        self.h = {"plant": FmuHandle("plant" + instance, fmus["plant"]),
                  "controller": FmuHandle("controller" + instance, fmus["controller"])}
        params = {"plant": {**CONTACT.plant_parameters(), "noise_on": True, **(plant_params or {})},
                  "controller": CONTACT.controller_parameters()}
        self.source = CONTACT.source()
        for name, h in self.h.items():
            h.call("setup", h.fmu.setupExperiment, startTime=0.0)
            h.call("enter", h.fmu.enterInitializationMode)
            h.set(params[name])
        self.exchange(0.0)
        for h in self.h.values():
            h.call("exit", h.fmu.exitInitializationMode)

    def exchange(self, t):
        src = self.source(t)
        ctrl, plant = self.h["controller"], self.h["plant"]
        ctrl.set({c.dst_var: src[c.src_var] for c in CLOSED_LOOP if c.src == "reference"})
        sensors = [c.src_var for c in CLOSED_LOOP if c.src == "plant"]
        ctrl.set(dict(zip(sensors, plant.get(sensors))))
        valves = [c.src_var for c in CLOSED_LOOP if c.src == "controller"]
        plant.set(dict(zip(valves, ctrl.get(valves))))

    def run(self, i0, i1, h=1e-3):
        rows = []
        for i in range(i0, i1):
            self.exchange(i * h)
            for fmu in self.h.values():
                fmu.call("doStep", fmu.fmu.doStep, i * h, h)
            rows.append(self.h["plant"].get(["x", "pa", "x_meas", "f_contact"])
                        + self.h["controller"].get(["u_valve_a", "v_est", "a_est", "s_a"]))
        return np.array(rows)

    def close(self):
        for h in self.h.values():
            h.close()


def test_restore_then_rerun_is_bit_identical(fmus):
    loop = Loop(fmus)
    try:
        loop.run(0, 1600)                      # t1 = 1.6 s, just before contact
        states = {n: h.fmu.getFMUstate() for n, h in loop.h.items()}
        first = loop.run(1600, 1900)           # through the impact, to t2 = 1.9 s
        for n, h in loop.h.items():
            h.fmu.setFMUstate(states[n])
        second = loop.run(1600, 1900)
        assert np.array_equal(first, second)
        assert first[:, 3].max() > 5.0         # the window really contains the contact
    finally:
        loop.close()


def test_serialized_state_continues_identically_in_a_fresh_instance(fmus):
    loop = Loop(fmus)
    fresh = Loop(fmus, instance="_fresh")
    try:
        loop.run(0, 1200)
        blobs = {n: h.fmu.serializeFMUstate(h.fmu.getFMUstate()) for n, h in loop.h.items()}
        first = loop.run(1200, 1500)
        for n, h in fresh.h.items():
            h.fmu.setFMUstate(h.fmu.deSerializeFMUstate(blobs[n]))
        second = fresh.run(1200, 1500)
        assert np.array_equal(first, second)
    finally:
        loop.close()
        fresh.close()


def test_two_closed_loops_in_one_process_do_not_interfere(fmus):
    alone = Loop(fmus)
    try:
        reference = alone.run(0, 800)
    finally:
        alone.close()
    a, b = Loop(fmus, instance="_a"), Loop(fmus, {"noise_seed": 7}, instance="_b")
    try:
        rows_a, rows_b = [], []
        for i in range(0, 800, 100):           # interleave the two loops
            rows_a.append(a.run(i, i + 100))
            rows_b.append(b.run(i, i + 100))
        assert np.array_equal(np.vstack(rows_a), reference)
        assert not np.array_equal(np.vstack(rows_b), reference)
    finally:
        a.close()
        b.close()
