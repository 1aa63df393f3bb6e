"""Runs that tell the truth, as a user runs them (a subprocess): a replacement FMU that does
not fit its role is refused in one line before anything runs."""
import shutil
import zipfile

import pytest

from test_cli import cli


def _without_binaries(src, dst):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            if not item.filename.startswith("binaries/"):
                zout.writestr(item, zin.read(item.filename))
    return dst


@pytest.mark.fmu
def test_a_controller_fmu_given_as_plant_is_refused_naming_each_variable(fmus, tmp_path):
    r = cli("run", "contact", "--plant", str(fmus["controller"]), "--controller", str(fmus["controller"]),
            cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    line = lines[0]
    assert "--plant" in line and "does not fit the plant's place in the loop" in line
    for text in ("x (output Real)", "f_contact (output Real)", "wall_position (parameter Real)",
                 "u_valve_a (is output Real, needs input Real)", "x_meas (is input Real, needs output Real)"):
        assert text in line
    assert not (tmp_path / "results" / "contact.csv").exists()


@pytest.mark.fmu
def test_an_fmu_without_its_binary_is_refused_in_one_line(fmus, tmp_path):
    bare = _without_binaries(fmus["controller"], tmp_path / "bare.fmu")
    r = cli("run", "contact", "--plant", str(fmus["plant"]), "--controller", str(bare), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    assert r.stderr.strip().splitlines() == [
        f"python -m harness run: error: --controller {bare}: has no binary for this platform "
        "(binaries/linux64/ImpedanceController.so is missing from the archive)"]


@pytest.mark.fmu
def test_an_fmu_whose_binary_does_not_load_is_refused_in_one_line(fmus, tmp_path):
    broken = tmp_path / "broken.fmu"
    with zipfile.ZipFile(fmus["controller"]) as zin, zipfile.ZipFile(broken, "w") as zout:
        for item in zin.infolist():
            data = b"not a library" if item.filename == "binaries/linux64/ImpedanceController.so" \
                else zin.read(item.filename)
            zout.writestr(item, data)
    r = cli("run", "contact", "--plant", str(fmus["plant"]), "--controller", str(broken), cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "fmpy cannot load its binary" in lines[0], r.stderr
