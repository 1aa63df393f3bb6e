"""The standalone C FMUs (no Python inside) in the foreign hosts: libcosim, Ecos (its Python
API and its executable) and an fmu-manipulation-toolbox container.  Each gives what it gives
with the Python FMUs, bit for bit, and, where the Python FMUs agree with our fmpy master in
that host (tests/test_hosts.py, tests/test_ssp_ecos.py), what our master gives; libcosim's
nanosecond clock keeps it off our master's trajectory, as with the Python FMUs.  The hosts
get no Python environment for them (``hosts._carries_pythonfmus_binary``)."""
import os
from dataclasses import replace

import numpy as np
import pytest

from harness.cosim.master import Setup, run
from harness.interop import hosts
from harness.interop.ssp import paper_parameter_sets, read_ssp, write_ssp
from harness.paper.wiring import CLOSED_LOOP
from test_ssp_ecos import _ecospy

pytestmark = pytest.mark.fmu

STEP, STOP = 1e-3, 2.5            # the wall is reached at 1.7 s
RECORD = {"plant": ["x", "pa", "f_contact"]}
ROLES = ("plant", "controller", "reference")


def _package(name: str):
    try:
        return pytest.importorskip(name, reason=f"{name} is not installed here (pip install .[test] installs it)")
    except pytest.skip.Exception:
        if os.environ.get("CI"):
            raise RuntimeError(f"{name} must be installed in CI (the test extra has it)")
        raise


@pytest.fixture(scope="module")
def loops(fmus, c_fmus):
    return {"python": {r: fmus[r] for r in ROLES}, "c": {r: c_fmus[r] for r in ROLES}}


def _ours(loop):
    res = run(Setup(fmus=dict(loop), connections=CLOSED_LOOP, parameters=hosts.fig7_parameters(True), step=STEP,
                    stop_time=STOP, coupling="jacobi", record=RECORD))
    assert res.error is None
    return res


@pytest.fixture(scope="module")
def ours(loops):
    out = {kind: _ours(loop) for kind, loop in loops.items()}
    assert out["c"]["f_contact"].max() > 5.0
    for name in RECORD["plant"]:
        assert np.array_equal(out["c"][name], out["python"][name]), name
    return out


# --- libcosim ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def libcosim(loops):
    _package("libcosimpy")
    return {kind: hosts.run_libcosim(loop, CLOSED_LOOP, hosts.fig7_parameters(True), STEP, STOP, RECORD)
            for kind, loop in loops.items()}


def test_libcosim_runs_the_c_fmus_as_the_python_ones_bit_for_bit(libcosim):
    assert libcosim["c"]["plant.f_contact"].max() > 5.0
    for name in RECORD["plant"]:
        assert np.array_equal(libcosim["c"][f"plant.{name}"], libcosim["python"][f"plant.{name}"]), name


@pytest.mark.xfail(strict=True, reason="the FMUs' trajectory depends on the last bit of the communication "
                                       "step, which libcosim's nanosecond clock changes at some steps")
def test_libcosim_runs_the_c_fmus_as_our_master_bit_for_bit(libcosim, ours):
    for name in RECORD["plant"]:
        assert np.array_equal(libcosim["c"][f"plant.{name}"], ours["c"][name][1:]), name


# --- Ecos ----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ssps(loops, tmp_path_factory):
    """Each kind's SSP, the controller's computational_delay set in its default SSD."""
    sets = paper_parameter_sets()
    sets["fig7_contact"]["controller"] = {**sets["fig7_contact"]["controller"], "computational_delay": True}
    folder = tmp_path_factory.mktemp("ssp")
    return {kind: write_ssp(folder / f"{kind}.ssp", loop, parameter_sets=sets) for kind, loop in loops.items()}


def _ecos_api_run(ssp, n_steps):
    sim = _ecospy().EcosSimulation(ssp_path=str(ssp), step_size=STEP)
    sim.init(parameter_set="fig7_contact")
    rows = []
    for k in range(n_steps + 1):
        rows.append([sim.get_real(f"plant::{n}") for n in RECORD["plant"]])
        if k < n_steps:
            sim.step(1)
    sim.terminate()
    return np.array(rows)


def test_ecos_runs_the_c_fmus_ssp_as_the_python_ones_and_our_master_bit_for_bit(ssps):
    _ecospy()
    n = int(round(STOP / STEP))
    ecos = {kind: _ecos_api_run(ssp, n) for kind, ssp in ssps.items()}
    ours = run(replace(read_ssp(ssps["c"], stop_time=STOP), record=RECORD))
    assert ours.error is None and ecos["c"][:, 2].max() > 5.0
    assert np.array_equal(ecos["c"], ecos["python"])
    for j, name in enumerate(RECORD["plant"]):
        assert np.array_equal(ecos["c"][:, j], ours[name]), name


def test_the_ecos_executable_runs_the_c_fmus_with_no_python_environment(ssps, tmp_path):
    _ecospy()
    assert not hosts._carries_pythonfmus_binary(ssps["c"])
    cols = {kind: hosts.read_ecos_csv(hosts.run_ecos_cli(ssp, "fig7_contact", STEP, STOP, tmp_path / kind))
            for kind, ssp in ssps.items()}
    assert len(cols["c"]["time"]) >= 2500
    for name in ("time", "plant::x", "plant::pa"):
        assert np.array_equal(cols["c"][name], cols["python"][name]), name


# --- fmu-manipulation-toolbox containers ---------------------------------------------------

def test_a_parallel_container_of_the_c_fmus_gives_the_python_fmus_and_our_master_bit_for_bit(loops, ours,
                                                                                          tmp_path):
    _package("fmu_manipulation_toolbox")
    from fmpy import simulate_fmu
    fmu = hosts.build_container(loops["c"], CLOSED_LOOP, hosts.fig7_parameters(True), RECORD, STEP, False,
                                tmp_path, "par_c")
    out = simulate_fmu(str(fmu), stop_time=STOP, step_size=STEP, output_interval=STEP, output=RECORD["plant"])
    assert np.array_equal(out["time"], ours["c"].time)
    for name in RECORD["plant"]:
        assert np.array_equal(out[name], ours["c"][name]), name       # = the Python FMUs' (``ours``)
