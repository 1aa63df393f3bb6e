"""Running the SSP under Ecos's command-line simulator: a host process that is not
Python, as Simulink, Dymola or OpenModelica are.

The FMUs' own linux64 library (``fmu_src/fmi2_runtime``) finds or loads Python by
itself: such a host needs nothing.  pythonfmu's library (the fallback where the runtime
could not be compiled) does not: it expects a process in which Python is loaded, so
for FMUs that carry it the host needs
  * ``LD_PRELOAD`` = the path of libpython3.x.so (Linux),
  * ``PYTHONHOME`` = that Python's prefix, and
  * ``PYTHONPATH`` = a site-packages that has the FMUs' imports (here: the standard
    library only, but pythonfmu's bundled copy is found through the FMU's resources).
``host_environment()`` computes these for the running interpreter.
"""
from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
from pathlib import Path


def libpython() -> Path:
    """The shared libpython of this interpreter."""
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    path = Path(sysconfig.get_config_var("LIBDIR")) / name
    if not path.exists():
        raise FileNotFoundError(f"no shared libpython at {path}: a Python built with --enable-shared is needed")
    return path


def host_environment() -> dict:
    """Environment a non-Python FMI host needs to run pythonfmu FMUs with this Python."""
    import site
    env = dict(os.environ)
    env["LD_PRELOAD"] = str(libpython())
    env["PYTHONHOME"] = sys.base_prefix
    env["PYTHONPATH"] = os.pathsep.join(site.getsitepackages())
    return env


def _carries_pythonfmus_binary(ssp: Path) -> bool:
    """True if an FMU in the SSP has pythonfmu's linux64 library instead of the project's."""
    import io
    import zipfile
    from fmu_src.fmi2_runtime import has_native_runtime
    with zipfile.ZipFile(ssp) as outer:
        return any(not has_native_runtime(io.BytesIO(outer.read(name)))
                   for name in outer.namelist() if name.endswith(".fmu"))


def ecos_executable() -> Path:
    import ecospy
    exe = Path(ecospy.__file__).resolve().parent / "binaries" / "ecos"
    if not os.access(exe, os.X_OK):
        exe.chmod(exe.stat().st_mode | 0o111)   # the wheel ships it without the x bit
    return exe


def run_ecos_cli(ssp: Path, parameter_set: str, step: float, stop_time: float, workdir: Path) -> Path:
    """Run ``ecos simulate`` on the SSP; returns the CSV it wrote."""
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    cmd = [str(ecos_executable()), "simulate", "--path", str(Path(ssp).resolve()), "--stepSize", repr(step),
           "--stopTime", repr(stop_time), "--parameterSet", parameter_set, "--noParallel"]
    env = host_environment() if _carries_pythonfmus_binary(ssp) else None
    proc = subprocess.run(cmd, cwd=workdir, env=env, capture_output=True, text=True, timeout=600)
    if proc.returncode != 0:
        raise RuntimeError(f"ecos failed ({proc.returncode}): {proc.stderr[-2000:]}")
    csvs = sorted(workdir.glob("*.csv"))
    if not csvs:
        raise RuntimeError(f"ecos wrote no CSV: {proc.stdout[-2000:]}")
    return csvs[-1]


def read_ecos_csv(path: Path) -> dict:
    """Columns of an Ecos CSV by 'instance::variable' (type suffix dropped), plus 'time'."""
    import numpy as np
    with open(path) as f:
        header = [h.strip().split("[")[0] for h in f.readline().split(",")]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {name: data[:, i] for i, name in enumerate(header)}
