"""The compiled plant step gives the Python plant's results bit for bit.

Both run side by side on the paper's scenarios in closed loop with the controller
(contact, pressure, free space), on the step-size test's input, and on seeded random
cases (end stops, wall, under-, critically and over-damped spools, 0.1-2 ms steps,
faults, state saved and restored across the two kinds, a failing step and its
rollback).  Every output and the whole state must be equal after every step: a change
to the C (``plant/native/``) or to the Python without the other fails here.
"""
import ctypes
import importlib
import importlib.util
import json
import math
import random
import sys
import zipfile

import pytest

from fmu_src.c_compiler import find_compiler
from fmu_src.pneumatic_impedance.controller.controller import ImpedanceController
from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.plant import compiled
from fmu_src.pneumatic_impedance.plant.dynamics import STUCK
from fmu_src.pneumatic_impedance.plant.simulator import PlantSimulator
from harness.paper.scenarios import CONTACT, FREESPACE, PRESSURE

NO_COMPILER = "no C compiler here: only the Python plant step runs (the FMU falls back to it)"


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    if not find_compiler():
        pytest.skip(NO_COMPILER)
    return compiled.compile_library(tmp_path_factory.mktemp("plant_step"))


class Twins:
    """The Python plant and the compiled one, stepped alike; each step compared."""

    def __init__(self, library, params):
        self.py = PlantSimulator(params, library=None)
        self.c = PlantSimulator(params, library=library)
        assert (self.py.step_path, self.c.step_path) == ("python", "compiled")
        self.steps = 0
        self.same()

    def same(self):
        assert self.c.outputs == self.py.outputs, self.steps
        assert json.dumps(self.c.get_state()) == json.dumps(self.py.get_state()), self.steps

    def step(self, h, ua, ub, f_ext=0.0):
        """Step both; returns the exception both raised (same type and message), or None."""
        errors = []
        for sim in (self.py, self.c):
            try:
                sim.step(h, ua, ub, f_ext)
                errors.append(None)
            except ArithmeticError as e:
                errors.append((type(e), str(e)))
        assert errors[0] == errors[1], self.steps
        self.steps += 1
        self.same()
        return errors[0]

    def feedthrough(self, f_ext):
        inputs = dict(u_valve_a=5.0, u_valve_b=5.0, f_ext=f_ext)
        assert self.c.feedthrough(inputs) == self.py.feedthrough(inputs)


def closed_loop(twins, scenario, h=1e-3):
    """The scenario's loop as the master runs it, the controller fed by the Python plant
    (both plants get the same commands; they must stay equal anyway)."""
    ctrl = ImpedanceController(scenario.controller_parameters())
    source = scenario.source()
    inputs = CONTROLLER_VARIABLES.defaults("input")
    seen = {"stuck": 0, "contact": 0.0, "events": 0}
    for i in range(int(round(scenario.duration / h))):
        o = twins.py.outputs
        inputs.update(source(i * h), x_meas=o["x_meas"], pa_meas=o["pa_meas"], pb_meas=o["pb_meas"],
                      f_loadcell=o["f_loadcell"])
        c = ctrl.feedthrough(dict(inputs))
        assert twins.step(h, c["u_valve_a"], c["u_valve_b"]) is None
        ctrl.advance(h, dict(inputs))
        seen["stuck"] += o["stuck"]
        seen["contact"] = max(seen["contact"], o["f_contact"])
    seen["events"] = twins.c.n_events
    return seen


@pytest.mark.parametrize("scenario", [CONTACT, PRESSURE, FREESPACE], ids=lambda s: s.name)
def test_the_paper_scenarios_in_closed_loop_are_bit_identical(library, scenario):
    seen = closed_loop(Twins(library, {**scenario.plant_parameters(), "noise_on": True}), scenario)
    assert seen["events"] > 0
    if scenario is CONTACT:
        assert seen["contact"] > 10.0 and seen["stuck"] > 0     # impact and stick phases covered


def test_the_step_size_tests_input_is_bit_identical_at_every_step_size(library):
    from test_step_size import DURATION, PLANT, commands
    for h in (1e-4, 1e-3, 5e-3):
        twins = Twins(library, PLANT)
        for i in range(int(round(DURATION / h))):
            assert twins.step(h, *commands(i * h)) is None
        assert twins.c.n_events > 10


def random_case(seed):
    r = random.Random(seed)
    x0 = r.uniform(0.01, 0.12)
    damping = (0.3, 0.7, 1.0, 1.5, 3.0)[seed % 5]              # under-, critically, over-damped
    params = dict(x0=x0, pa0=r.uniform(1.2e5, 5e5), pb0=r.uniform(1.2e5, 5e5),
                  wall_on=r.random() < 0.5, wall_position=x0 + r.uniform(0.002, 0.03),
                  valve_damping=damping, valve_frequency=r.choice((40.0, 95.0, 200.0)),
                  noise_on=r.random() < 0.5, quantization_on=r.random() < 0.5, noise_seed=seed,
                  v0=r.choice((0.0, 0.0, 0.05, -0.05)), valve_hysteresis=r.choice((0.0, 0.004)))
    if r.random() < 0.3:
        params["fault_supply_time"] = 0.05
    if r.random() < 0.3:
        params["fault_valve_a_stuck_time"] = 0.03
    return r, params


@pytest.mark.parametrize("seed", range(20))
def test_seeded_random_cases_are_bit_identical_through_save_and_restore(library, seed):
    r, params = random_case(seed)
    h = (1e-4, 5e-4, 1e-3, 2e-3)[seed % 4]
    twins = Twins(library, params)
    saved = None
    x_min, x_max = math.inf, -math.inf
    n = int(0.15 / h)
    for k in range(n):
        if k < n // 3:                          # drive hard toward an end stop, then anything
            ua, ub = (10.0, 0.0) if seed % 2 else (0.0, 10.0)
        else:
            ua, ub = r.uniform(0.0, 10.0), r.uniform(0.0, 10.0)
        f_ext = r.choice((0.0, 0.0, r.uniform(-80.0, 80.0)))
        if k == n // 2:
            saved = json.loads(json.dumps(twins.c.get_state()))
        twins.step(h, ua, ub, f_ext)
        if k % 7 == 0:
            twins.feedthrough(f_ext + 1.0)
        x_min, x_max = min(x_min, twins.c.outputs["x"]), max(x_max, twins.c.outputs["x"])
    assert x_min < 0.0 or x_max > params["x0"] + 0.01 or params["wall_on"]   # the case went somewhere
    # the state of the compiled plant continues in a fresh Python one and vice versa
    ref = PlantSimulator(params, library=None)
    ref.set_state(saved)
    other = PlantSimulator(params, library=library)
    other.set_state(saved)
    for k in range(20):
        for sim in (ref, other):
            sim.step(h, 7.0, 3.0, 0.0)
        assert other.outputs == ref.outputs and other.get_state() == ref.get_state()


def test_the_random_cases_cover_end_stops_wall_and_every_spool_regime(library):
    kinds, stops, wall, stuck = set(), 0, 0, 0
    for seed in range(20):
        _, params = random_case(seed)
        sim = PlantSimulator(params, library=library)
        kinds.add(sim.model.spool.kind)
        h = (1e-4, 5e-4, 1e-3, 2e-3)[seed % 4]
        for k in range(int(0.05 / h)):
            sim.step(h, *((10.0, 0.0) if seed % 2 else (0.0, 10.0)))
            x = sim.outputs["x"]
            stops += x < 0.0 or x > params.get("stroke", 0.15)
            wall += sim.outputs["f_contact"] > 0.0
            stuck += sim.state.mode == STUCK
    assert kinds == {"under", "critical", "over"}
    assert stops > 0 and wall > 0 and stuck > 0


def test_a_failing_step_fails_alike_and_both_roll_back(library):
    twins = Twins(library, dict(moving_mass=1e-3, viscous_friction=1e5, max_internal_steps=500))
    failed = None
    for _ in range(10):
        before = twins.c.get_state()
        failed = twins.step(1e-3, 10.0, 0.0)
        if failed:
            break
    assert failed is not None and "budget ran out" in failed[1]
    assert twins.c.get_state() == before                      # rolled back, like the Python
    assert twins.step(1e-5, 5.0, 5.0) is None                 # and goes on from there alike


def test_a_pressure_leaving_the_physical_range_fails_alike(library):
    """Chamber a at 19.5 bar, compressed by a piston driving in at 2 m/s: past ten times the
    2 bar supply, the top of the physical range, within the second step."""
    twins = Twins(library, dict(p_supply=2e5, pa0=1.95e6, pb0=1.5e5, v0=-2.0, x0=0.05))
    assert twins.step(1e-3, 5.0, 5.0) is None
    before = twins.c.get_state()
    error = twins.step(1e-3, 5.0, 5.0)
    assert error is not None and "left the physical range" in error[1]
    assert twins.c.get_state() == before                      # rolled back


def unpacked_step_path(fmu, folder):
    """Which step the plant inside ``fmu`` runs, unpacked like a host unpacks it (its own
    copy of the package, imported under a private name)."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
    init = folder / "resources" / "pneumatic_impedance" / "__init__.py"
    name = "_unpacked_plant_" + folder.name
    spec = importlib.util.spec_from_file_location(name, init, submodule_search_locations=[str(init.parent)])
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
        return importlib.import_module(name + ".plant.simulator").PlantSimulator().step_path
    finally:
        for key in [k for k in sys.modules if k == name or k.startswith(name + ".")]:
            del sys.modules[key]


@pytest.mark.fmu
def test_the_plant_fmu_carries_the_compiled_step_and_its_plant_runs_it(library, fmus, tmp_path):
    with zipfile.ZipFile(fmus["plant"]) as z:
        assert "binaries/linux64/" + compiled.LIBRARY in z.namelist()
    assert unpacked_step_path(fmus["plant"], tmp_path / "fmu") == "compiled"


@pytest.mark.fmu
def test_without_a_compiler_the_build_warns_and_the_fmu_runs_the_python_step_alike(fmus, tmp_path, monkeypatch):
    import numpy as np

    import build_fmu
    from harness.cosim.master import run
    from harness.paper.experiment import setup_for
    from harness.bench.bench_plant import without_compiled_step
    monkeypatch.setenv("CC", str(tmp_path / "no-such-compiler"))
    with pytest.warns(UserWarning, match="the plant FMU runs its Python step"):
        assert build_fmu._compiled_plant_step(tmp_path) is None
    monkeypatch.delenv("CC")
    python_plant = without_compiled_step(fmus["plant"], tmp_path)   # what that build gives
    assert unpacked_step_path(python_plant, tmp_path / "fmu") == "python"
    results = [run(setup_for(CONTACT, {**fmus, "plant": plant}, duration=0.6))
               for plant in (fmus["plant"], python_plant)]
    assert all(r.error is None for r in results)
    for name in results[0].columns:
        assert np.array_equal(results[0][name], results[1][name]), name


def test_a_library_that_cannot_be_loaded_leaves_the_python_step_and_says_so(tmp_path):
    broken = tmp_path / compiled.LIBRARY
    broken.write_bytes(b"not a shared library")
    sim = PlantSimulator({}, library=broken)
    assert sim.step_path == "python"
    assert len(sim.messages) == 1 and "the Python step runs" in sim.messages[0]
    sim.step(1e-3, 6.0, 4.0)                                   # and it steps
    assert sim.outputs["pa"] > PlantSimulator({}, library=None).outputs["pa"]


def test_a_library_built_for_another_boundary_is_refused_at_load_with_the_first_difference(library, tmp_path):
    import shutil
    import subprocess
    source = tmp_path / "native"
    shutil.copytree(compiled.SOURCE_DIR, source)
    params = source / "params.h"
    text = params.read_text()
    assert "F(area_a) F(area_b)" in text
    params.write_text(text.replace("F(area_a) F(area_b)", "F(area_b) F(area_a)"))   # same size, swapped
    out = tmp_path / compiled.LIBRARY
    subprocess.run([*find_compiler(), *compiled.CFLAGS, str(source / "simulator.c"), "-o", str(out), "-lm"],
                   check=True)
    swapped = r"another boundary.*'PlantParams', 'area_b', 0, 8.*'PlantParams', 'area_a', 0, 8"
    with pytest.raises(OSError, match=swapped):
        compiled.load(out)
    sim = PlantSimulator({}, library=out)
    assert sim.step_path == "python" and "another boundary" in sim.messages[0]
    assert compiled.layout()[0] == ("PlantParams", "", 0, ctypes.sizeof(compiled.PlantParams))


@pytest.mark.parametrize("case", ["no Coulomb friction", "no Coulomb friction in +x", "on the breakaway edge in +x"])
def test_a_balanced_start_breaks_away_alike_and_within_the_step(library, case):
    """test_plant's balanced starts: the compiled plant equals the Python one at every step and,
    like it, leaves balance within the step the valve opens in, at 20 ms steps as at 1 ms."""
    from test_plant import balanced_case, opening_at, x_tolerance
    p, f_ext = balanced_case(case)
    x = {}
    for h in (1e-3, 20e-3):
        twins, (ua, ub) = Twins(library, p), opening_at(0.04)
        x[h] = {}
        for k in range(int(round(0.12 / h))):
            assert twins.step(h, ua(k * h), ub(k * h), f_ext) is None
            x[h][round((k + 1) * h * 1e3)] = twins.c.outputs["x"]
    assert x[20e-3][40] == 0.075 and x[20e-3][60] - 0.075 > 1e-3
    for t, xc in x[20e-3].items():
        assert xc == pytest.approx(x[1e-3][t], abs=x_tolerance(twins.c)), f"t = {t} ms"


def test_a_stuck_piston_holds_on_the_breakaway_edges_alike(library):
    from test_plant import NO_LEAK, balanced_start
    p = balanced_start(**NO_LEAK)
    twins = Twins(library, p)
    fs_pos, fs_neg = twins.c.model.fs_pos, twins.c.model.fs_neg
    for f_ext in (fs_pos, -fs_neg):
        for _ in range(5):
            assert twins.step(20e-3, 5.0, 5.0, f_ext) is None
            assert twins.c.outputs["stuck"] == 1 and twins.c.outputs["x"] == 0.075


def test_a_windows_process_does_not_try_the_linux64_step(monkeypatch, tmp_path):
    """The win64 Python-backed plant FMU carries the linux64 step too (one resources folder):
    a process on another platform must not try to load it (WinError 193), but run the Python step."""
    from fmu_src.pneumatic_impedance.plant import compiled
    fake = tmp_path / "fmu"
    plant_dir = fake / "resources" / "pneumatic_impedance" / "plant"
    plant_dir.mkdir(parents=True)
    (fake / "binaries" / "linux64").mkdir(parents=True)
    (fake / "binaries" / "linux64" / compiled.LIBRARY).write_bytes(b"\x7fELF")
    monkeypatch.setattr(compiled, "__file__", str(plant_dir / "compiled.py"))
    monkeypatch.setattr(compiled.platform, "machine", lambda: "x86_64")
    monkeypatch.setattr(compiled.sys, "platform", "linux")
    assert compiled.library_in_fmu() == fake / "binaries" / "linux64" / compiled.LIBRARY
    monkeypatch.setattr(compiled.sys, "platform", "win32")
    assert compiled.library_in_fmu() is None
