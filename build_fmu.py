"""Build both FMUs (plant and controller) with pythonfmu.

    python build_fmu.py [--dest build/fmus]

Each FMU bundles its slave script and its own copy of the plain-Python package
``fmu_src/pneumatic_impedance``; numpy/scipy are not needed by the FMUs, only the
Python standard library.  The FMUs run in any process that has Python 3 loaded
(see README, "Using the controller FMU in your own system model").
"""
from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
from pathlib import Path

SRC = Path(__file__).resolve().parent / "fmu_src"
if not SRC.is_dir():  # installed (non-editable): the sources live in the installed package
    import fmu_src as _installed
    SRC = Path(_installed.__file__).resolve().parent
PACKAGE = SRC / "pneumatic_impedance"
FMUS = {"plant": SRC / "pneumatic_plant_fmu.py",
        "controller": SRC / "impedance_controller_fmu.py"}
"""FMU role -> slave script; the FMU file is named after the slave class."""
DEFAULT_DEST = Path("build") / "fmus"
OPTIONS = dict(needsExecutionTool=False, canGetAndSetFMUstate=True, canSerializeFMUstate=True)


def build(dest: Path | str = DEFAULT_DEST) -> dict:
    """Build both FMUs into ``dest``; returns {role: path of the .fmu}."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    out = {}
    path_before, modules_before = list(sys.path), set(sys.modules)
    try:
        _build_into(dest, out)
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


def _build_into(dest: Path, out: dict) -> None:
    from pythonfmu.builder import FmuBuilder

    with tempfile.TemporaryDirectory(prefix="zb_fmu_") as tmp:
        # copy the package without caches, so the FMU holds sources only
        pkg = Path(tmp) / PACKAGE.name
        shutil.copytree(PACKAGE, pkg, ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        for role, script in FMUS.items():
            docs = Path(tmp) / f"doc_{role}"
            write_documentation(script, docs)
            out[role] = Path(FmuBuilder.build_FMU(script, dest=dest, project_files=[pkg],
                                                  documentation_folder=docs, **OPTIONS))


def write_documentation(script: Path, folder: Path) -> None:
    """documentation/index.html of an FMU: its variables with units and ranges."""
    import html

    sys.path.insert(0, str(SRC.parent))
    try:
        from fmu_src.pneumatic_impedance.declarations import markdown_table
        from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
        from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
    finally:
        sys.path.pop(0)
    decls = PLANT_VARIABLES if "plant" in script.stem else CONTROLLER_VARIABLES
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


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dest", default=str(DEFAULT_DEST), help="output folder (default: %(default)s)")
    args = parser.parse_args(argv)
    for role, path in build(args.dest).items():
        print(f"{role}: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
