"""The command line, run as a user runs it (a subprocess): commands with their own options,
any declared parameter by --set, input checked before anything is built, FMUs reused and
never overwritten, outputs that name what was run, trips reported in the exit code."""
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES

ROOT = Path(__file__).resolve().parents[1]


def cli(*args, cwd, env=None, timeout=300):
    e = {**os.environ, "PYTHONPATH": str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", "")}
    e.update(env or {})
    return subprocess.run([sys.executable, "-m", "harness", *args], cwd=cwd, env=e, capture_output=True,
                          text=True, timeout=timeout)


def user_fmus(fmus):
    return ["--plant", str(fmus["plant"]), "--controller", str(fmus["controller"])]


# --- commands, options, help ---------------------------------------------------------------------
def test_version_and_per_command_help_with_defaults(tmp_path):
    r = cli("--version", cwd=tmp_path)
    assert r.returncode == 0 and r.stdout.strip().startswith("python -m harness 0.")
    r = cli("run", "--help", cwd=tmp_path)
    assert r.returncode == 0 and "(default: 0.001)" in r.stdout and "--set FMU.NAME=VALUE" in r.stdout
    assert "--reps" not in r.stdout                        # bench's option is not run's


@pytest.mark.parametrize("args, option", [
    (["ssp", "--m", "2", "--k", "99"], "--m 2 --k 99"),
    (["faults", "--m", "2"], "--m 2"),
    (["build", "--reps", "3", "--paper-line"], "--reps 3 --paper-line"),
])
def test_an_option_the_command_does_not_use_is_an_error(tmp_path, args, option):
    r = cli(*args, cwd=tmp_path)
    assert r.returncode == 2
    assert f"{option}: not an option of {args[0]}" in r.stderr
    assert not (tmp_path / "build").exists() and not (tmp_path / "results").exists()


def test_params_lists_name_unit_range_default_and_description(tmp_path):
    r = cli("params", "controller", cwd=tmp_path)
    assert r.returncode == 0
    line = next(row for row in r.stdout.splitlines() if row.split()[:1] == ["psum"])
    from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    assert "Pa" in line and CONTROLLER_VARIABLES["psum"].range_text() in line and "400000" in line
    assert "Sum of the chamber pressure" in line
    assert "plant parameters" not in r.stdout
    assert "p_supply" in cli("params", "plant", cwd=tmp_path).stdout


# --- input checked first: one line, exit 2, nothing built -----------------------------------------
@pytest.mark.parametrize("args, words", [
    (["run", "contact", "--step", "0"], ["--step 0", "> 0"]),
    (["run", "contact", "--step", "0.003"], ["--step 0.003", "divide the duration 4 s"]),
    (["run", "contact", "--duration", "-1"], ["--duration -1", "> 0"]),
    (["run", "contact", "--wall-position", "0.01"], ["0.01 m", "(0.02, 0.15]"]),
    (["run", "contact", "--wall-position", "0.2"], ["0.2 m", "(0.02, 0.15]"]),
    (["run", "contact", "--set", "controller.k=-1"], ["controller.k=-1", "outside the allowed range [0, 1e+07] N/m"]),
    (["run", "contact", "--set", "plant.p_suply=5e5"], ["plant.p_suply", "did you mean plant.p_supply"]),
    (["run", "contact", "--set", "plant.area_a=1"], ["area_a", "not a parameter"]),
    (["run", "contact", "--set", "controller.psum"], ["FMU.NAME=VALUE"]),
    (["run", "contact", "--set", "reference.amplitude=0.01"], ["reference.amplitude", "reference.x_start"]),
    (["pressure", "--m", "2"], ["--m", "pressure mode"]),
    (["run", "freespace", "--wall-position", "0.1"], ["--wall-position", "no wall"]),
    (["run", "contact", "--out", "README"], ["--out README", "is a file"]),
    (["sweep", "--grid", "controller.m=abc"], ["--grid controller.m=abc", "not a number",
                                                CONTROLLER_VARIABLES["m"].range_text() + " kg"]),
    (["sweep", "--random", "plant.moving_mass=1.0"], ["--random", "LOW:HIGH"]),
    (["sweep", "--grid", "controller.mm=1,2"], ["controller.mm", "did you mean controller.m"]),
    (["envelope", "--masses", "1,x"], ["--masses", "numbers"]),
    (["envelope", "--walls", "0.149"], ["--walls 0.149", "positions lie in"]),
])
def test_bad_input_gets_one_line_and_exit_code_2_before_any_build(tmp_path, args, words):
    (tmp_path / "README").write_text("a file")
    r = cli(*args, cwd=tmp_path)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    for w in words:
        assert w in lines[0], lines[0]
    assert not (tmp_path / "build").exists()               # nothing was built


def test_a_misspelt_setting_in_a_sweep_is_refused_before_dask_starts(tmp_path):
    r = cli("sweep", "--set", "controller.mas_est=1", cwd=tmp_path)
    assert r.returncode == 2 and "did you mean controller.mass_est" in r.stderr


def test_sweep_without_dask_says_which_install_line_fixes_it(tmp_path):
    stub = tmp_path / "stub" / "dask"
    stub.mkdir(parents=True)
    (stub / "__init__.py").write_text("raise ImportError('no dask here')\n")
    r = cli("sweep", "--grid", "controller.m=1,2", cwd=tmp_path,
            env={"PYTHONPATH": f"{tmp_path / 'stub'}{os.pathsep}{ROOT}"})
    assert r.returncode == 4 and 'pip install ".[sweep]"' in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "build").exists()


def test_bench_needs_no_test_suite(tmp_path):
    code = ("import sys, harness.bench.bench, harness.bench.reference_solver\n"
            "assert not [m for m in sys.modules if m.startswith(('test_', 'conftest', 'reference_solver'))]\n"
            "assert all('tests' not in Path(p).parts[-1:] for p in sys.path)\n")
    r = subprocess.run([sys.executable, "-c", "from pathlib import Path\n" + code], cwd=tmp_path,
                       env={**os.environ, "PYTHONPATH": str(ROOT)}, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


# --- FMUs: reused, the user's run, nothing of the user's overwritten ------------------------------
def test_a_users_file_in_the_fmu_folder_is_not_overwritten(tmp_path):
    fmu_dir = tmp_path / "fmus"
    fmu_dir.mkdir()
    mine = fmu_dir / "PneumaticPlant.fmu"
    mine.write_bytes(b"my own plant")
    r = cli("run", "contact", "--duration", "0.1", "--fmu-dir", str(fmu_dir), cwd=tmp_path)
    assert r.returncode == 2 and "not overwritten" in r.stderr
    assert mine.read_bytes() == b"my own plant"


@pytest.mark.fmu
def test_fmus_are_built_once_and_reused_while_the_sources_are_unchanged(tmp_path):
    fmu_dir = tmp_path / "fmus"
    assert cli("build", "--fmu-dir", str(fmu_dir), cwd=tmp_path).returncode == 0
    stamp = {p.name: p.stat().st_mtime_ns for p in fmu_dir.glob("*.fmu")}
    assert len(stamp) == 3
    r = cli("run", "pressure", "--duration", "0.05", "--fmu-dir", str(fmu_dir), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "reusing the Python FMUs" in r.stderr
    assert {p.name: p.stat().st_mtime_ns for p in fmu_dir.glob("*.fmu")} == stamp


# --- runs: settings used, windows from the run, failures and trips -----------------------------------
@pytest.mark.fmu
def test_a_run_with_set_names_the_settings_used_and_takes_its_window_from_the_run(fmus, tmp_path):
    r = cli("run", "contact", "--duration", "1.5", "--wall-position", "0.04", "--set", "controller.psum=5e5",
            *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "wall at 40.0 mm" in r.stdout and "Psum = 500 kPa" in r.stdout
    assert str(fmus["plant"]) in r.stdout                   # the user's FMUs ran
    assert not (tmp_path / "build").exists()                # and nothing was built
    doc = json.loads((tmp_path / "results" / "contact.json").read_text())
    assert doc["scenario_settings"]["plant.wall_position"] == 0.04
    assert doc["scenario_settings"]["controller.psum"] == 5e5
    plant = doc["settings"]["parameters"]["plant"]          # what the master set: the start follows Psum
    assert plant["pa0"] + plant["pb0"] == pytest.approx(5e5) and plant["wall_position"] == 0.04
    s = doc["summary"]
    # the wall at 40 mm is met during the ramp (from 20 mm at 30 mm/s after 0.5 s): the tracking
    # window ends at the first contact, not at a fixed time
    assert 0.5 + 0.019 / 0.03 < s["contact_time_s"] < 0.5 + 0.021 / 0.03
    assert s["tracking_window_s"][1] == s["contact_time_s"]
    assert s["tracking_rms_m"] < 1e-3
    # the run ends at 1.5 s, before the ramp does (1.83 s): no steady values, and it says so
    assert s["steady_window_s"] is None and s["steady_contact_force_N"] is None and s["settling_time_s"] is None
    assert "steady contact force" in r.stdout and "none" in r.stdout.split("steady contact force", 1)[1].splitlines()[0]
    assert (tmp_path / "results" / "contact.png").stat().st_size > 1000


@pytest.mark.fmu
def test_a_failed_run_exits_1_and_leaves_no_stale_figure(fmus, tmp_path):
    out = tmp_path / "results"
    out.mkdir()
    for ext in (".png", ".svg"):
        (out / f"contact{ext}").write_bytes(b"figure of an earlier run")
    r = cli("run", "contact", "--duration", "0.2", "--set", "plant.max_internal_steps=1", *user_fmus(fmus),
            cwd=tmp_path)
    assert r.returncode == 1
    assert "run failed" in r.stderr and "Traceback" not in r.stderr
    assert "plant: discard:" in r.stderr                    # the FMU's message, streamed as it came
    assert not (out / "contact.png").exists() and not (out / "contact.svg").exists()
    assert json.loads((out / "contact.json").read_text())["summary"]["completed"] is False


@pytest.mark.fmu
def test_a_trip_to_the_safe_state_is_reported_and_exits_3(fmus, tmp_path):
    # a position reading 200 mm too far at 0.1 s is beyond the stroke: the monitor trips
    r = cli("run", "contact", "--duration", "0.3", "--set", "plant.fault_x_spike_time=0.1",
            "--set", "plant.fault_x_spike=0.2", *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode == 3, r.stderr
    assert "controller: warning:" in r.stderr               # the controller's own message
    assert "safe state at t = 0.1" in r.stderr
    s = json.loads((tmp_path / "results" / "contact.json").read_text())["summary"]
    assert s["fault_code"] == 2 and 0.1 <= s["trip_time_s"] <= 0.102


@pytest.mark.fmu
def test_a_settled_contact_run_is_stable_and_exits_0(fmus, tmp_path):
    r = cli("run", "contact", *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "stable: true" in r.stdout and "unstable" not in r.stderr
    s = json.loads((tmp_path / "results" / "contact.json").read_text())["summary"]
    assert s["stable"] is True and s["instability"] == ""
    a, b = s["steady_window_s"]
    assert b == s["simulated_s"] and a >= 0.5 + 0.040 / 0.030              # after the ramp has ended
    assert s["steady_contact_force_N"] > 0 and s["settling_time_s"] >= 0
    assert s["steady_force_error_N"] == pytest.approx(s["steady_contact_force_N"] - s["target_contact_force_N"])
    assert s["target_contact_force_N"] < s["k_times_dx_N"]                 # the 3e5 N/m wall in series
    assert s["valve_hf_rms_V"] >= 0 and 0 <= s["valve_at_limit_fraction"] < 1


@pytest.mark.fmu
def test_an_unstable_run_says_why_in_one_line_has_no_steady_values_and_exits_5(fmus, tmp_path):
    # the paper's law (20) applied directly on the Fig. 8 set oscillates (docs/modelling.md);
    # with the monitor off the run goes on to the end instead of venting
    r = cli("run", "contact", "--set", "controller.reference_model=false", "--m", "2", "--b", "800", "--k", "3200",
            "--set", "controller.monitor_on=false", *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode == 5, r.stdout + r.stderr
    lines = [line for line in r.stderr.splitlines() if "unstable" in line]
    assert len(lines) == 1 and lines[0].startswith("contact: unstable: ") and "Traceback" not in r.stderr
    s = json.loads((tmp_path / "results" / "contact.json").read_text())["summary"]
    assert s["stable"] is False and s["instability"] and s["instability"] in lines[0]
    for key in ("settling_time_s", "steady_contact_force_N", "steady_actuator_force_N", "steady_force_error_N",
                "steady_window_s"):
        assert s.get(key) is None, key
    assert "stable: false" in r.stdout
    for label in ("settles within", "steady contact force "):       # printed, and empty
        line = next(line for line in r.stdout.splitlines() if label in line)
        assert line.split()[-1] == "none", line


@pytest.mark.fmu
def test_faults_show_progress_and_expect_their_trips(fmus, tmp_path):
    r = cli("faults", "--duration", "0.2", *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "faults 8/8" in r.stderr and "faults 1/8" in r.stderr
    assert (tmp_path / "results" / "faults.md").is_file()


@pytest.mark.fmu
def test_a_sweep_with_a_tripped_case_says_so_and_exits_non_zero(fmus, tmp_path):
    pytest.importorskip("dask.distributed")
    r = cli("sweep", "--grid", "plant.fault_x_spike_time=0.1,1e9", "--set", "plant.fault_x_spike=0.2",
            "--duration", "0.3", "--workers", "1", *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode == 3, r.stdout + r.stderr
    assert "0 failed, 1 with a monitor trip" in r.stdout
    assert "sweep 2/2" in r.stderr
    header = (tmp_path / "results" / "sweep" / "sweep.csv").read_text().splitlines()[0].split(",")
    assert {"fault_code", "trip_time_s"} <= set(header)


@pytest.mark.fmu
def test_the_envelope_command_on_a_small_grid(fmus, tmp_path):
    pytest.importorskip("dask.distributed")
    from harness.studies.sweep import read_table
    r = cli("envelope", "--masses", "0.5", "--stiffnesses", "800", "--centres", "0.075", "--walls", "0.075",
            "--couplings", "gauss-seidel", "--workers", "1", "--wall-stiffnesses", "base", "--frictions", "base",
            "--noise", "base", *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = read_table(tmp_path / "results" / "envelope" / "envelope.csv")
    assert len(rows) == 2 and {r["envelope.contact"] for r in rows} == {0.0, 1.0}
    for row in rows:                      # every row says whether and why, with its fault columns
        assert row["stable"] in (0.0, 1.0) and row["fault_code"] in (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
        no_reason = row["reason"] != row["reason"]          # an empty cell reads as NaN
        assert (row["stable"] == 1.0) == no_reason
    assert (tmp_path / "results" / "envelope" / "envelope.png").stat().st_size > 1000


def test_the_envelope_runs_along_wall_stiffness_friction_and_noise(fmus, tmp_path):
    """Each further axis sets what it names on every case of the grid, and the command prints
    a line per value of each axis."""
    pytest.importorskip("dask.distributed")
    from harness.studies.sweep import read_table
    r = cli("envelope", "--masses", "1", "--stiffnesses", "1600", "--centres", "0.075", "--walls", "0.075",
            "--couplings", "gauss-seidel", "--workers", "1", "--duration", "0.4", "--wall-stiffnesses", "1e3,1e7",
            "--frictions", "0/1,2", "--noise", "on", *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    rows = read_table(tmp_path / "results" / "envelope" / "envelope.csv")
    free = [row for row in rows if row["envelope.contact"] == 0.0]
    walls = [row for row in rows if row["envelope.contact"] == 1.0]
    assert len(free) == 2 and len(walls) == 4
    assert sorted({row["plant.wall_stiffness"] for row in walls}) == [1e3, 1e7]
    for row in rows:
        assert row["envelope.noise"] == 1.0
        assert str(row["plant.noise_on"]) == str(row["plant.quantization_on"]) == "True"   # booleans as written
        scale, told = row["envelope.friction"], row["envelope.friction_estimate"]
        assert (scale, told) in ((0.0, 1.0), (2.0, 2.0))
        default = PLANT_VARIABLES["coulomb_friction_neg"].start
        assert row["plant.coulomb_friction_neg"] == default * scale and row["controller.fc_neg_est"] == default * told
    for axis, value in (("wall stiffness (N/m)", "1000"), ("wall stiffness (N/m)", "1e+07"),
                        ("plant / compensation", "0 / 1"), ("plant / compensation", "2 / 2"),
                        ("sensor noise and quantisation", "on")):
        assert re.search(re.escape(axis) + r"\s+" + re.escape(value) + r"\s", r.stdout), (axis, value, r.stdout)


def test_an_envelope_axis_and_a_set_of_the_same_setting_conflict(tmp_path):
    r = cli("envelope", "--set", "plant.wall_stiffness=1e5", cwd=tmp_path)
    assert r.returncode == 2 and "--wall-stiffnesses" in r.stderr and "base" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = cli("envelope", "--frictions", "1/x", cwd=tmp_path)
    assert r.returncode == 2 and "--frictions" in r.stderr and len(r.stderr.strip().splitlines()) == 1


@pytest.mark.fmu
def test_a_sine_that_meets_a_wall_before_its_start_transient_ends_has_no_tracking_window(fmus, tmp_path):
    """Never a reversed window: contact (0.55 s) comes before the start transient is over."""
    r = cli("run", "freespace", "--set", "plant.wall_on=true", "--wall-position", "0.1", "--wall-stiffness", "1e5",
            "--no-figures", *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode in (0, 5), r.stderr
    s = json.loads((tmp_path / "results" / "freespace.json").read_text())["summary"]
    assert s["tracking_window_s"] is None and s["tracking_rms_m"] is None
    assert s["contact_time_s"] < s["tracking_from_s"]
    assert "no tracking window: first contact at" in r.stdout


def test_a_reference_outside_the_stroke_is_refused_in_one_line(tmp_path):
    r = cli("run", "freespace", "--set", "reference.amplitude=0.2", cwd=tmp_path)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert "reference" in r.stderr and "outside the stroke [0, 150] mm" in r.stderr


@pytest.mark.fmu
def test_a_wall_the_reference_never_reaches_is_warned_and_its_contact_figures_are_null(fmus, tmp_path):
    r = cli("run", "contact", "--wall-position", "0.08", "--wall-stiffness", "1e5", "--duration", "2.5",
            "--no-figures", *user_fmus(fmus), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "warning: the reference reaches at most 60 mm and never the wall at 80 mm" in r.stderr
    s = json.loads((tmp_path / "results" / "contact.json").read_text())["summary"]
    for key in ("peak_contact_force_N", "k_times_dx_N", "target_contact_force_N", "contact_time_s"):
        assert s[key] is None, key
    assert re.search(r"peak contact force\s+none", r.stdout)


@pytest.mark.fmu
def test_a_controller_whose_supply_differs_from_the_plants_is_warned(fmus, tmp_path):
    r = cli("run", "contact", "--set", "plant.p_supply=4e5", "--duration", "0.2", "--no-figures",
            *user_fmus(fmus), cwd=tmp_path)
    lines = [line for line in r.stderr.splitlines() if "warning: controller.p_supply" in line]
    assert len(lines) == 1 and "differs from plant.p_supply = 400000 Pa" in lines[0], r.stderr
