"""Which Python the FMU's binary runs on, and which glibc it needs.

The loader takes the CPython already in the process, else the library named by
PNEUMATIC_FMU_LIBPYTHON, else the build's libpython, else the newest libpython3.N.so.1.0
the dynamic loader finds (N = 20 .. 9); the runtime uses the stable ABI of CPython 3.9, so
one binary serves every 3.x from 3.9 on.  The dl* functions are bound to their glibc 2.2.5
versions: no symbol needs a glibc newer than 2.17."""
import ctypes
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.test_c_host import HOST, INPUTS, STEPS, _compile, _other_pythons, fmpy_run, unpacked

pytestmark = [pytest.mark.fmu, pytest.mark.native_runtime]
GLIBC_FLOOR = (2, 17)


OTHERS = _other_pythons()


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    return _compile(HOST, tmp_path_factory.mktemp("c_host"))


@pytest.fixture(scope="module")
def expected(fmus):
    return fmpy_run(fmus["controller"])


def _run(host, fmus, folder, vrs, env, steps=STEPS):
    library, guid, resources = unpacked(fmus["controller"], folder)
    args = [str(host), str(library), guid, resources, str(steps), "0.001", str(vrs["u_valve_a"]),
            *[f"{vrs[n]}={v!r}" for n, v in INPUTS.items()]]
    done = subprocess.run(args, capture_output=True, text=True, timeout=120,
                          env={"PATH": os.environ.get("PATH", ""), **env})
    values = [float(line) for line in done.stdout.splitlines() if re.fullmatch(r"-?[0-9.e+-]+", line)]
    return done, values


def test_no_symbol_of_the_binaries_needs_a_glibc_newer_than_2_17(fmus, tmp_path):
    objdump = shutil.which("objdump")
    if not objdump:
        pytest.skip("no objdump")
    library, _, _ = unpacked(fmus["plant"], tmp_path)
    libraries = sorted(library.parent.glob("*.so"))
    assert len(libraries) == 2                           # the loader and the runtime
    for lib in libraries:
        table = subprocess.run([objdump, "-T", str(lib)], capture_output=True, text=True, check=True).stdout
        versions = {tuple(map(int, v.split("."))) for v in re.findall(r"GLIBC_([0-9.]+)\)?\s", table)}
        assert versions and max(versions) <= GLIBC_FLOOR, (lib.name, sorted(versions))
        assert re.search(r"\(GLIBC_2\.2\.5\)\s+dlopen", table) or "dlopen" not in table
        needed = subprocess.run([objdump, "-p", str(lib)], capture_output=True, text=True, check=True).stdout
        assert "libdl.so.2" in needed                    # where an old glibc has the dl* functions


@pytest.mark.parametrize("library", OTHERS or [None], ids=OTHERS or ["none"])
def test_another_cpython_named_in_the_environment_runs_the_fmu_as_the_build_s_does(fmus, host, expected,
                                                                                      tmp_path, library):
    """A C host with PNEUMATIC_FMU_LIBPYTHON naming another CPython 3.9+ (another version, or
    another copy of the build's): the same valve commands, bit for bit, and the host's locale
    and environment untouched."""
    if library is None:
        pytest.skip("no other shared CPython 3.9+ on this machine")
    values_expected, vrs = expected
    done, values = _run(host, fmus, tmp_path / "unpacked", vrs, {"PNEUMATIC_FMU_LIBPYTHON": library})
    assert done.returncode == 0 and done.stdout.splitlines()[-1] == "done", done.stdout[-2000:] + done.stderr
    minor = re.search(r"libpython3\.(\d+)", library).group(1)
    assert f"python 3.{minor}." in done.stdout          # the named one, not the build's
    assert values == values_expected
    assert "locale C" in done.stdout and "env LC_CTYPE unset" in done.stdout


def test_a_libpython_named_in_the_environment_that_cannot_be_loaded_gives_null_and_names_it(fmus, host, expected,
                                                                                              tmp_path):
    _, vrs = expected
    done, _ = _run(host, fmus, tmp_path / "unpacked", vrs, {"PNEUMATIC_FMU_LIBPYTHON": str(tmp_path / "nothing.so")})
    assert done.returncode == 4, done.stdout + done.stderr     # NULL from fmi2Instantiate, no exit
    assert f"PNEUMATIC_FMU_LIBPYTHON={tmp_path / 'nothing.so'} could not be loaded" in done.stdout


def test_without_the_build_s_libpython_the_loader_takes_one_the_dynamic_loader_finds(fmus, host, expected,
                                                                                        tmp_path):
    """The loader rebuilt as if the build's Python had been removed (its path and soname
    unknown here): it takes the newest libpython3.N.so.1.0 the dynamic loader finds and
    runs as before, or, where there is none, gives NULL and says what to install or set."""
    from fmu_src.fmi2_runtime import LOADER, RUNTIME_FILE, _c_string, _compile as compile_c
    values_expected, vrs = expected
    library, _, _ = unpacked(fmus["controller"], tmp_path / "unpacked")
    cc = shutil.which("cc") or shutil.which("gcc")
    compile_c([cc], [LOADER], library, ["-D_GNU_SOURCE", f"-DPYTHON_LIBRARY={_c_string(str(tmp_path / 'gone.so'))}",
                                        '-DPYTHON_SONAME="libpython-gone.so"',
                                        f"-DPYTHON_RUNTIME_FILE={_c_string(RUNTIME_FILE)}"],
              libs=("-Wl,--no-as-needed", "-l:libdl.so.2"))
    findable = []
    for minor in range(20, 8, -1):
        try:
            ctypes.CDLL(f"libpython3.{minor}.so.1.0")
            findable.append(minor)
        except OSError:
            pass
    done, values = _run(host, fmus, tmp_path / "unpacked", vrs, {})
    if findable:
        assert done.returncode == 0 and values == values_expected, done.stdout[-2000:] + done.stderr
        assert f"python 3.{findable[0]}." in done.stdout  # the newest the dynamic loader finds
    else:
        assert done.returncode == 4 and "PNEUMATIC_FMU_LIBPYTHON" in done.stdout, done.stdout


def test_another_cpython_that_finds_no_standard_library_gives_null_and_the_reason_not_an_exit(fmus, host,
                                                                                                 expected, tmp_path):
    """Py_InitializeEx (used for a version other than the headers') would end the host where
    it finds no standard library: the runtime checks first and refuses with the reason."""
    others = [p for p in OTHERS if f"libpython3.{sys.version_info.minor}." not in p]
    if not others:
        pytest.skip("no shared CPython of another minor version on this machine")
    _, vrs = expected
    done, _ = _run(host, fmus, tmp_path / "unpacked", vrs,
                   {"PNEUMATIC_FMU_LIBPYTHON": others[0], "PYTHONHOME": str(tmp_path)})
    assert done.returncode == 4, done.stdout + done.stderr
    assert "could not start" in done.stdout and "has no standard library" in done.stdout


HOST_SCRIPT = r"""
import ctypes, sys
lib = ctypes.CDLL(sys.argv[1])
LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocate", ctypes.c_void_p), ("free", ctypes.c_void_p),
                ("step_finished", ctypes.c_void_p), ("env", ctypes.c_void_p)]
log = LOGGER(lambda env, name, status, cat, msg: print("log", msg.decode()))
libc = ctypes.CDLL(None)
cb = Callbacks(log, ctypes.cast(libc.calloc, ctypes.c_void_p), ctypes.cast(libc.free, ctypes.c_void_p), None, None)
lib.fmi2Instantiate.restype = ctypes.c_void_p
lib.fmi2Instantiate.argtypes = [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p, ctypes.c_void_p,
                                ctypes.c_int, ctypes.c_int]
c = lib.fmi2Instantiate(b"py", 1, sys.argv[2].encode(), sys.argv[3].encode(), ctypes.byref(cb), 0, 0)
assert c, "fmi2Instantiate returned NULL"
c = ctypes.c_void_p(c)
lib.fmi2SetupExperiment.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_double, ctypes.c_double, ctypes.c_int,
                                    ctypes.c_double]
lib.fmi2DoStep.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int]
assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
assert lib.fmi2EnterInitializationMode(c) == 0 and lib.fmi2ExitInitializationMode(c) == 0
pairs = [a.split("=") for a in sys.argv[6:]]
vrs = (ctypes.c_uint * len(pairs))(*[int(v) for v, _ in pairs])
values = (ctypes.c_double * len(pairs))(*[float(x) for _, x in pairs])
out, y = (ctypes.c_uint * 1)(int(sys.argv[5])), (ctypes.c_double * 1)()
for k in range(int(sys.argv[4])):
    assert lib.fmi2SetReal(c, vrs, len(pairs), values) == 0
    assert lib.fmi2GetReal(c, out, 1, y) == 0
    print(repr(y[0]))
    assert lib.fmi2DoStep(c, k * 1e-3, 1e-3, 1) == 0
lib.fmi2FreeInstance(c)
print("done", sys.version.split()[0])
"""


def test_a_python_host_of_another_version_runs_the_fmu_as_the_build_s_python_does(fmus, expected, tmp_path):
    """The FMU loaded by a Python program (ctypes, as fmpy does) running another CPython 3.9+:
    the runtime uses the interpreter of the process, whatever its version."""
    others = [p for p in OTHERS if f"libpython3.{sys.version_info.minor}." not in p]
    executables = [Path(p).parent.parent / "bin" / re.search(r"(python3\.\d+)", p).group(1) for p in others]
    executables = [e for e in executables if e.is_file()]
    if not executables:
        pytest.skip("no python executable of another minor version with a shared libpython on this machine")
    values_expected, vrs = expected
    library, guid, resources = unpacked(fmus["controller"], tmp_path / "unpacked")
    script = tmp_path / "host.py"
    script.write_text(HOST_SCRIPT)
    for python in executables:
        done = subprocess.run([str(python), str(script), str(library), guid, resources, str(STEPS),
                               str(vrs["u_valve_a"]), *[f"{vrs[n]}={v!r}" for n, v in INPUTS.items()]],
                              capture_output=True, text=True, timeout=120,
                              env={"PATH": os.environ.get("PATH", "")})
        lines = done.stdout.splitlines()
        assert done.returncode == 0 and lines[-1].startswith("done 3."), (python, done.stdout[-2000:], done.stderr)
        assert [float(x) for x in lines if not x.startswith(("log", "done"))] == values_expected, python
