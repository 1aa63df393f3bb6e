"""The project's FMI 2.0 runtime: compile ``fmi2_python_runtime.c`` and put it into an FMU.

pythonfmu packages the FMU (modelDescription, resources, its own binaries); this
module then replaces the linux64 binary by ours, which answers refused values and
illegal calls with fmi2Error instead of pythonfmu's fmi2Fatal (see the C file).  It
needs a C compiler and the Python headers at build time, nothing at run time.  The
FMI headers are the ones fmpy ships (``fmpy/c-code``).
"""
from __future__ import annotations

import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

SOURCE = Path(__file__).resolve().with_name("fmi2_python_runtime.c")


class RuntimeBuildError(RuntimeError):
    """The runtime could not be compiled here (no compiler, headers or platform)."""


def platform_folder() -> str:
    """The FMI binaries folder of this machine; only linux64 is built."""
    if sys.platform.startswith("linux") and platform.machine() in ("x86_64", "AMD64"):
        return "linux64"
    raise RuntimeBuildError(f"the runtime is built for linux64 only, not {sys.platform}/{platform.machine()}")


def compile_runtime(out: Path) -> Path:
    """Compile the runtime into the shared library ``out``; RuntimeBuildError if it cannot."""
    import fmpy

    platform_folder()
    cc = shlex.split(os.environ.get("CC", "")) or [c for c in (shutil.which("cc") or shutil.which("gcc"),) if c]
    if not cc:
        raise RuntimeBuildError("no C compiler (cc or gcc) on PATH")
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        raise RuntimeBuildError(f"no Python headers in {include}")
    headers = Path(fmpy.__file__).resolve().parent / "c-code"
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    cmd = [*cc, "-shared", "-fPIC", "-O2", "-std=c99", "-D_POSIX_C_SOURCE=200809L", "-fvisibility=hidden",
           "-Wall", "-Wextra", "-Wno-unused-parameter", f"-I{include}", f"-I{headers}",
           str(SOURCE), "-o", str(out), "-pthread"]
    try:
        done = subprocess.run(cmd, capture_output=True, text=True)
    except OSError as e:
        raise RuntimeBuildError(f"the C compiler {cc!r} could not be run: {e}") from None
    if done.returncode != 0:
        raise RuntimeBuildError(f"{' '.join(cmd)} failed:\n{done.stderr}")
    return out


def install(fmu: Path, library: Path) -> None:
    """Replace the FMU's linux64 binary (pythonfmu's) by ``library``, in place."""
    fmu = Path(fmu)
    tmp = fmu.with_suffix(".tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        targets = [i.filename for i in src.infolist() if i.filename.startswith("binaries/linux64/")
                   and i.filename.endswith(".so")]
        if len(targets) != 1:
            raise RuntimeBuildError(f"{fmu} has {len(targets)} linux64 binaries, expected 1")
        for info in src.infolist():
            if info.filename == targets[0]:
                dst.write(library, targets[0])
            elif info.filename == "modelDescription.xml":   # say which runtime the binary is
                text = src.read(info.filename).decode("utf-8")
                text = re.sub(r'generationTool="([^"]*)"',
                              r'generationTool="\1 with the pneumatic-impedance FMI runtime (linux64)"',
                              text, count=1)
                dst.writestr(info, text.encode("utf-8"))
            else:
                dst.writestr(info, src.read(info.filename))
    tmp.replace(fmu)


def has_native_runtime(fmu: Path) -> bool:
    """True if the FMU's linux64 binary is this runtime (it calls the slave's fmi2_* methods)."""
    with zipfile.ZipFile(fmu) as z:
        return any(n.startswith("binaries/linux64/") and b"fmi2_do_step" in z.read(n)
                   for n in z.namelist())
