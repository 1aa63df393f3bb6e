"""Runs that tell the truth, as a user runs them (a subprocess): a replacement FMU that does
not fit its role is refused in one line before anything runs."""
import re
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


# --- a run that does not wait on plotting ----------------------------------------------------------
def _fmu_dir(fmus):
    """The session's FMUs as the user's: nothing is built (a build draws the FMUs' icons)."""
    return ["--plant", str(fmus["plant"]), "--controller", str(fmus["controller"])]


@pytest.mark.fmu
def test_run_without_figures_never_imports_matplotlib_and_says_what_its_times_measure(fmus, tmp_path):
    r = subprocess_cli_importtime(tmp_path, "run", "contact", "--duration", "0.5", "--no-figures", *_fmu_dir(fmus))
    assert r.returncode == 0, r.stderr
    assert "matplotlib" not in r.stderr
    assert sorted(p.name for p in (tmp_path / "results").iterdir()) == ["contact.csv", "contact.json"]
    line = next(ln for ln in r.stdout.splitlines() if "wrote" in ln)
    assert re.search(r"time: loop \d+\.\d\d s, whole command \d+\.\d\d s$", line), line
    r = cli("run", "contact", "--duration", "0.5", *_fmu_dir(fmus), cwd=tmp_path)
    assert r.returncode == 0 and (tmp_path / "results" / "contact.png").is_file()


@pytest.mark.fmu
def test_all_without_figures_writes_data_and_a_report_that_says_so(fmus, tmp_path):
    r = subprocess_cli_importtime(tmp_path, "all", "--no-figures", "--no-sensitivity", *_fmu_dir(fmus))
    assert r.returncode == 0, r.stderr[-2000:]
    assert "matplotlib" not in r.stderr
    assert not (tmp_path / "results" / "figures").exists()
    md = (tmp_path / "results" / "report.md").read_text()
    assert "![" not in md and "(Fig. 4: no figure drawn)" in md
    assert "<img" not in (tmp_path / "results" / "report.html").read_text()


def subprocess_cli_importtime(cwd, *args):
    import os
    import subprocess
    import sys
    from test_cli import ROOT
    env = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    return subprocess.run([sys.executable, "-X", "importtime", "-m", "harness", *args], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=600)


# --- one description of the safe state ----------------------------------------------------------------
def _words(text: str) -> str:
    return " ".join(text.split())


@pytest.mark.fmu
def test_the_safe_state_is_described_the_same_everywhere(fmus, tmp_path):
    from harness.paper.safe_state import SAFE_STATE
    from test_cli import ROOT
    assert SAFE_STATE == "both chambers vented (valves at 0 V)"
    # the FMU's own trip message, the run's summary and the exit line
    r = cli("run", "contact", "--duration", "0.3", "--set", "plant.fault_x_spike_time=0.1",
            "--set", "plant.fault_x_spike=0.2", "--no-figures", *_fmu_dir(fmus), cwd=tmp_path)
    assert r.returncode == 3, r.stderr
    assert f"safe state: {SAFE_STATE}" in r.stderr             # the controller's log
    assert "safe state since 0.1" in r.stdout and SAFE_STATE in r.stdout
    # faults.md, the docs
    r = cli("faults", "--duration", "0.2", *_fmu_dir(fmus), cwd=tmp_path)
    faults = (tmp_path / "results" / "faults.md").read_text()
    assert SAFE_STATE in faults and "closed" not in faults
    assert SAFE_STATE in _words((ROOT / "docs" / "fmi-behaviour.md").read_text())
    said = [p for p in (*ROOT.glob("harness/**/*.py"), *ROOT.glob("docs/*.md"), ROOT / "README.md")
            if re.search(r"valves? (then )?closed|safe state[^.]*clos", _words(p.read_text()))]
    assert not said


# --- smaller points -----------------------------------------------------------------------------------
@pytest.mark.parametrize("args, line", [
    (["contac"], "python -m harness: error: 'contac' is not a command; did you mean contact?"),
    (["rn", "contact"], "python -m harness: error: 'rn' is not a command; did you mean run?"),
    (["run", "contac"], "python -m harness run: error: 'contac' is not a scenario; did you mean contact?"),
])
def test_a_misspelt_command_gets_one_line_with_the_nearest_name(tmp_path, args, line):
    r = cli(*args, cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [line]
    assert "usage:" not in r.stderr


@pytest.mark.parametrize("args, hint", [
    (["--step", "0.0007"], "(e.g. --step 0.0005 or --step 0.0008)"),
    (["--step", "0.003"], "(e.g. --step 0.002 or --step 0.004)"),
    (["--step", "0.0013", "--duration", "1"], "(e.g. --step 0.001 or --step 0.002)"),
])
def test_a_step_that_does_not_divide_the_duration_gets_round_steps_near_it(tmp_path, args, hint):
    r = cli("run", "contact", *args, cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert r.stderr.strip().endswith("into whole steps " + hint), r.stderr


@pytest.mark.fmu
def test_settings_titles_and_units_of_a_custom_run(fmus, tmp_path):
    import json
    r = cli("run", "contact", "--duration", "0.2", "--set", "controller.mode=impedance_loadcell", "--m", "2",
            "--b", "900", "--k", "3000", *_fmu_dir(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "controller.mode = impedance_loadcell" in r.stdout
    first = r.stdout.splitlines()[0]
    assert first.startswith("contact: Free motion to contact: ") and "Figs. 6-8" not in first
    svg = (tmp_path / "results" / "contact.svg").read_text()
    assert "Free motion to contact:" in svg and "Figs. 6-8" not in svg
    doc = json.loads((tmp_path / "results" / "contact.json").read_text())
    header = (tmp_path / "results" / "contact.csv").read_text().splitlines()[0].split(",")
    assert list(doc["units"]) == header
    assert doc["units"]["time"] == "s" and doc["units"]["x"] == "m" and doc["units"]["pa"] == "Pa"
    assert doc["units"]["u_valve_a"] == "V" and doc["units"]["xd_dot"] == "m/s"
    # a paper's set keeps its figure reference, and mode 2 reads as its label
    r = cli("run", "contact", "--duration", "0.2", "--m", "2", "--b", "800", "--k", "3200", "--no-figures",
            *_fmu_dir(fmus), cwd=tmp_path)
    assert r.stdout.startswith("contact: Free motion to contact (Figs. 6-8): ")
    r = cli("pressure", "--duration", "0.1", "--set", "controller.mode=2", "--no-figures", *_fmu_dir(fmus),
            cwd=tmp_path)
    assert "settings: controller.mode = pressure" in r.stdout


@pytest.mark.fmu
def test_the_envelope_summary_has_column_headers(fmus, tmp_path):
    pytest.importorskip("dask.distributed")
    r = cli("envelope", "--masses", "0.5", "--stiffnesses", "800", "--centres", "0.075", "--walls", "0.075",
            "--couplings", "gauss-seidel", "--workers", "1", "--duration", "0.3", *_fmu_dir(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.split()[:2] == ["master", "condition"])
    assert "stable cases" in lines[head] and set(lines[head + 1].strip()) <= {"-", " "}
    assert lines[head + 2].split()[:3] == ["gauss-seidel", "free", "motion"]


def test_the_runtime_quotes_the_python_version_whole():
    """A host Python too old is refused with its version number whole, never cut mid-version
    (no older CPython here to load: the messages are checked in the runtime's source)."""
    from test_cli import ROOT
    src = "".join((ROOT / "fmu_src" / "fmi2_runtime" / name).read_text()
                  for name in ("fmi2_python_runtime.c", "fmi2_python_host.c"))
    assert "%.20s" not in src and src.count("python_version()") >= 3
    assert re.search(r'strcspn\(full, " "\)', src)


# --- a sweep's heat map hides no case -----------------------------------------------------------------
@pytest.mark.fmu
def test_a_three_parameter_sweep_draws_one_heat_map_panel_per_further_value(fmus, tmp_path):
    pytest.importorskip("dask.distributed")
    from harness.studies.sweep import read_table
    r = cli("sweep", "--grid", "controller.m=0.5,1", "--grid", "controller.k=800,1600", "--grid",
            "controller.b=200,400", "--duration", "0.3", "--workers", "2", *_fmu_dir(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    rows = read_table(tmp_path / "results" / "sweep" / "sweep.csv")
    assert sorted((r["controller.m"], r["controller.k"], r["controller.b"]) for r in rows) == \
        [(m, k, b) for m in (0.5, 1.0) for k in (800.0, 1600.0) for b in (200.0, 400.0)]
    svg = (tmp_path / "results" / "sweep" / "sweep_heat_map.svg").read_text()
    titles = re.findall(r"<!-- (target damping b = [^>]*?) -->", svg)
    assert titles == ["target damping b = 200 N s/m", "target damping b = 400 N s/m"]
    assert svg.count("<!-- target inertia m (kg) -->") == 2        # two panels, each with its m axis


@pytest.mark.fmu
def test_a_heat_map_of_too_many_panels_is_refused_in_one_line(fmus, tmp_path):
    pytest.importorskip("dask.distributed")
    r = cli("sweep", "--grid", "controller.m=1", "--grid", "controller.k=1600", "--grid",
            "controller.b=" + ",".join(str(100 + 10 * i) for i in range(13)), "--duration", "0.05", "--workers", "2",
            *_fmu_dir(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "heat map" in ln]
    assert lines == ["sweep: no heat map: 13 values of controller.b would make 13 panels (at most 12); "
                     "sweep fewer, or plot the table yourself"]
    assert not (tmp_path / "results" / "sweep" / "sweep_heat_map.svg").exists()
    assert len((tmp_path / "results" / "sweep" / "sweep.csv").read_text().splitlines()) == 14


# --- repeated messages counted, an interrupt told as one ----------------------------------------------
@pytest.mark.fmu
def test_repeated_discards_and_retries_are_summarised(fmus, tmp_path):
    import json
    r = cli("run", "contact", "--set", "plant.moving_mass=1e-3", "--set", "plant.viscous_friction=1e5",
            "--set", "plant.max_internal_steps=5000", "--duration", "0.6", "--retry-discard", "4", "--no-figures",
            *_fmu_dir(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    retries = json.loads((tmp_path / "results" / "contact.json").read_text())["retries"]
    assert len(retries) > 100
    discards = [ln for ln in r.stderr.splitlines() if ln.startswith("plant: discard: ")]
    assert len(discards) == 2 and discards[0].startswith("plant: discard: step from t = ")
    assert discards[1] == (f"plant: discard: the same message {len(retries) - 1} more times but for its numbers, "
                           f"the last at t = {retries[-1]['time']:.6g} s")
    retried = [ln for ln in r.stdout.splitlines() if "retr" in ln]
    assert len(retried) == 2 and retried[0].startswith(
        f"  retried the step at t = {retries[0]['time']:.6g} s with plant in 2 sub-steps")
    assert retried[1].startswith(f"  ... and {len(retries) - 1} more retries: {len(retries)} in all over ")
    assert f"the last at t = {retries[-1]['time']:.6g} s" in retried[1]


@pytest.mark.fmu
def test_ctrl_c_in_a_run_is_told_as_an_interrupt_not_as_an_fmu_fault(fmus, tmp_path):
    import json
    import os
    import signal
    import subprocess
    import sys
    import time
    from test_cli import ROOT
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    child = subprocess.Popen([sys.executable, "-m", "harness", "run", "contact", "--duration", "300", "--no-figures",
                              *_fmu_dir(fmus)], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
    csv = tmp_path / "results" / "contact.csv"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and not (csv.is_file() and csv.stat().st_size > 200_000):
            time.sleep(0.05)
        child.send_signal(signal.SIGINT)
        out, err = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            child.kill()
    assert child.returncode == 130, err
    lines = [ln for ln in err.splitlines() if not ln.startswith("reusing")]
    assert lines and all("error" not in ln and "Traceback" not in ln for ln in lines), err
    assert lines[-1].startswith("python -m harness run: stopped by SIGINT, the run was interrupted (not an FMU's "
                                "fault); wrote results/contact.csv (")
    assert json.loads((tmp_path / "results" / "contact.json").read_text())["complete"] is False
