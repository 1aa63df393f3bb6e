"""The shipped SSP in OMSimulator, with the command docs/ssp-and-other-masters.md gives
(``OMSimulator --stopTime=4 loop.ssp``): no warning, no error, and the plant's x bit for bit
the fmpy master's from the same SSD.  OMSimulator is not in the test extra (PyPI has no
wheel of it; its source package fetches binaries from outside the package index while pip
builds it): the test runs where an OMSimulator built from source is on PATH, or named by
the OMSIMULATOR environment variable, and is skipped elsewhere."""
import os
import shutil
import subprocess

import numpy as np
import pytest

from harness.cosim.master import run
from harness.interop.ssp import read_ssp, write_ssp

pytestmark = pytest.mark.fmu

OMSIMULATOR = os.environ.get("OMSIMULATOR") or shutil.which("OMSimulator")


def read_mat(path) -> dict:
    """A result file OMSimulator writes (the Modelica MAT layout, binTrans): name -> values."""
    import scipy.io
    m = scipy.io.loadmat(path, chars_as_strings=False)
    names = ["".join(m["name"][:, i]).rstrip("\x00 ") for i in range(m["name"].shape[1])]
    out = {}
    for i, name in enumerate(names):
        block, col = int(m["dataInfo"][0, i]), int(m["dataInfo"][1, i])
        data = m[f"data_{block or 2}"]
        out[name] = np.sign(col) * data[abs(col) - 1, :]
    return out


@pytest.mark.skipif(OMSIMULATOR is None, reason="no OMSimulator here (not on PATH, OMSIMULATOR not set)")
@pytest.mark.parametrize("kind", ["python", "c"])
def test_omsimulator_runs_the_shipped_ssp_without_a_warning_as_the_fmpy_master(kind, request, tmp_path):
    """Either kind of FMU (the standalone C ones need no Python in OMSimulator's process)."""
    fmus = request.getfixturevalue("fmus" if kind == "python" else "c_fmus")
    ssp = write_ssp(tmp_path / "loop.ssp", fmus)
    r = subprocess.run([OMSIMULATOR, "--stopTime=4", str(ssp)], cwd=tmp_path, capture_output=True, text=True,
                       timeout=600)
    log = r.stdout + r.stderr
    assert r.returncode == 0, log
    assert not [ln for ln in log.splitlines() if ln.startswith(("warning", "error"))], log
    res = read_mat(tmp_path / "fig7_contact_res.mat")
    t, x = res["time"], res["fig7_contact.closed_loop.plant.x"]
    assert t[-1] == 4.0                                  # --stopTime, not OMSimulator's default 1 s
    last = np.r_[np.nonzero(np.diff(t))[0], t.size - 1]  # two rows an instant: keep its last
    ours = run(read_ssp(ssp))
    assert ours.error is None
    n = len(ours.time)
    assert np.array_equal(x[last][:n], ours["x"])
    assert res["fig7_contact.closed_loop.plant.f_contact"].max() == pytest.approx(ours["f_contact"].max(), abs=0.005)
