"""The FMUs in a host that is not Python (as Simulink or a Modelica tool load them): a C
program with an empty environment (no PYTHONHOME, PYTHONPATH or LD_PRELOAD) runs the
controller FMU and reads the same valve commands as the fmpy master does."""
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

from harness.fmu_handle import FmuHandle

pytestmark = [pytest.mark.fmu, pytest.mark.native_runtime]
HOST = Path(__file__).resolve().parent / "c_host" / "fmi2_c_host.c"
INPUTS = dict(x_meas=0.05, pa_meas=2.5e5, pb_meas=2.2e5, xd=0.06, pa_demand=2e5, pb_demand=2e5)
STEPS = 60


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler")
    import fmpy
    out = tmp_path_factory.mktemp("c_host") / "fmi2_c_host"
    subprocess.run([cc, "-O1", "-std=c99", f"-I{Path(fmpy.__file__).parent / 'c-code'}", str(HOST),
                    "-o", str(out), "-ldl"], check=True)
    return out


def fmpy_run(fmu):
    with FmuHandle("controller", fmu) as h:
        h.call("setup", h.fmu.setupExperiment, startTime=0.0)
        h.call("enter", h.fmu.enterInitializationMode)
        h.call("exit", h.fmu.exitInitializationMode)
        out = []
        for k in range(STEPS):
            h.set(INPUTS)
            out.append(h.get(["u_valve_a"])[0])
            h.step(k * 1e-3, 1e-3)
        return out, {n: h.vr(n) for n in [*INPUTS, "u_valve_a"]}


def test_a_c_host_without_python_runs_the_controller_fmu_as_the_fmpy_master_does(fmus, host, tmp_path):
    expected, vrs = fmpy_run(fmus["controller"])
    folder = tmp_path / "unpacked"
    with zipfile.ZipFile(fmus["controller"]) as z:
        z.extractall(folder)
        md = z.read("modelDescription.xml").decode()
    guid = md.split('guid="', 1)[1].split('"', 1)[0]
    args = [str(host), str(folder / "binaries" / "linux64" / "ImpedanceController.so"), guid,
            (folder / "resources").as_uri(), str(STEPS), "0.001", str(vrs["u_valve_a"]),
            *[f"{vrs[n]}={v!r}" for n, v in INPUTS.items()]]
    done = subprocess.run(args, capture_output=True, text=True, env={"PATH": os.environ.get("PATH", "")},
                          timeout=120)
    lines = done.stdout.splitlines()
    assert done.returncode == 0 and lines[-1] == "done", done.stdout + done.stderr
    values = [float(line) for line in lines if not line.startswith(("log", "done"))]
    assert values == expected                       # bit for bit
    assert len(set(values)) > 5                     # the commands really move
