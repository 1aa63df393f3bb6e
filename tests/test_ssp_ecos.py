"""The SSP archive under Ecos (an independent C++ master) through its Python API and its
command-line executable, which open the archive's default SSD (the Fig. 7 contact
experiment).

Ecos steps all FMUs in parallel (Jacobi): it reads every output before setting any
input, so the controller's direct feedthrough would see the previous instant's
measurements.  For the comparison the controller runs with ``computational_delay``
set (outputs depend on no input), where Jacobi and Gauss-Seidel coupling coincide and the
two masters must agree to the last bit.  The command-line run is compared through its
CSV, which has 6 decimals.
"""
import os
from dataclasses import replace

import numpy as np
import pytest

from harness.cosim.master import run
from harness.interop.ssp import paper_parameter_sets, read_ssp, write_ssp

pytestmark = pytest.mark.fmu


def _ecospy():
    try:
        import ecospy
        return ecospy
    except (ImportError, OSError) as e:  # OSError: libtbb12 missing
        if os.environ.get("CI"):
            raise
        pytest.skip(f"ecospy not usable here ({e}); CI installs it (apt-get install libtbb12)")


@pytest.fixture(scope="module")
def ssp(fmus, tmp_path_factory):
    """The archive with the controller's computational_delay set in its default SSD."""
    sets = paper_parameter_sets()
    sets["fig7_contact"]["controller"] = {**sets["fig7_contact"]["controller"], "computational_delay": True}
    return write_ssp(tmp_path_factory.mktemp("ssp") / "loop.ssp", fmus, parameter_sets=sets)


def _ecos_api_run(ssp, parameter_set, n_steps):
    ecospy = _ecospy()
    sim = ecospy.EcosSimulation(ssp_path=str(ssp), step_size=1e-3)
    sim.init(parameter_set=parameter_set)
    rows = []
    for k in range(n_steps + 1):
        rows.append([sim.get_real(f"plant::{n}") for n in ("x", "pa", "f_contact")])
        if k < n_steps:
            sim.step(1)
    sim.terminate()
    return np.array(rows)


def test_ecos_python_api_agrees_with_the_fmpy_master_to_the_bit(ssp):
    ours = run(replace(read_ssp(ssp, stop_time=2.5), record={"plant": ["x", "pa", "f_contact"]}))
    assert ours.error is None
    ecos = _ecos_api_run(ssp, "fig7_contact", 2500)
    assert ecos[:, 2].max() > 5.0              # the run reaches the wall
    assert np.array_equal(ecos[:, 0], ours["x"])
    assert np.array_equal(ecos[:, 1], ours["pa"])


def test_the_ecos_executable_a_non_python_host_runs_the_ssp(ssp, tmp_path):
    _ecospy()
    from harness.interop.hosts import read_ecos_csv, run_ecos_cli
    csv = run_ecos_cli(ssp, "fig7_contact", 1e-3, 2.5, tmp_path)
    cols = read_ecos_csv(csv)
    ours = run(replace(read_ssp(ssp, stop_time=2.5), record={"plant": ["x", "pa"]}))
    n = min(len(cols["time"]), len(ours.time))
    assert n >= 2500
    assert np.max(np.abs(cols["plant::x"][:n] - ours["x"][:n])) <= 1e-6      # CSV: 6 decimals
    assert np.max(np.abs(cols["plant::pa"][:n] - ours["pa"][:n])) <= 1e-6 * 1e6
