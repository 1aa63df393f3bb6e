"""The project's FMI 2.0 runtime: compile it and put it into an FMU.

pythonfmu packages the FMU (modelDescription, resources, its own binaries); this
module then replaces the linux64 binary by ours, two libraries side by side:

- ``<modelIdentifier>.so``, the loader (``fmi2_python_loader.c``): references no Python
  symbol, so any host loads it; it takes the Python in the process, else the libpython
  named by ``PNEUMATIC_FMU_LIBPYTHON``, else the build's, else the newest libpython3.N the
  dynamic loader finds, then forwards every FMI call to
- ``fmi2_python_runtime.so``, on the stable ABI of CPython 3.9: the FMI functions
  (``fmi2_python_runtime.c``) over the Python host (``fmi2_python_host.c``, declared in
  ``fmi2_python_host.h``: starting Python, calling the slave, its statuses and log; and
  ``fmi2_python_start.c``, which starts the headers' version with PyConfig); it runs the
  Python slave and answers refused values and illegal calls with fmi2Error instead of
  pythonfmu's fmi2Fatal.  Before the slave it runs the helpers ``fmi2_python_helpers.py``
  (finding the slave class, describing its exceptions), which ``install`` puts into the
  FMU's resources/.

It needs a C compiler and the Python headers at build time, and at run time any CPython
3.9 or newer and glibc 2.17 or newer (``fmi2_glibc_floor.h``).  The FMI headers are the
ones fmpy ships (``fmpy/c-code``).
"""
from __future__ import annotations

import os
import platform
import re
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from ..c_compiler import find_compiler

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "fmi2_python_runtime.c"
HOST = HERE / "fmi2_python_host.c"
HELPERS = HERE / "fmi2_python_helpers.py"
"""The runtime's Python, run from the FMU's resources/ (its name reaches the C as HELPERS_FILE)."""
START = HERE / "fmi2_python_start.c"
LOADER = HERE / "fmi2_python_loader.c"
RUNTIME_FILE = "fmi2_python_runtime.so"
"""File name of the runtime beside the loader in binaries/linux64."""


class RuntimeBuildError(RuntimeError):
    """The runtime could not be compiled here (no compiler, headers or platform)."""


def platform_folder() -> str:
    """The FMI binaries folder of this machine; only linux64 is built."""
    if sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64"):
        return "linux64"
    raise RuntimeBuildError(f"the runtime is built for linux64 only, not {sys.platform}/{platform.machine()}")


def _compile(cc: list, sources: list, out: Path, extra: list, libs: tuple = ()) -> None:
    import fmpy
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    cmd = [*cc, "-shared", "-fPIC", "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-fvisibility=hidden",
           "-Wall", "-Wextra", "-Wno-unused-parameter", f"-I{headers}", *extra,
           *map(str, sources), "-o", str(out), "-pthread", *libs]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as e:
        raise RuntimeBuildError(f"the C compiler {cc!r} could not be run: {e}") from None
    if done.returncode != 0:
        raise RuntimeBuildError(f"{' '.join(cmd)} failed:\n{done.stderr}")


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def compile_runtime(folder: Path) -> Path:
    """Compile the loader and the runtime into ``folder`` (``loader.so`` and
    ``RUNTIME_FILE``); returns ``folder``.  RuntimeBuildError if they cannot be built."""
    platform_folder()
    cc = find_compiler()
    if not cc:
        raise RuntimeBuildError("no C compiler (cc or gcc) on PATH")
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        raise RuntimeBuildError(f"no Python headers in {include}")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    soname = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    library = _c_string(str(Path(sysconfig.get_config_var("LIBDIR") or "") / soname))
    _compile(cc, [SOURCE, HOST, START], folder / RUNTIME_FILE,
             [f"-I{include}", "-Wl,-Bsymbolic", f"-DPYTHON_LIBRARY={library}",
              f"-DPYTHON_HOME={_c_string(sys.base_prefix)}",
              f"-DHELPERS_FILE={_c_string(HELPERS.name)}"], libs=("-Wl,--no-as-needed", "-l:libdl.so.2"))
    _compile(cc, [LOADER], folder / "loader.so", [
        "-D_GNU_SOURCE", f"-DPYTHON_LIBRARY={library}", f"-DPYTHON_SONAME={_c_string(soname)}",
        f"-DPYTHON_RUNTIME_FILE={_c_string(RUNTIME_FILE)}"], libs=("-Wl,--no-as-needed", "-l:libdl.so.2"))
    return folder


def install(fmu: Path, built: Path) -> None:
    """Replace the FMU's linux64 binary (pythonfmu's) by the loader and the runtime that
    ``compile_runtime`` built into the folder ``built``, and put the runtime's Python
    (``HELPERS``) into the FMU's resources/, in place."""
    fmu, built = Path(fmu), Path(built)
    fd, name = tempfile.mkstemp(dir=fmu.parent, prefix=f".{fmu.name}.", suffix=".tmp")
    os.close(fd)
    tmp = Path(name)                  # beside the FMU, renamed over it once complete
    tmp.chmod(0o644)
    try:
        _install_into(fmu, built, tmp)
        tmp.replace(fmu)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _install_into(fmu: Path, built: Path, tmp: Path) -> None:
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        targets = [i.filename for i in src.infolist() if i.filename.startswith("binaries/linux64/")
                   and i.filename.endswith(".so")]
        if len(targets) != 1:
            raise RuntimeBuildError(f"{fmu} has {len(targets)} linux64 binaries, expected 1")
        for info in src.infolist():
            if info.filename == targets[0]:
                dst.write(built / "loader.so", targets[0])
                dst.write(built / RUNTIME_FILE, "binaries/linux64/" + RUNTIME_FILE)
            elif info.filename == "modelDescription.xml":   # say which runtime the binary is
                text = src.read(info.filename).decode("utf-8")
                text = re.sub(r'generationTool="([^"]*)"',
                              r'generationTool="\1 with the pneumatic-impedance FMI runtime (linux64)"',
                              text, count=1)
                dst.writestr(info, text.encode("utf-8"))
            elif info.filename != "resources/" + HELPERS.name:
                dst.writestr(info, src.read(info.filename))
        dst.write(HELPERS, "resources/" + HELPERS.name)


def has_native_runtime(fmu) -> bool:
    """True if the FMU (a path or a binary file object) carries this runtime in linux64
    (it calls the slave's fmi2_* methods)."""
    with zipfile.ZipFile(fmu) as z:
        return any(n.startswith("binaries/linux64/") and b"fmi2_do_step" in z.read(n)
                   for n in z.namelist())
