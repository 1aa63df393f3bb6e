"""The standalone C FMUs (``fmu_build.standalone``: no Python inside) against the Python FMUs
they mirror, under the fmpy master: every recorded column equal bit for bit, in the paper's
scenarios, both couplings, with and without the computational delay, with sensor noise and
quantisation (the C plant draws CPython's random numbers), in a monitor trip, in the C and
the Python stepping loop, and with one role C and the other Python.  Then the command line:
``--fmus c`` runs them and ``build`` builds both kinds.  Skipped where no C compiler is."""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fmu_build.standalone import kind_of
from harness.cosim.master import run
from harness.paper.experiment import setup_for
from harness.paper.faults import FAULTS
from harness.paper.scenarios import CONTACT, FREESPACE, PAPER_SETS, PRESSURE

pytestmark = pytest.mark.fmu

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = {"fig4_pressure": PRESSURE, "fig5_freespace": FREESPACE,
             **{f"{fig}_contact": CONTACT.with_impedance(**PAPER_SETS[fig]) for fig in ("fig6", "fig7", "fig8")}}
DURATION = {"fig4_pressure": 1.0, "fig5_freespace": 1.0, "fig6_contact": 2.0, "fig7_contact": 2.0,
            "fig8_contact": 2.0}
"""The contact runs reach the wall (at 1.7 s)."""
NOISE = {"noise_on": True, "quantization_on": True}


def _run(scenario, fmus, duration, plant=None, controller=None, **kw):
    res = run(setup_for(scenario, fmus, duration=duration, plant=plant, controller=controller, **kw))
    assert res.error is None, res.error
    return res


def _same(a, b):
    assert np.array_equal(a.time, b.time)
    assert sorted(a.columns) == sorted(b.columns)
    different = [n for n in a.columns if not np.array_equal(a[n], b[n], equal_nan=True)]
    assert not different, f"columns that differ: {different}"


def test_the_c_fmus_are_the_c_kind_and_the_python_ones_not(fmus, c_fmus):
    assert {kind_of(p) for p in c_fmus.values()} == {"c"}
    assert {kind_of(p) for p in fmus.values()} == {"python"}
    assert {Path(p).name for p in c_fmus.values()} == {Path(p).name for p in fmus.values()}


@pytest.mark.parametrize("name", list(SCENARIOS))
def test_each_paper_scenario_is_bit_for_bit_the_python_fmus(fmus, c_fmus, name):
    py = _run(SCENARIOS[name], fmus, DURATION[name])
    c = _run(SCENARIOS[name], c_fmus, DURATION[name])
    if name.endswith("contact"):
        assert py["f_contact"].max() > 1.0           # the run does reach the wall
    _same(py, c)


@pytest.mark.parametrize("coupling", ["gauss-seidel", "jacobi"])
@pytest.mark.parametrize("delay", [True, False], ids=["delay", "no_delay"])
@pytest.mark.parametrize("noise", [False, True], ids=["clean", "noise"])
def test_couplings_delay_and_noise_are_bit_for_bit(fmus, c_fmus, coupling, delay, noise):
    kw = dict(plant=NOISE if noise else None, controller={"computational_delay": delay}, coupling=coupling)
    py = _run(CONTACT, fmus, 1.8, **kw)
    c = _run(CONTACT, c_fmus, 1.8, **kw)
    _same(py, c)
    if noise:                                        # the noise is in the run
        clean = _run(CONTACT, c_fmus, 1.8, controller={"computational_delay": delay}, coupling=coupling)
        assert not np.array_equal(clean["x_meas"], c["x_meas"])


@pytest.mark.parametrize("loop", ["c", "python"])
def test_the_c_and_the_python_stepping_loop(fmus, c_fmus, loop):
    py = _run(CONTACT, fmus, 1.0, loop=loop)
    c = _run(CONTACT, c_fmus, 1.0, loop=loop)
    _same(py, c)


def test_a_monitor_trip_is_the_same_trip(fmus, c_fmus):
    fault = next(f for f in FAULTS if f.name == "supply_lost")            # lost at 2.5 s, trips after
    py = _run(CONTACT, fmus, 2.8, plant=fault.plant, controller=fault.controller or None)
    c = _run(CONTACT, c_fmus, 2.8, plant=fault.plant, controller=fault.controller or None)
    assert py["fault"].max() > 0                     # the monitor does trip
    _same(py, c)


@pytest.mark.parametrize("c_role", ["controller", "plant"])
def test_one_role_c_the_other_python(fmus, c_fmus, c_role):
    mixed = {**fmus, c_role: c_fmus[c_role]}
    py = _run(CONTACT, fmus, 1.8, plant=NOISE)
    _same(py, _run(CONTACT, mixed, 1.8, plant=NOISE))


# --- the command line ----------------------------------------------------------------------

def _harness(*args, cwd):
    return subprocess.run([sys.executable, "-m", "harness", *args], cwd=cwd, capture_output=True, text=True,
                          timeout=600)


def _seeded(fmu_dir: Path, fmus: dict, c_fmus: dict) -> Path:
    """``fmu_dir`` holding the session's builds of both kinds with their manifests, as
    ``python -m harness build`` leaves it, so that the command line reuses them."""
    import shutil
    from fmu_build import manifest, standalone
    for folder, built, digest in ((fmu_dir, fmus, manifest.sources_digest()),
                                  (fmu_dir / "c", c_fmus, standalone.sources_digest())):
        folder.mkdir(parents=True)
        files = {}
        for path in built.values():
            shutil.copy(path, folder)
            files[Path(path).name] = manifest._file_sha(folder / Path(path).name)
        (folder / manifest.MANIFEST).write_text(json.dumps({"digest": digest, "files": files}))
    return fmu_dir


def test_the_command_line_runs_the_c_fmus_and_they_write_the_python_fmus_csv(tmp_path, fmus, c_fmus):
    fmu_dir = _seeded(tmp_path / "fmus", fmus, c_fmus)
    out = {}
    for kind in ("c", "python"):
        done = _harness("run", "contact", "--fmus", kind, "--duration", "0.5", "--no-figures",
                        "--out", str(tmp_path / kind), "--fmu-dir", str(fmu_dir), cwd=ROOT)
        assert done.returncode == 0, done.stderr[-2000:]
        assert f"FMUs ({kind})" in done.stdout
        out[kind] = tmp_path / kind / "contact.csv"
        doc = json.loads((tmp_path / kind / "contact.json").read_text())
        assert doc["fmu_kinds"] == {"plant": kind, "controller": kind}
    assert "standalone C FMUs in" in _harness("run", "contact", "--fmus", "c", "--duration", "0.01",
                                              "--no-figures", "--out", str(tmp_path / "again"),
                                              "--fmu-dir", str(fmu_dir), cwd=ROOT).stderr
    assert out["c"].read_bytes() == out["python"].read_bytes()
    assert (fmu_dir / "c" / "built-from.json").is_file()


def test_build_builds_both_kinds(tmp_path, c_fmus):
    done = _harness("build", "--fmu-dir", str(tmp_path / "fmus"), cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    lines = done.stdout.splitlines()
    for role in ("plant", "controller", "reference"):
        assert any(line.startswith(f"built Python {role} FMU:") for line in lines), done.stdout
        assert any(line.startswith(f"built standalone C {role} FMU:") for line in lines), done.stdout
    assert {kind_of(p) for p in (tmp_path / "fmus" / "c").glob("*.fmu")} == {"c"}


def test_the_c_fmus_are_reused_until_their_c_or_declarations_change(tmp_path, monkeypatch):
    from fmu_build import standalone
    from fmu_build.manifest import ForeignFileError
    calls = []

    def fake_build(dest, roles, win64=True):
        calls.append(dest)
        out = {}
        for role, path in standalone.fmu_paths(dest, roles).items():
            Path(dest).mkdir(parents=True, exist_ok=True)
            path.write_bytes(f"{role} {len(calls)}".encode())
            out[role] = path
        return out
    monkeypatch.setattr(standalone, "build_native", fake_build)
    dest = tmp_path / "c"
    _, built = standalone.current_standalone_fmus(dest)
    assert built and len(calls) == 1
    _, built = standalone.current_standalone_fmus(dest)
    assert not built and len(calls) == 1            # unchanged: reused
    monkeypatch.setattr(standalone, "sources_digest", lambda *a, **k: "changed")
    _, built = standalone.current_standalone_fmus(dest)
    assert built and len(calls) == 2                # what they are built from changed: rebuilt
    (dest / "PneumaticPlant.fmu").write_bytes(b"a user's file")
    with pytest.raises(ForeignFileError, match="PneumaticPlant.fmu"):
        standalone.current_standalone_fmus(dest, rebuild=True)


def test_the_c_digest_follows_the_declarations():
    from fmu_build import standalone
    before = standalone.sources_digest()
    var = standalone.MODELS["controller"].declarations["m"]
    for field, value in (("description", var.description + " (changed)"), ("start", var.start * 2)):
        old = getattr(var, field)
        object.__setattr__(var, field, value)          # the declarations are frozen
        try:
            assert standalone.sources_digest() != before, field
        finally:
            object.__setattr__(var, field, old)
    assert standalone.sources_digest() == before


def test_without_a_c_compiler_the_python_fmus_build_and_the_c_kind_is_skipped_in_one_line(tmp_path):
    import os
    env = {k: v for k, v in os.environ.items() if k != "CC"}
    env["PATH"] = str(tmp_path / "empty")            # no cc, no gcc
    done = subprocess.run([sys.executable, "-m", "harness", "build", "--fmu-dir", str(tmp_path / "fmus")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    skipped = [line for line in done.stdout.splitlines() if "standalone C" in line]
    assert len(skipped) == 1 and skipped[0].startswith("skipped the standalone C FMUs"), done.stdout
    assert {kind_of(p) for p in (tmp_path / "fmus").glob("*.fmu")} == {"python"}
    assert not list((tmp_path / "fmus").glob("c/*.fmu"))
    done = subprocess.run([sys.executable, "-m", "harness", "run", "contact", "--fmus", "c", "--duration", "0.1",
                           "--no-figures", "--out", str(tmp_path / "out"), "--fmu-dir", str(tmp_path / "fmus")],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 4, done.stderr[-2000:]            # EXIT_MISSING
    assert "need a C compiler" in done.stderr and "--fmus python" in done.stderr
