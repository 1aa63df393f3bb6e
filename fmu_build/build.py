"""The FMUs built from the Python sources: pythonfmu packages each one (its slave script and
its own copy of the plain-Python package ``fmu_src/pneumatic_impedance``; the FMUs need only
the Python standard library), then the linux64 binary is replaced by the project's own FMI
runtime (``fmu_src/fmi2_runtime``), which answers bad values and illegal calls with
fmi2Error instead of pythonfmu's fmi2Fatal, and the plant's compiled step is put beside it.
``auto`` falls back to pythonfmu's binary, with a warning, where no C compiler is found."""
from __future__ import annotations

import os
import shutil
import sys
import tempfile
import warnings
from pathlib import Path

from .documentation import add_icon, write_documentation
from .sources import FMUS, PACKAGE

DEFAULT_DEST = Path("build") / "fmus"
OPTIONS = dict(needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True)
"""needsExecutionTool: FMI 2.0 sets it where "a tool is needed to execute the model and the FMU
just contains the communication to this tool".  These FMUs contain the model (its Python
sources in resources/) and the binary that runs it in a CPython library loaded into the
host's process; no tool is coupled, hence false (documentation/index.html says what is needed).
No sources/ folder: FMI 2.0 means it for C sources that build the FMU's binary by themselves;
the runtime's C sources need Python's headers and a libpython, so a host could not build the
FMU from them (they are in the project's fmu_src/fmi2_runtime)."""
RUNTIMES = ("auto", "native", "pythonfmu")


def build(dest: Path | str = DEFAULT_DEST, runtime: str = "auto") -> dict:
    """Build the FMUs (plant, controller and, for SSP-driven masters, the reference
    trajectory) into ``dest``; returns {role: path of the .fmu}.

    ``runtime``: ``native`` (the project's linux64 binary, an error if it cannot be
    compiled), ``pythonfmu`` (pythonfmu's binary) or ``auto`` (native where possible)."""
    if runtime not in RUNTIMES:
        raise ValueError(f"runtime {runtime!r}: one of {', '.join(RUNTIMES)}")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = {}
    path_before, modules_before = list(sys.path), set(sys.modules)
    try:
        _build_into(dest, out, runtime)
    finally:
        # pythonfmu imports the scripts by their bare names and leaves the script folder on
        # sys.path: undo both, or a later FMU instance in this process would run these
        # project sources instead of its own bundled copy.
        sys.path[:] = path_before
        stems = tuple(s.stem for s in FMUS.values())
        for name in set(sys.modules) - modules_before:
            if name.startswith(stems) or name.startswith(tuple("_" + s for s in stems)):
                del sys.modules[name]
    return out


def _native_runtime(tmp: Path, runtime: str) -> Path | None:
    """The compiled runtime, or None for pythonfmu's binary."""
    if runtime == "pythonfmu":
        return None
    from fmu_src.fmi2_runtime import RuntimeBuildError, compile_runtime
    try:
        return compile_runtime(tmp / "runtime")
    except RuntimeBuildError as e:
        if runtime == "native":
            raise
        warnings.warn(f"the FMUs keep pythonfmu's binary (bad calls give fmi2Fatal, not fmi2Error): {e}")
        return None


def _compiled_plant_step(tmp: Path) -> Path | None:
    """The plant's doStep compiled for the plant FMU's binaries/linux64, or None with a
    warning: the FMU then runs the Python step (same results, several times slower)."""
    from fmu_src.fmi2_runtime import RuntimeBuildError, platform_folder
    from fmu_src.pneumatic_impedance.plant import compiled
    try:
        platform_folder()
        return compiled.compile_library(tmp / "plant_step")
    except (RuntimeBuildError, compiled.CompileError) as e:
        warnings.warn(f"the plant FMU runs its Python step (the compiled one could not be built): {e}")
        return None


def _add_plant_step(fmu: Path, library: Path) -> None:
    """Put the compiled plant step beside the FMU's linux64 binary, where the plant finds it."""
    import zipfile
    with zipfile.ZipFile(fmu, "a", zipfile.ZIP_DEFLATED) as z:
        z.write(library, "binaries/linux64/" + library.name)


def _build_into(dest: Path, out: dict, runtime: str) -> None:
    from pythonfmu.builder import FmuBuilder
    from fmu_src.fmi2_runtime import install

    with tempfile.TemporaryDirectory(prefix="zb_fmu_") as tmp, \
            tempfile.TemporaryDirectory(dir=dest, prefix=".building-") as staging:
        library = _native_runtime(Path(tmp), runtime)
        plant_step = _compiled_plant_step(Path(tmp))
        # copy the package without caches, so the FMU holds sources only
        pkg = Path(tmp) / PACKAGE.name
        shutil.copytree(PACKAGE, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        for role, script in FMUS.items():
            docs = Path(tmp) / f"doc_{role}"
            write_documentation(script, docs)
            # built and finished beside the destination, then renamed into place: a build
            # that is killed never leaves a broken .fmu where a host would load it
            built = Path(FmuBuilder.build_FMU(script, dest=staging, project_files=[pkg],
                                              documentation_folder=docs, **OPTIONS))
            if library is not None:
                install(built, library)
            add_icon(built, role)
            if role == "plant" and plant_step is not None:
                _add_plant_step(built, plant_step)
            out[role] = dest / built.name
            os.replace(built, out[role])
