"""The FMI Compliance Checker (modelica-tools/FMUComplianceChecker, ``fmuCheck``) on the six
FMUs: the XML checks and a co-simulation run of 1 s at 1 ms communication steps, each FMU
on its own with its inputs at their start values.  No error or fatal line, no warning of the
checker's own (the FMU's logged warnings, such as the controller's monitor tripping with no
plant behind it, are the model's and allowed), a zero exit and every step recorded.

Optional: runs where the checker is named by the environment variable ``FMUCHECK`` or found
on PATH (``fmuCheck`` or ``fmuCheck.<platform>``), skipped elsewhere."""
import os
import platform
import re
import shutil
import subprocess
import sys

import pytest

pytestmark = pytest.mark.fmu

ROLES = ("plant", "controller", "reference")
STEP, STOP = 1e-3, 1.0


def _platform() -> str:
    bits = "64" if sys.maxsize > 2**32 else "32"
    return {"Windows": "win", "Darwin": "darwin"}.get(platform.system(), "linux") + bits


def _checker():
    named = os.environ.get("FMUCHECK")
    if named:
        return shutil.which(named) or named
    for name in (f"fmuCheck.{_platform()}", "fmuCheck"):
        found = shutil.which(name)
        if found:
            return found
    return None


@pytest.fixture(scope="module")
def checker():
    found = _checker()
    if not found:
        pytest.skip("no FMI Compliance Checker: set FMUCHECK or put fmuCheck on PATH")
    if not os.path.isfile(found):
        pytest.fail(f"FMUCHECK={found!r} is not a file")
    return found


@pytest.mark.parametrize("role", ROLES)
@pytest.mark.parametrize("kind", ["python", "c"])
def test_the_compliance_checker_finds_nothing(request, checker, tmp_path, kind, role):
    fmu = request.getfixturevalue("fmus" if kind == "python" else "c_fmus")[role]
    out = tmp_path / "out.csv"
    proc = subprocess.run([checker, "-h", str(STEP), "-s", str(STOP), "-n", "0", "-l", "4",
                           "-t", str(tmp_path), "-o", str(out), str(fmu)],
                          capture_output=True, text=True, timeout=600)
    log = proc.stdout + proc.stderr
    lines = log.splitlines()
    errors = [ln for ln in lines if re.search(r"\[(ERROR|FATAL)\]|logStatus(Error|Fatal)", ln)]
    warnings = [ln for ln in lines if ln.startswith("[WARNING]")]
    assert errors == [], "\n".join(errors)
    assert warnings == [], "\n".join(warnings)
    assert proc.returncode == 0, log
    summary = re.search(r"Checker reported:\s*(\d+) Warning\(s\)\s*(\d+) Error\(s\)", log)
    assert summary and summary.groups() == ("0", "0"), log
    rows = out.read_text().splitlines()
    assert len(rows) == 1 + round(STOP / STEP) + 1, f"{len(rows) - 1} rows recorded"
    assert float(rows[-1].split(",")[0]) == pytest.approx(STOP)
