"""Build the FMUs (plant, controller, reference trajectory).

    python build_fmu.py [--dest build/fmus] [--runtime auto|native|pythonfmu]

pythonfmu packages each FMU: its slave script and its own copy of the plain-Python
package ``fmu_src/pneumatic_impedance``; numpy/scipy are not needed by the FMUs, only
the Python standard library.  The linux64 binary is then replaced by the project's own
FMI runtime (``fmu_src/fmi2_runtime``), which answers bad values and illegal calls with
fmi2Error instead of pythonfmu's fmi2Fatal; ``auto`` falls back to pythonfmu's binary,
with a warning, where no C compiler is found.  The FMUs run in any process that has
Python 3 loaded (see README, "Using the controller FMU in your own system model").
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import warnings
from pathlib import Path

SRC = Path(__file__).resolve().parent / "fmu_src"
if not SRC.is_dir():  # installed (non-editable): the sources live in the installed package
    import fmu_src as _installed
    SRC = Path(_installed.__file__).resolve().parent
PACKAGE = SRC / "pneumatic_impedance"
FMUS = {"plant": SRC / "pneumatic_plant_fmu.py",
        "controller": SRC / "impedance_controller_fmu.py",
        "reference": SRC / "reference_trajectory_fmu.py"}
"""FMU role -> slave script; the FMU file is named after the slave class."""
DEFAULT_DEST = Path("build") / "fmus"
OPTIONS = dict(needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True)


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


def _build_into(dest: Path, out: dict, runtime: str) -> None:
    from pythonfmu.builder import FmuBuilder
    from fmu_src.fmi2_runtime import install

    with tempfile.TemporaryDirectory(prefix="zb_fmu_") as tmp, \
            tempfile.TemporaryDirectory(dir=dest, prefix=".building-") as staging:
        library = _native_runtime(Path(tmp), runtime)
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
            out[role] = dest / built.name
            os.replace(built, out[role])


def _declarations() -> dict:
    """FMU role -> its variable declarations, imported from the sources being built."""
    sys.path.insert(0, str(SRC.parent))
    try:
        from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
        from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
        from fmu_src.pneumatic_impedance.trajectory_variables import TRAJECTORY_VARIABLES
    finally:
        sys.path.pop(0)
    return {"plant": PLANT_VARIABLES, "controller": CONTROLLER_VARIABLES, "reference": TRAJECTORY_VARIABLES}


def write_documentation(script: Path, folder: Path) -> None:
    """documentation/index.html of an FMU: its variables with units and ranges."""
    import html

    from fmu_src.pneumatic_impedance.declarations import markdown_table
    decls = _declarations()[next(r for r, s in FMUS.items() if s == script)]
    folder.mkdir(parents=True, exist_ok=True)
    rows = markdown_table(decls).splitlines()
    cells = [[c.strip().strip("`") for c in r.strip("|").split(" | ")] for r in rows if not r.startswith("|---")]
    body = "\n".join("<tr>" + "".join(f"<{'th' if i == 0 else 'td'}>{html.escape(c)}</{'th' if i == 0 else 'td'}>"
                                      for c in row) + "</tr>" for i, row in enumerate(cells))
    (folder / "index.html").write_text(
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{script.stem}</title></head><body>"
        f"<h1>{script.stem}</h1><p>Sign conventions: positive x extends the rod; positive force pushes "
        f"toward +x; valve command 0..10 V, 5 V closed, above 5 V supply to chamber. Pressures absolute.</p>"
        f"<table border='1'>{body}</table></body></html>", encoding="utf-8")


README_MARK = "<!-- generated by build_fmu.py --readme: {} -->"


def readme_sections() -> dict:
    """The README's generated sections: sign conventions and both FMUs' variables."""
    from fmu_src.pneumatic_impedance import conventions
    from fmu_src.pneumatic_impedance.declarations import markdown_table
    decls = _declarations()
    doc = conventions.__doc__.split("\n", 1)[1].strip("\n")
    return {"conventions": "```text\n" + doc + "\n```",
            "plant-variables": markdown_table(decls["plant"]),
            "controller-variables": markdown_table(decls["controller"])}


def update_readme(path: Path) -> bool:
    """Rewrite the generated sections of the README in place; True if it changed."""
    text = path.read_text(encoding="utf-8")
    new = text
    for key, body in readme_sections().items():
        mark = README_MARK.format(key)
        head, sep, rest = new.partition(mark + "\n")
        if not sep:
            raise ValueError(f"{path} lacks the marker line {mark!r}")
        _, sep2, tail = rest.partition(mark.replace("-->", "end -->"))
        if not sep2:
            raise ValueError(f"{path} lacks the end marker of {key!r}")
        new = head + mark + "\n" + body + "\n" + mark.replace("-->", "end -->") + tail
    if new != text:
        path.write_text(new, encoding="utf-8")
    return new != text


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dest", default=str(DEFAULT_DEST), help="output folder (default: %(default)s)")
    parser.add_argument("--runtime", choices=RUNTIMES, default="auto",
                        help="FMI binary: the project's (native), pythonfmu's, or native where "
                             "a C compiler is found (default: %(default)s)")
    parser.add_argument("--readme", action="store_true",
                        help="regenerate the README's variable tables and sign conventions instead")
    args = parser.parse_args(argv)
    if args.readme:
        changed = update_readme(Path(__file__).resolve().parent / "README.md")
        print("README.md " + ("updated" if changed else "already current"))
        return 0
    for role, path in build(args.dest, args.runtime).items():
        print(f"{role}: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
