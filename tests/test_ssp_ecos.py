"""The SSP archive, the fmpy master run from it, and the same archive under Ecos (an
independent C++ master) through its Python API and its command-line executable.

Ecos steps all FMUs in parallel (Jacobi): it reads every output before setting any
input, so the controller's direct feedthrough would see the previous instant's
measurements.  For the comparison the controller runs with ``computational_delay``
(outputs depend on no input), where Jacobi and Gauss-Seidel coupling coincide and the two
masters must agree to the last bit.  The command-line run is compared through its CSV,
which has 6 decimals.
"""
import os
import zipfile
from dataclasses import replace

import numpy as np
import pytest

from harness.paper.wiring import CLOSED_LOOP
from harness.paper.experiment import setup_for
from harness.cosim.master import run
from harness.paper.scenarios import CONTACT, PAPER_SETS
from harness.tools.ssp import paper_parameter_sets, read_ssp, write_ssp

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
    sets = paper_parameter_sets()
    delayed = {k: dict(v) for k, v in sets["fig6_contact"].items()}
    delayed["controller"] = {**delayed["controller"], "computational_delay": True}
    sets["fig6_contact_delayed"] = delayed
    return write_ssp(tmp_path_factory.mktemp("ssp") / "loop.ssp", fmus, parameter_sets=sets)


def test_the_archive_holds_fmus_connections_and_the_papers_parameter_sets(ssp):
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        ssd = z.read("SystemStructure.ssd").decode()
    assert {"resources/PneumaticPlant.fmu", "resources/ImpedanceController.fmu",
            "resources/ReferenceTrajectory.fmu"} <= names
    for s in ("fig4_pressure", "fig5_freespace", "fig6_contact", "fig7_contact", "fig8_contact"):
        assert f"resources/{s}.ssv" in names and f'name="{s}"' in ssd
    assert "<ssd:System" in ssd and "<ssc:Real" in ssd and "<ssv:ParameterSet" in ssd
    assert ssd.count("<ssd:Connection ") == len(CLOSED_LOOP)


def test_the_fmpy_master_runs_from_the_ssp_like_from_its_own_source(ssp, fmus):
    from_ssp = run(read_ssp(ssp, "fig7_contact"))
    direct = run(setup_for(CONTACT.with_impedance(**PAPER_SETS["fig7"]), fmus))
    assert from_ssp.error is None and direct.error is None
    assert np.max(np.abs(from_ssp["x"] - direct["x"])) < 1e-5
    assert from_ssp["f_contact"].max() == pytest.approx(direct["f_contact"].max(), rel=0.05)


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
    ours = run(replace(read_ssp(ssp, "fig6_contact_delayed", stop_time=2.5),
                       record={"plant": ["x", "pa", "f_contact"]}))
    assert ours.error is None
    ecos = _ecos_api_run(ssp, "fig6_contact_delayed", 2500)
    assert ecos[:, 2].max() > 5.0              # the run reaches the wall
    assert np.array_equal(ecos[:, 0], ours["x"])
    assert np.array_equal(ecos[:, 1], ours["pa"])


def test_the_ecos_executable_a_non_python_host_runs_the_ssp(ssp, tmp_path):
    _ecospy()
    from harness.tools.hosts import read_ecos_csv, run_ecos_cli
    csv = run_ecos_cli(ssp, "fig6_contact_delayed", 1e-3, 2.5, tmp_path)
    cols = read_ecos_csv(csv)
    ours = run(replace(read_ssp(ssp, "fig6_contact_delayed", stop_time=2.5), record={"plant": ["x", "pa"]}))
    n = min(len(cols["time"]), len(ours.time))
    assert n >= 2500
    assert np.max(np.abs(cols["plant::x"][:n] - ours["x"][:n])) <= 1e-6      # CSV: 6 decimals
    assert np.max(np.abs(cols["plant::pa"][:n] - ours["pa"][:n])) <= 1e-6 * 1e6
