"""The FMUs in a host that is not Python (as Simulink or a Modelica tool load them): a C
program with an empty environment (no PYTHONHOME, PYTHONPATH or LD_PRELOAD) runs the
controller FMU and reads the same valve commands as the fmpy master does."""
import glob
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from harness.cosim.fmu_handle import FmuHandle

pytestmark = [pytest.mark.fmu, pytest.mark.native_runtime]
HOST = Path(__file__).resolve().parent / "c_host" / "fmi2_c_host.c"
INPUTS = dict(x_meas=0.05, pa_meas=2.5e5, pb_meas=2.2e5, xd=0.06, pa_demand=2e5, pb_demand=2e5)
STEPS = 60


def _compile(source: Path, folder: Path) -> Path:
    cc = shutil.which("cc") or shutil.which("gcc")
    if not cc:
        pytest.skip("no C compiler")
    import fmpy
    out = folder / source.stem
    subprocess.run([cc, "-O1", "-std=c99", "-D_POSIX_C_SOURCE=200809L", f"-I{Path(fmpy.__file__).parent / 'c-code'}",
                    str(source), "-o", str(out), "-ldl", "-pthread"], check=True)
    return out


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return _compile(HOST, tmp_path_factory.mktemp("c_host"))


def unpacked(fmu, folder):
    """(library, GUID, resource URI) of the FMU unpacked into ``folder``."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(folder)
        md = z.read("modelDescription.xml").decode()
    guid = md.split('guid="', 1)[1].split('"', 1)[0]
    identifier = md.split('modelIdentifier="', 1)[1].split('"', 1)[0]
    return folder / "binaries" / "linux64" / f"{identifier}.so", guid, (folder / "resources").as_uri()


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
    library, guid, resources = unpacked(fmus["controller"], tmp_path / "unpacked")
    args = [str(host), str(library), guid, resources, str(STEPS), "0.001", str(vrs["u_valve_a"]),
            *[f"{vrs[n]}={v!r}" for n, v in INPUTS.items()]]
    done = subprocess.run(args, capture_output=True, text=True, env={"PATH": os.environ.get("PATH", "")},
                          timeout=120)
    lines = done.stdout.splitlines()
    assert done.returncode == 0 and lines[-1] == "done", done.stdout + done.stderr
    values = [float(line) for line in lines if not line.startswith(("log", "done", "locale", "env", "python"))]
    assert values == expected                       # bit for bit
    assert "locale C" in lines and "env LC_CTYPE unset" in lines   # Python left the host's locale alone
    assert len(set(values)) > 5                     # the commands really move


def _build_library() -> str:
    return os.path.realpath(Path(sysconfig.get_config_var("LIBDIR") or "")
                            / (sysconfig.get_config_var("INSTSONAME") or ""))


def _other_pythons() -> list:
    """Shared libpython3.N of this machine other than the build's (system packages, pyenv):
    each must run the FMU as the build's does."""
    roots = ["/usr/lib/x86_64-linux-gnu", "/usr/lib64", "/usr/lib", "/usr/local/lib"]
    pyenv = os.environ.get("PYENV_ROOT", os.path.expanduser("~/.pyenv"))
    roots += sorted(glob.glob(os.path.join(pyenv, "versions", "*", "lib")))
    found, seen = [], {_build_library()}
    for root in roots:
        for lib in sorted(glob.glob(os.path.join(root, "libpython3.*.so.1.0"))):
            real = os.path.realpath(lib)
            minor = int(re.search(r"libpython3\.(\d+)", lib).group(1))
            if real not in seen and minor >= 9:
                seen.add(real)
                found.append(lib)
    return found


def python_without_pythonfmu(folder: Path) -> dict:
    """Environment for a C host whose Python cannot import pythonfmu: a sitecustomize swaps
    site-packages for a copy of it (symbolic links) without pythonfmu, so the FMUs must use
    the pythonfmu they bundle."""
    import sysconfig
    site, copy = Path(sysconfig.get_paths()["purelib"]), folder / "site-packages"
    copy.mkdir(parents=True)
    for entry in site.iterdir():
        if not entry.name.startswith("pythonfmu"):
            (copy / entry.name).symlink_to(entry)
    (folder / "sitecustomize.py").write_text(
        f"import sys\nsys.path[:] = [{str(copy)!r} if p == {str(site)!r} else p for p in sys.path]\n")
    env = {"PATH": os.environ.get("PATH", ""), "PYTHONPATH": str(folder)}
    probe = subprocess.run([sys.executable, "-c", "import importlib.util as u; print(u.find_spec('pythonfmu'))"],
                           capture_output=True, text=True, env=env, check=True)
    assert probe.stdout.strip() == "None"
    return env


def test_fmus_instantiated_cold_at_once_from_many_threads_of_a_c_host_under_load(fmus, tmp_path):
    """Seven threads call fmi2Instantiate at the same moment in a fresh process: four on one
    FMU, three on other FMUs (the plant, the reference, the controller unpacked again: three
    more copies of the runtime), with and without pythonfmu importable by the host's Python,
    (and, where there is one, in another CPython version), while a child process keeps a core
    busy.  Every round must give seven running FMUs (the
    runtime once put modules into sys.modules before they had run: a thread then saw a
    half-executed pythonfmu or slave script)."""
    program = _compile(HOST.with_name("fmi2_c_parallel.c"), tmp_path)
    controller = [str(a) for a in unpacked(fmus["controller"], tmp_path / "controller")]
    args = [str(program), "-s", "3", *controller * 4]
    for role, folder in (("plant", "plant"), ("reference", "reference"), ("controller", "controller2")):
        args += [str(a) for a in unpacked(fmus[role], tmp_path / folder)]
    envs = {"bundled pythonfmu": python_without_pythonfmu(tmp_path / "no_pythonfmu"),
            "installed pythonfmu": {"PATH": os.environ.get("PATH", "")}}
    other = [p for p in _other_pythons() if f"libpython3.{sys.version_info.minor}." not in p]
    if other:                             # started by Py_InitializeEx, with the bundled pythonfmu
        envs["another CPython"] = {"PATH": os.environ.get("PATH", ""), "PNEUMATIC_FMU_LIBPYTHON": other[-1]}
    burner = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        for k in range(50):
            which = list(envs)[k % len(envs)]
            done = subprocess.run(args, capture_output=True, text=True, env=envs[which], timeout=120)
            assert done.returncode == 0 and done.stdout.splitlines()[-8:] == [*(f"{i} ok" for i in range(7)), "done"], \
                (k, which, done.returncode, done.stdout[-3000:], done.stderr[-2000:])
    finally:
        burner.kill()
        burner.wait()


def test_a_python_that_cannot_start_gives_null_and_the_reason_not_an_exit(fmus, host, tmp_path):
    """A PYTHONHOME without a standard library: fmi2Instantiate returns NULL and logs why;
    the host process goes on (Python's fatal error would end it)."""
    library, guid, resources = unpacked(fmus["controller"], tmp_path / "unpacked")
    done = subprocess.run([str(host), str(library), guid, resources, "1", "0.001", "0"], capture_output=True,
                          text=True, env={"PATH": os.environ.get("PATH", ""), "PYTHONHOME": str(tmp_path)},
                          timeout=120)
    assert done.returncode == 4, (done.returncode, done.stdout, done.stderr)   # NULL from fmi2Instantiate
    assert "Python could not start" in done.stdout and "fmi2Instantiate returned NULL" in done.stdout


def test_a_c_master_runs_the_closed_loop_as_the_fmpy_master_does(fmus, tmp_path):
    """Plant and controller coupled by a C master in the fmpy master's order (plant outputs
    to the controller, controller outputs to the plant, then both doSteps): the same
    trajectory, bit for bit, with no Python in the master."""
    from harness.paper.wiring import CLOSED_LOOP
    from harness.cosim.master import Setup, run
    reference = dict(xd=0.09, xd_dot=0.0, xd_ddot=0.0, pa_demand=3e5, pb_demand=3e5)
    steps = 300
    result = run(Setup(fmus={"plant": fmus["plant"], "controller": fmus["controller"]},
                       connections=CLOSED_LOOP, sources={"reference": lambda t: reference},
                       step=1e-3, stop_time=steps * 1e-3, record={"plant": ["x"]}))
    assert result.error is None
    program = _compile(HOST.with_name("fmi2_c_loop.c"), tmp_path)
    with FmuHandle("plant", fmus["plant"]) as p, FmuHandle("controller", fmus["controller"]) as c:
        links = [f"pc:{p.vr(x.src_var)}:{c.vr(x.dst_var)}" for x in CLOSED_LOOP if x.src == "plant"]
        links += [f"cp:{c.vr(x.src_var)}:{p.vr(x.dst_var)}" for x in CLOSED_LOOP if x.src == "controller"]
        links += [f"c={c.vr(name)}:{value!r}" for name, value in reference.items()]
        record = p.vr("x")
    args = [str(program), *[str(a) for a in unpacked(fmus["plant"], tmp_path / "plant")],
            *[str(a) for a in unpacked(fmus["controller"], tmp_path / "controller")],
            str(steps), "0.001", str(record), *links]
    done = subprocess.run(args, capture_output=True, text=True, env={"PATH": os.environ.get("PATH", "")},
                          timeout=300)
    lines = done.stdout.splitlines()
    assert done.returncode == 0 and lines[-1] == "done", done.stdout[-2000:] + done.stderr[-2000:]
    x = [float(line) for line in lines if not line.startswith(("log", "done"))]
    assert x == list(result["x"])                   # bit for bit
    assert max(x) - min(x) > 0.005                  # the piston really moved toward xd


def test_after_a_failed_start_a_second_fmu_says_so_instead_of_starting_python_again(fmus, tmp_path):
    """CPython cannot be started twice in a process: the second FMU reports the first
    failure, both return NULL, the host goes on."""
    program = _compile(HOST.with_name("fmi2_c_parallel.c"), tmp_path)
    args = [str(program)]
    for role in ("controller", "plant"):
        args += [str(a) for a in unpacked(fmus[role], tmp_path / role)]
    done = subprocess.run(args, capture_output=True, text=True, timeout=120,
                          env={"PATH": os.environ.get("PATH", ""), "PYTHONHOME": str(tmp_path)})
    assert done.returncode == 0 and done.stdout.splitlines()[-3:] == ["0 failed", "1 failed", "done"], done.stdout
    assert done.stdout.count("Python could not start") == 1
    assert done.stdout.count("an earlier start of Python in this process failed") == 1
