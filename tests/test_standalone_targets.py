"""The standalone FMUs (C, no Python inside: fmu_src/fmi2_native) on their other targets:

- Windows: the win64 DLLs of the plant and the controller, coupled by a C master
  (tests/c_host/fmi2_c_loop.c built with mingw-w64) under wine with no Python anywhere, run
  the Fig. 7 contact experiment as the linux64 binaries do under the same master built with
  gcc, to the bound stated in the test; the maths functions of the two C libraries
  (mingw-w64's libmingwex, glibc's libm) are compared one by one over the model's arguments;
- the DLLs import nothing beyond KERNEL32.dll and the C runtime (msvcrt.dll);
- each FMU rebuilt from its sources/ alone (gcc for linux64, mingw-w64 for win64) gives the
  shipped FMU's results, and sources/buildDescription.xml names exactly the C files there.

Rebuilding an FMU from its sources (what a user types; ``-fno-builtin -ffp-contract=off``
keep every libm call and every rounding as the shipped binary has them):

    unzip PneumaticPlant.fmu -d PneumaticPlant
    cd PneumaticPlant
    gcc -shared -fPIC -O2 -fno-builtin -ffp-contract=off sources/*.c \\
        -o binaries/linux64/PneumaticPlant.so -lm
    x86_64-w64-mingw32-gcc -shared -O2 -fno-builtin -ffp-contract=off -static-libgcc \\
        sources/*.c -o binaries/win64/PneumaticPlant.dll
    zip -r ../PneumaticPlant-rebuilt.fmu .
"""
from __future__ import annotations

import os
import shutil
import struct
import subprocess
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
LOOP = HERE / "c_host" / "fmi2_c_loop.c"
FMI2_HEADERS = ROOT / "fmu_src" / "fmi2_native"
MINGW = "x86_64-w64-mingw32-gcc"
OBJDUMP = "x86_64-w64-mingw32-objdump"
GCC = shutil.which("gcc") or shutil.which("cc")
IDENT = {"plant": "PneumaticPlant", "controller": "ImpedanceController", "reference": "ReferenceTrajectory"}
RECORD = ("x", "v", "pa", "pb", "spool_a", "spool_b", "f_contact", "mdot_a")
"""Plant outputs the C master prints every step (x first)."""
WIN64_BOUND = {"x": 2e-11, "v": 2e-8, "pa": 5e-4, "pb": 5e-4, "spool_a": 1e-8, "spool_b": 1e-8, "f_contact": 7e-6,
               "mdot_a": 2e-11}
"""Largest |win64 - linux64| of the C FMUs' Fig. 7 run per RECORD column (SI units): ten times
what was measured (mingw-w64 gcc 12, wine 8.0, glibc 2.36): x 2.3e-12 m, v 1.9e-9 m/s, pa and
pb 4.9e-5 Pa (2.4e-10 relative), spool_a 7.5e-10, spool_b 1.1e-9, f_contact 7.0e-7 N, mdot_a
2.3e-12 kg/s."""
LINUX_FLAGS = ("-shared", "-fPIC", "-O2", "-fno-builtin", "-ffp-contract=off")
WIN_FLAGS = ("-shared", "-O2", "-fno-builtin", "-ffp-contract=off", "-static-libgcc")
"""What a user types to rebuild an FMU from its sources/ (the module's docstring)."""

need_gcc = pytest.mark.skipif(not GCC, reason="no gcc (or cc) on PATH")
UNDER_CI = bool(os.environ.get("CI"))
"""CI installs mingw-w64 and wine (.ci/run): there a missing tool fails these tests instead of
skipping them."""


def _needs(tool: str, reason: str):
    if UNDER_CI:
        return pytest.mark.skipif(False, reason="")
    return pytest.mark.skipif(not shutil.which(tool), reason=reason)


need_mingw = _needs(MINGW, f"no {MINGW} on PATH")
need_wine = _needs("wine", "no wine on PATH")
need_objdump = _needs(OBJDUMP, f"no {OBJDUMP} on PATH")


def _run(cmd, timeout=300, **kw):
    done = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=timeout, **kw)
    assert done.returncode == 0, (cmd, done.returncode, done.stdout[-3000:], done.stderr[-3000:])
    return done


# --- the FMUs and their pieces ------------------------------------------------------------
@pytest.fixture(scope="module")
def native(tmp_path_factory):
    """{role: path} of the standalone FMUs, built once for this module (with win64 where
    mingw-w64 is on PATH)."""
    if not GCC:
        pytest.skip("no gcc (or cc) on PATH: no standalone FMUs")
    from fmu_build.standalone import build_native
    return build_native(tmp_path_factory.mktemp("standalone"), roles=("controller", "plant", "reference"))


class Unpacked:
    """An FMU unpacked into a folder: its library per platform, GUID, value references."""

    def __init__(self, fmu: Path, folder: Path):
        with zipfile.ZipFile(fmu) as z:
            z.extractall(folder)
        self.folder = folder
        root = ET.parse(folder / "modelDescription.xml").getroot()
        self.guid = root.get("guid")
        self.ident = root.find("CoSimulation").get("modelIdentifier")
        self.vr = {v.get("name"): int(v.get("valueReference")) for v in root.iter("ScalarVariable")}
        self.type = {v.get("name"): v[0].tag for v in root.iter("ScalarVariable")}

    def library(self, platform: str) -> Path:
        return self.folder / "binaries" / platform / (self.ident + (".so" if platform == "linux64" else ".dll"))


def _unpack(fmus: dict, folder: Path) -> dict:
    return {role: Unpacked(fmus[role], folder / role) for role in ("plant", "controller")}


def loop_arguments(units: dict, steps: int) -> list:
    """fmi2_c_loop's arguments after the libraries: the Fig. 7 contact experiment
    (harness/paper/scenarios.py CONTACT: its plant and controller parameters, set in
    initialization mode, and its ramp-and-hold reference, with the constant pressure
    demands of ScenarioSource), the closed loop's wiring, the RECORD outputs."""
    from harness.paper.scenarios import CONTACT
    from harness.paper.wiring import CLOSED_LOOP
    p, c = units["plant"], units["controller"]
    ref = CONTACT.reference
    links = [f"pc:{p.vr[x.src_var]}:{c.vr[x.dst_var]}" for x in CLOSED_LOOP if x.src == "plant"]
    links += [f"cp:{c.vr[x.src_var]}:{p.vr[x.dst_var]}" for x in CLOSED_LOOP if x.src == "controller"]
    links += [f"c={c.vr['pa_demand']}:200000.0", f"c={c.vr['pb_demand']}:200000.0",
              f"r={c.vr['xd']}:{c.vr['xd_dot']}:{c.vr['xd_ddot']}:{ref.start!r}:{ref.end!r}:{ref.speed!r}:"
              f"{ref.t_start!r}"]
    for fmu, unit, values in (("p", p, CONTACT.plant_parameters()), ("c", c, CONTACT.controller_parameters())):
        for name, value in values.items():
            kind = {"Real": "r", "Boolean": "b", "Integer": "i"}[unit.type[name]]
            links.append(f"{fmu}{kind}={unit.vr[name]}:{float(value)!r}")
    return [str(steps), "0.001", ",".join(str(p.vr[n]) for n in RECORD), *links]


def parse_rows(stdout: str) -> np.ndarray:
    lines = stdout.replace("\r", "").splitlines()
    assert lines and lines[-1] == "done", stdout[-2000:]
    rows = [[float(v) for v in line.split()] for line in lines[:-1] if not line.startswith("log")]
    return np.array(rows)


@pytest.fixture(scope="module")
def hosts(tmp_path_factory):
    """The C master built for Linux (gcc, dlopen) and, with mingw-w64, for Windows."""
    folder = tmp_path_factory.mktemp("c_loop")
    out = {}
    if GCC:
        out["linux64"] = folder / "fmi2_c_loop"
        _run([GCC, "-O1", "-std=c99", f"-I{FMI2_HEADERS}", LOOP, "-o", out["linux64"], "-ldl"])
    if shutil.which(MINGW):
        out["win64"] = folder / "fmi2_c_loop.exe"
        _run([MINGW, "-O1", "-std=c99", f"-I{FMI2_HEADERS}", LOOP, "-o", out["win64"], "-static-libgcc"])
    return out


@pytest.fixture(scope="module")
def wine_env(wine_prefix):
    """An almost empty environment for wine: the session's scratch prefix, no debug output, PATH."""
    if not shutil.which("wine") and not UNDER_CI:
        pytest.skip("no wine on PATH")
    env = {"WINEPREFIX": wine_prefix, "WINEDEBUG": "-all",
           "WINEDLLOVERRIDES": "mscoree,mshtml=", "PATH": os.environ.get("PATH", "/usr/bin:/bin")}
    if "HOME" in os.environ:
        env["HOME"] = os.environ["HOME"]
    return env


def c_loop(hosts, units, platform, steps, env=None) -> np.ndarray:
    """The C master's rows (RECORD per communication point) for ``units``' binaries."""
    p, c = units["plant"], units["controller"]
    args = [p.library(platform), p.guid, (p.folder / "resources").as_uri(),
            c.library(platform), c.guid, (c.folder / "resources").as_uri(), *loop_arguments(units, steps)]
    if platform == "win64":
        cmd = ["wine", hosts["win64"], *args]
    else:
        cmd = [hosts["linux64"], *args]
        env = {"PATH": os.environ.get("PATH", "")}
    return parse_rows(_run(cmd, timeout=600, env=env).stdout)


def master_run(plant: Path, controller: Path, record: dict | None = None) -> dict:
    """The project's master (fmpy) on the Fig. 7 contact experiment: {"time": array, column:
    array} (``record``: the master's own choice of columns where None)."""
    from dataclasses import replace

    from harness.cosim.master import run
    from harness.paper.experiment import setup_for
    from harness.paper.scenarios import CONTACT
    setup = setup_for(CONTACT, {"plant": plant, "controller": controller})
    result = run(setup if record is None else replace(setup, record=record))
    assert result.error is None, result.error
    return {"time": np.asarray(result.time), **{name: np.asarray(result[name]) for name in result.columns}}


def _ulps(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """|a - b| in units in the last place of a."""
    return np.abs(a - b) / np.spacing(np.abs(a))


STEPS = 4000
"""The whole Fig. 7 run: 4 s at 1 ms."""


@pytest.fixture(scope="module")
def fig7(native, hosts, tmp_path_factory):
    """The shipped FMUs unpacked and the C master's Fig. 7 rows for their linux64 binaries."""
    units = _unpack(native, tmp_path_factory.mktemp("shipped"))
    return units, c_loop(hosts, units, "linux64", STEPS)


# --- 1. the closed loop on Windows (wine) --------------------------------------------------
@need_gcc
def test_the_linux_c_master_is_the_project_master_bit_for_bit(native, fig7):
    """The anchor of the comparisons below: the C master (parameters in initialization mode,
    the ramp-and-hold reference computed in C) on the linux64 binaries gives the project's
    fmpy master's Fig. 7 run bit for bit, every recorded plant output at every step."""
    units, rows = fig7
    expected = master_run(native["plant"], native["controller"], record={"plant": list(RECORD)})
    assert rows.shape == (STEPS + 1, len(RECORD))
    for i, name in enumerate(RECORD):
        assert np.array_equal(rows[:, i], expected[name]), name
    x, f_contact = rows[:, 0], rows[:, RECORD.index("f_contact")]
    assert x.min() == 0.02 and 0.0556 < x.max() < 0.0558 and f_contact.max() > 10.0   # it reached the wall


@need_mingw
@need_wine
def test_the_win64_dlls_under_wine_run_fig7_as_the_linux64_binaries_do(fig7, hosts, wine_env):
    """Plant and controller DLLs, coupled by the C master built with mingw-w64, under wine
    with no Python anywhere (environment: WINEPREFIX, WINEDEBUG, WINEDLLOVERRIDES, PATH, HOME).

    The maths functions of the two C libraries differ (test_the_maths_functions_of_the_two_c_libraries),
    rarely (about 0.1 % of the arguments) and by 1 ulp.  Measured (mingw-w64 gcc 12, wine 8.0,
    glibc 2.36): the runs agree bit for bit to point 44, where the controller's valve command
    for chamber a parts by an ulp (its flow inversion); the closed loop carries that on, to
    2.3e-12 m in the position and 2.4e-10 relative in the pressures over the 4001 points
    (``WIN64_BOUND``).  Deterministic: the same binaries and inputs give the same bits every run."""
    units, lin = fig7
    win = c_loop(hosts, units, "win64", STEPS, env=wine_env)
    assert win.shape == lin.shape
    differences = {name: float(np.abs(lin[:, i] - win[:, i]).max()) for i, name in enumerate(RECORD)}
    first = {name: int(np.argmax(lin[:, i] != win[:, i])) if np.any(lin[:, i] != win[:, i]) else None
             for i, name in enumerate(RECORD)}
    print("max |win64 - linux64|:", differences, "first differing point:", first)
    assert all(differences[name] <= WIN64_BOUND[name] for name in RECORD), differences


LIBM_CASES = 20000
LIBM_BOUND = {"floor": 0, "rint": 0, "fmod2": 0, "sinh": 2}
"""Largest difference, in ulps, of mingw-w64's result from glibc's per case; 1 if not named."""


@need_gcc
@need_mingw
@need_wine
def test_the_maths_functions_of_the_two_c_libraries(wine_env, tmp_path):
    """tests/c_host/libm_compare.c, built with gcc (glibc's libm) and with mingw-w64 (run
    under wine), over 20,000 arguments per case in the model's ranges.  Measured (gcc 12,
    glibc 2.36, mingw-w64 gcc 12, wine 8.0), differing results / 20,000, all of 1 ulp:
    exp 15-18, sin 31-55, cos 3-24, pow(r, 1/kappa) and pow(r, (kappa-1)/kappa) 23 each,
    pow(x, 2) 22, pow(x, -0.2) 16, pow(x, 3) 5180 (mingw-w64 multiplies x x x: two
    roundings), log 14, sqrt 6 (mingw-w64's x87 fsqrt rounds twice; glibc's is exact);
    cosh 769 and sinh 52 (up to 2 ulps) come from msvcrt.dll, so under wine they are wine's
    and on Windows Microsoft's; floor, rint and fmod are the same.  Neither library is
    correctly rounded throughout: against 200-bit values glibc's exp, sin, cos, pow, log
    miss by 1 ulp at about 0.1 % of these arguments, mingw-w64's at about 0.05 %."""
    source = HERE / "c_host" / "libm_compare.c"
    flags = ["-O2", "-std=c99", "-fno-builtin", "-ffp-contract=off", "-Wall", "-Wextra"]
    lin_exe, win_exe = tmp_path / "libm_compare", tmp_path / "libm_compare.exe"
    _run([GCC, *flags, source, "-o", lin_exe, "-lm"])
    _run([MINGW, *flags, source, "-o", win_exe, "-static-libgcc"])
    lin = _run([lin_exe, LIBM_CASES]).stdout.splitlines()
    win = _run(["wine", win_exe, LIBM_CASES], env=wine_env).stdout.replace("\r", "").splitlines()
    assert lin[-1] == win[-1] == "done" and len(lin) == len(win)
    worst, differing = {}, {}
    for a, b in zip(lin[:-1], win[:-1]):
        case, arg, x = a.split()
        case_w, arg_w, y = b.split()
        assert (case, arg) == (case_w, arg_w)          # the same arguments on both
        fx, fy = (struct.unpack("<d", struct.pack("<Q", int(v, 16)))[0] for v in (x, y))
        ulps = 0.0 if x == y else abs(fx - fy) / np.spacing(abs(fx))
        worst[case] = max(worst.get(case, 0.0), ulps)
        differing[case] = differing.get(case, 0) + (x != y)
    assert len(worst) == 18
    for case, ulps in worst.items():
        assert ulps <= LIBM_BOUND.get(case, 1), (case, ulps, differing[case])
    assert differing["pow_cube"] > 1000 and differing["sqrt"] > 0    # what the docstring says
    print({case: (differing[case], worst[case]) for case in worst})


# --- 2. what the DLLs import -----------------------------------------------------------------
@need_mingw
@need_objdump
def test_the_win64_dlls_import_only_kernel32_and_msvcrt(native, tmp_path):
    """Nothing a bare Windows lacks: no libgcc_s, libwinpthread or other mingw DLL."""
    for role, fmu in native.items():
        with zipfile.ZipFile(fmu) as z:
            dll = z.read(f"binaries/win64/{IDENT[role]}.dll")
        (tmp_path / f"{role}.dll").write_bytes(dll)
        text = _run([OBJDUMP, "-p", tmp_path / f"{role}.dll"]).stdout
        imports = [line.split(":", 1)[1].strip() for line in text.splitlines() if "DLL Name:" in line]
        assert imports == ["KERNEL32.dll", "msvcrt.dll"], (role, imports)


# --- 3. rebuilt from sources/ alone -------------------------------------------------------------
def rebuilt(fmu: Path, folder: Path, platforms=("linux64", "win64")) -> Path:
    """A copy of ``fmu`` whose binaries are compiled again from its sources/ alone, in a
    folder holding nothing else (the user's commands of the module's docstring)."""
    unpacked = Unpacked(fmu, folder / "unpacked")
    sources = sorted((unpacked.folder / "sources").glob("*.c"))
    assert sources
    for platform in platforms:
        out = unpacked.library(platform)
        out.unlink()
        compiler, flags, libs = (GCC, LINUX_FLAGS, ["-lm"]) if platform == "linux64" else (MINGW, WIN_FLAGS, [])
        done = _run([compiler, *flags, *sources, "-o", out, *libs], cwd=unpacked.folder)
        assert not done.stderr.strip(), done.stderr
    copy = folder / fmu.name
    with zipfile.ZipFile(fmu) as z, zipfile.ZipFile(copy, "w", zipfile.ZIP_DEFLATED) as out:
        for item in z.infolist():
            path = unpacked.folder / item.filename
            out.writestr(item, path.read_bytes() if "binaries/" in item.filename else z.read(item))
    return copy


@pytest.fixture(scope="module")
def rebuilt_fmus(native, tmp_path_factory):
    if not shutil.which(MINGW) and not UNDER_CI:
        pytest.skip(f"no {MINGW} on PATH")
    folder = tmp_path_factory.mktemp("rebuilt")
    return {role: rebuilt(fmu, folder / role) for role, fmu in native.items()}


@need_gcc
def test_build_description_lists_exactly_the_c_files_in_sources(native):
    """sources/buildDescription.xml (FMI 3.0's form) names every .c file in sources/ once and
    nothing else, for this modelIdentifier; modelDescription's SourceFiles say the same; every
    other file there is a header a C file includes."""
    for role, fmu in native.items():
        with zipfile.ZipFile(fmu) as z:
            names = [n.split("/", 1)[1] for n in z.namelist() if n.startswith("sources/") and n != "sources/"]
            build = ET.fromstring(z.read("sources/buildDescription.xml"))
            md = ET.fromstring(z.read("modelDescription.xml"))
            texts = "\n".join(z.read(f"sources/{n}").decode() for n in names if n.endswith((".c", ".h")))
        configs = build.findall("BuildConfiguration")
        assert len(configs) == 1 and configs[0].get("modelIdentifier") == IDENT[role]
        listed = [f.get("name") for f in configs[0].iter("SourceFile")]
        c_files = sorted(n for n in names if n.endswith(".c"))
        assert sorted(listed) == c_files and len(set(listed)) == len(listed), (role, listed, names)
        assert [f.get("name") for f in md.find("CoSimulation/SourceFiles")] == listed
        headers = [n for n in names if n.endswith(".h")]
        assert sorted(set(names) - set(c_files) - set(headers)) == ["buildDescription.xml"], names
        for h in headers:
            assert f'#include "{h}"' in texts, (role, h)


@need_gcc
@need_mingw
def test_the_fmus_rebuilt_from_sources_run_fig7_as_the_built_ones_under_the_project_master(native, rebuilt_fmus):
    """gcc on sources/*.c alone, swapped into a copy of the FMU: the project's master (fmpy)
    gives the built FMUs' Fig. 7 run, every result column equal (np.array_equal); the
    reference FMU rebuilt gives the built one's outputs under fmpy's simulate_fmu."""
    from fmpy import simulate_fmu
    built = master_run(native["plant"], native["controller"])
    again = master_run(rebuilt_fmus["plant"], rebuilt_fmus["controller"])
    assert list(again) == list(built) and len(built) > 20 and len(built["time"]) == STEPS + 1
    for name in built:
        assert np.array_equal(again[name], built[name], equal_nan=True), name
    kw = dict(stop_time=1.0, output_interval=1e-3, fmi_type="CoSimulation",
              start_values={"kind": 2, "pa_amplitude": 5e4})
    a, b = simulate_fmu(str(native["reference"]), **kw), simulate_fmu(str(rebuilt_fmus["reference"]), **kw)
    assert a.dtype.names == b.dtype.names and len(a) == 1001
    for name in a.dtype.names:
        assert np.array_equal(a[name], b[name]), name


@need_gcc
@need_mingw
@need_wine
def test_the_dlls_rebuilt_from_sources_run_fig7_under_wine_as_the_shipped_dlls(fig7, rebuilt_fmus, hosts,
                                                                             wine_env, tmp_path):
    """mingw-w64 on sources/*.c alone: under wine the C master gives the shipped win64 DLLs'
    Fig. 7 rows bit for bit; the rebuilt DLLs import nothing more than the shipped ones."""
    shipped_units, _ = fig7
    units = _unpack(rebuilt_fmus, tmp_path)
    again = c_loop(hosts, units, "win64", STEPS, env=wine_env)
    shipped = c_loop(hosts, shipped_units, "win64", STEPS, env=wine_env)
    assert again.shape == (STEPS + 1, len(RECORD)) and np.array_equal(again, shipped)
    if shutil.which(OBJDUMP):
        for role in ("plant", "controller"):
            text = _run([OBJDUMP, "-p", units[role].library("win64")]).stdout
            assert [ln.split(":", 1)[1].strip() for ln in text.splitlines() if "DLL Name:" in ln] == \
                ["KERNEL32.dll", "msvcrt.dll"]


def test_the_linux64_binaries_need_no_glibc_newer_than_2_17(native, tmp_path):
    """As the Python-backed FMUs' binaries: the standalone FMUs load on RHEL 7 and later
    (exp, pow and log are taken at their first versions: pymath.h)."""
    import re
    objdump = shutil.which("objdump")
    if not objdump:
        pytest.skip("no objdump")
    for role, fmu in native.items():
        lib = Unpacked(fmu, tmp_path / role).library("linux64")
        table = subprocess.run([objdump, "-T", str(lib)], capture_output=True, text=True, check=True).stdout
        versions = {tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_([0-9.]+)\)?\s", table)}
        assert versions and max(versions) <= (2, 17), (role, sorted(versions))


@need_gcc
def test_a_build_for_a_target_without_threads_runs_fig7_alike(native, tmp_path):
    """sources/ compiled with -DNM_SINGLE_THREADED (a real-time target without POSIX threads):
    no thread symbol is needed, and the Fig. 7 run is the built FMUs' bit for bit."""
    copies = {}
    for role in ("plant", "controller"):
        unpacked = Unpacked(native[role], tmp_path / role / "unpacked")
        out = unpacked.library("linux64")
        out.unlink()
        done = _run([GCC, *LINUX_FLAGS, "-DNM_SINGLE_THREADED", *sorted((unpacked.folder / "sources").glob("*.c")),
                     "-o", out, "-lm"], cwd=unpacked.folder)
        assert not done.stderr.strip(), done.stderr
        assert "pthread" not in _run(["nm", "-D", out]).stdout
        copies[role] = tmp_path / role / native[role].name
        with zipfile.ZipFile(native[role]) as z, zipfile.ZipFile(copies[role], "w") as zout:
            for item in z.infolist():
                path = unpacked.folder / item.filename
                zout.writestr(item, path.read_bytes() if "binaries/linux64" in item.filename else z.read(item))
    built = master_run(native["plant"], native["controller"])
    again = master_run(copies["plant"], copies["controller"])
    for name in built:
        assert np.array_equal(again[name], built[name], equal_nan=True), name
