"""The Fig. 7 contact experiment in masters that are not ours, compared with our fmpy master
and with each other, the controller's ``computational_delay`` set to true explicitly.

What must be true:
  * Jacobi-type masters (every FMU stepped over [t, t+h) with the inputs of t: our master
    in "jacobi" coupling, our master in "gauss-seidel" with the FMUs listed in either order,
    which with the delay has no feedthrough left to order, the toolbox's parallel container,
    libcosim, Ecos) give one trajectory, bit for bit, wherever they pass the FMUs the same
    times and steps.
  * libcosim counts time in integer nanoseconds and passes t[k+1] - t[k], which differs
    from 1 ms in the last bit at some steps: it equals our Jacobi loop fed with that clock,
    bit for bit, and not our master (the plant's trajectory depends on the last bit of h).
  * A true sequential master (the container's sequential mode) steps one FMU and gives its
    outputs at the END of the step to the next one before that is stepped: for a sampled
    controller this removes the one-sample delay, in either order, so both orders follow our
    Gauss-Seidel master with the delay off (one sample fewer at the start, whose pressure
    readings differ by the leakage of one millisecond) and differ from the Jacobi masters by
    what one sample of delay does to the loop: within SEQUENTIAL_BOUND.
  * A host that reads the controller's outputs right after fmi2DoStep (fmusim, OMSimulator's
    first row) must read what the plant then gets.
"""
import os

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

from harness.cosim.master import Setup, run
from harness.paper.wiring import CLOSED_LOOP
from harness.interop import hosts
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES

pytestmark = pytest.mark.fmu

STEP, STOP = 1e-3, 2.5            # the wall is reached at 1.7 s, the contact peak follows
RECORD = {"plant": ["x", "pa", "f_contact"]}


def _package(name: str):
    """Import a foreign host's package; skip only where it is not installed, never in CI."""
    try:
        return pytest.importorskip(name, reason=f"{name} is not installed here "
                                                f"(pip install .[test] installs it)")
    except pytest.skip.Exception:
        if os.environ.get("CI"):
            raise RuntimeError(f"{name} must be installed in CI (the test extra has it)")
        raise


@pytest.fixture(scope="module")
def loop(fmus):
    """Plant, controller and reference-trajectory FMUs, with the Fig. 7 parameters."""
    return {"plant": fmus["plant"], "controller": fmus["controller"], "reference": fmus["reference"]}


def _setup(loop, order=("plant", "controller", "reference"), coupling="jacobi", delay=True):
    return Setup(fmus={k: loop[k] for k in order}, connections=CLOSED_LOOP,
                 parameters=hosts.fig7_parameters(delay), step=STEP, stop_time=STOP,
                 coupling=coupling, record=RECORD)


@pytest.fixture(scope="module")
def jacobi(loop):
    res = run(_setup(loop))
    assert res.error is None
    assert res["f_contact"].max() > 5.0          # the run does reach the wall
    return res


def _same(a, b, names=("x", "pa", "f_contact")):
    return all(np.array_equal(a[n], b[n]) for n in names)


@pytest.mark.parametrize("order", [("plant", "controller", "reference"), ("controller", "plant", "reference"),
                                   ("reference", "controller", "plant")])
def test_our_master_gives_one_trajectory_in_either_coupling_and_order(loop, jacobi, order):
    gs = run(_setup(loop, order, "gauss-seidel"))
    assert gs.error is None
    assert _same(gs, jacobi)


CONTROLLER_FIRST = ("controller", "reference", "plant")


def test_an_explicit_order_serves_and_steps_the_controller_first(loop, monkeypatch):
    """Setup.order overrides the data-flow order: the controller's doStep is called first, and
    with the delay off (direct feedthrough) its outputs at t are read before that instant's
    measurements are set, as in a Jacobi master; the data-flow order (the FMUs merely listed
    controller first) serves the plant first."""
    from harness.cosim import python_loop
    from harness.cosim.fmu_handle import FmuHandle
    calls, planned = [], []
    step, plan = FmuHandle.step, python_loop.PythonLoop.__init__

    def recording(self, t, h):             # the plain loop (a timed run) steps through the handle
        calls.append(self.name)
        step(self, t, h)

    def planning(self, *args, **kwargs):   # the lean loop calls the FMUs' doSteps in this order
        plan(self, *args, **kwargs)
        planned.append([handle.name for _, _, handle in self.steps])
    monkeypatch.setattr(FmuHandle, "step", recording)
    monkeypatch.setattr(python_loop.PythonLoop, "__init__", planning)
    setup = _setup(loop, CONTROLLER_FIRST, "gauss-seidel")
    setup.order, setup.loop, setup.stop_time = CONTROLLER_FIRST, "python", 0.01
    assert run(setup).error is None
    assert planned == [list(CONTROLLER_FIRST)]
    setup.timing = True
    assert run(setup).error is None
    assert calls[:3] == list(CONTROLLER_FIRST)
    monkeypatch.undo()

    listed = run(_setup(loop, CONTROLLER_FIRST, "gauss-seidel", delay=False))
    explicit = _setup(loop, CONTROLLER_FIRST, "gauss-seidel", delay=False)
    explicit.order = CONTROLLER_FIRST
    explicit = run(explicit)
    undelayed_jacobi = run(_setup(loop, coupling="jacobi", delay=False))
    for res in (listed, explicit, undelayed_jacobi):
        assert res.error is None
    assert not np.array_equal(explicit["x"], listed["x"])
    assert _same(explicit, undelayed_jacobi)
    assert _same(listed, run(_setup(loop, coupling="gauss-seidel", delay=False)))


def test_an_explicit_order_must_name_every_fmu(loop):
    setup = _setup(loop, coupling="gauss-seidel")
    setup.order = ("controller", "plant")
    with pytest.raises(ValueError, match="name every FMU"):
        run(setup)


# --- the toolbox's containers, run by fmpy -------------------------------------------------

def _container(loop, order, sequential, folder, delay=True):
    _package("fmu_manipulation_toolbox")
    from fmpy import simulate_fmu
    name = ("seq_" if sequential else "par_") + "_".join(order)
    fmu = hosts.build_container({k: loop[k] for k in order}, CLOSED_LOOP, hosts.fig7_parameters(delay),
                                RECORD, STEP, sequential, folder, name)
    out = simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP, output_interval=STEP, output=RECORD["plant"])
    return {n: out[n] for n in out.dtype.names}


def test_the_parallel_container_equals_our_master_bit_for_bit(loop, jacobi, tmp_path):
    par = _container(loop, ("plant", "controller", "reference"), False, tmp_path)
    assert np.array_equal(par["time"], jacobi.time)
    assert _same(par, jacobi)


@pytest.fixture(scope="module")
def sequential(loop, tmp_path_factory):
    """Sequential containers, plant first and controller first (the reference on the
    plant's side of the controller, so that the controller sees xd and x of one instant)."""
    folder = tmp_path_factory.mktemp("containers")
    return {"plant first": _container(loop, ("reference", "plant", "controller"), True, folder),
            "controller first": _container(loop, ("controller", "reference", "plant"), True, folder)}


SEQUENTIAL_BOUND = {"x": 3e-4, "f_contact": 2.0}
"""How far a sequential master's trajectory may lie from a Jacobi master's (m, N; x: 0.75 % of
the 40 mm travel; the peak contact force: about 10 % of it): a stable loop is robust to the
one sample of delay the two differ by; the largest difference in x is where static friction
holds one run and lets the other slip (the chambers' start from the split's pressures breaks
the piston away by 0.16 mm in one), and the peak of an impact under stick-slip moves with
such details (measured: 17.98 N Jacobi, 19.05 N sequential)."""


def test_sequential_containers_remove_the_one_sample_delay_in_either_order(loop, jacobi, sequential):
    undelayed = run(_setup(loop, coupling="gauss-seidel", delay=False))
    assert undelayed.error is None
    for order, seq in sequential.items():
        assert not np.array_equal(seq["x"], jacobi["x"]), order    # a Jacobi master keeps the delay
        for other in (undelayed, jacobi):
            assert np.abs(seq["x"] - other["x"]).max() < SEQUENTIAL_BOUND["x"], order
            assert abs(seq["f_contact"].max() - other["f_contact"].max()) < SEQUENTIAL_BOUND["f_contact"], order


# --- libcosim (OSP), built with add_local_slave / connect_real_variables -------------------

class _Loop:
    """A bare fixed-step master on fmpy's FMU2Slave: it calls the FMUs in the order and
    with the times a given host uses, so that host's result can be matched bit for bit."""

    def __init__(self, fmus: dict, parameters: dict, t0: float = 0.0):
        self.slaves, self.refs = {}, {}
        for inst, path in fmus.items():
            md = read_model_description(str(path))
            self.refs[inst] = {v.name: (v.valueReference, v.type) for v in md.modelVariables}
            s = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                          modelIdentifier=md.coSimulation.modelIdentifier, instanceName=inst)
            s.instantiate()
            s.setupExperiment(startTime=t0)
            s.enterInitializationMode()
            for name, value in parameters.get(inst, {}).items():
                vr, kind = self.refs[inst][name]
                if kind == "Boolean":
                    s.setBoolean([vr], [bool(value)])
                elif kind in ("Integer", "Enumeration"):
                    s.setInteger([vr], [int(value)])
                else:
                    s.setReal([vr], [float(value)])
            self.slaves[inst] = s
        self.exchange()
        self.exchange()
        for s in self.slaves.values():
            s.exitInitializationMode()

    def get(self, inst, names):
        return self.slaves[inst].getReal([self.refs[inst][n][0] for n in names])

    def exchange(self, jacobi=True):
        """Connected values: all read before any is set (Jacobi), or FMU by FMU (plant and
        reference to the controller, then the controller to the plant); returns them."""
        sent = {}
        if jacobi:
            values = [self.get(c.src, [c.src_var])[0] for c in CLOSED_LOOP]
            for c, v in zip(CLOSED_LOOP, values):
                sent[(c.dst, c.dst_var)] = v
                self.slaves[c.dst].setReal([self.refs[c.dst][c.dst_var][0]], [v])
            return sent
        for c in sorted(CLOSED_LOOP, key=lambda c: c.src == "controller"):
            v = self.get(c.src, [c.src_var])[0]
            sent[(c.dst, c.dst_var)] = v
            self.slaves[c.dst].setReal([self.refs[c.dst][c.dst_var][0]], [v])
        return sent

    def step(self, t, h):
        for s in self.slaves.values():
            s.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self):
        for s in self.slaves.values():
            s.terminate()
            s.freeInstance()


@pytest.fixture(scope="module")
def libcosim(loop):
    _package("libcosimpy")
    return hosts.run_libcosim(loop, CLOSED_LOOP, hosts.fig7_parameters(True), STEP, STOP,
                              {"plant": RECORD["plant"]})


def test_libcosim_is_a_jacobi_master_on_its_nanosecond_clock_bit_for_bit(loop, libcosim):
    n = len(libcosim["time"])
    clock = [k * 1_000_000 / 1e9 for k in range(n + 1)]      # libcosim's t[k] from integer ns
    bare = _Loop(loop, hosts.fig7_parameters(True))
    rows = []
    try:
        for k in range(n):
            bare.step(clock[k], clock[k + 1] - clock[k])
            bare.exchange()
            rows.append(bare.get("plant", RECORD["plant"]))
    finally:
        bare.close()
    rows = np.array(rows)
    assert libcosim["plant.f_contact"].max() > 5.0
    for j, name in enumerate(RECORD["plant"]):
        assert np.array_equal(libcosim[f"plant.{name}"], rows[:, j]), name


@pytest.mark.xfail(strict=True, reason="the FMUs' trajectory depends on the last bit of the communication "
                                       "step, which libcosim's nanosecond clock changes at some steps")
def test_libcosim_equals_our_master_bit_for_bit(libcosim, jacobi):
    for name in RECORD["plant"]:
        assert np.array_equal(libcosim[f"plant.{name}"], jacobi[name][1:]), name


# --- hosts that record outputs right after fmi2DoStep --------------------------------------

_LAZY = CONTROLLER_VARIABLES["computational_delay"].start is False


@pytest.mark.parametrize("delay", [
    pytest.param(True, id="computational_delay"),
    pytest.param(None, id="default", marks=pytest.mark.xfail(
        _LAZY, strict=True, reason="controller outputs are computed lazily")),
])
def test_outputs_read_right_after_do_step_are_what_the_plant_then_gets(loop, delay):
    """fmusim's order: doStep, read and log outputs, then set the next inputs.  The valve
    commands logged after each doStep must be those the plant is then sent."""
    bare = _Loop(loop, hosts.fig7_parameters(delay))
    logged, sent = [], []
    try:
        for k in range(1800):                   # past the wall (contact at 1.7 s)
            bare.step(k * STEP, STEP)
            logged.append(bare.get("controller", ["u_valve_a", "u_valve_b"]))
            values = bare.exchange(jacobi=False)
            sent.append([values[("plant", "u_valve_a")], values[("plant", "u_valve_b")]])
        assert bare.get("plant", ["f_contact"])[0] > 0.0
    finally:
        bare.close()
    logged, sent = np.array(logged), np.array(sent)
    assert np.ptp(sent[:, 0]) > 0.5               # the commands do move
    assert np.array_equal(logged, sent)
