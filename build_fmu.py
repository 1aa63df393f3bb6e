"""Build the FMUs (plant, controller, reference trajectory).

    python build_fmu.py [--dest build/fmus] [--runtime auto|native|pythonfmu]

pythonfmu packages each FMU: its slave script and its own copy of the plain-Python
package ``fmu_src/pneumatic_impedance``; numpy/scipy are not needed by the FMUs, only
the Python standard library.  The linux64 binary is then replaced by the project's own
FMI runtime (``fmu_src/fmi2_runtime``), which answers bad values and illegal calls with
fmi2Error instead of pythonfmu's fmi2Fatal; ``auto`` falls back to pythonfmu's binary,
with a warning, where no C compiler is found.  The FMUs run in any process that has
Python 3 loaded (see docs/integration.md).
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


FMU_FILES = {"plant": "PneumaticPlant.fmu", "controller": "ImpedanceController.fmu",
             "reference": "ReferenceTrajectory.fmu"}
"""FMU role -> the file the build writes (named after the slave class)."""
MANIFEST = "built-from.json"
"""In a build folder: the digest of the sources the FMUs there were built from, and each
FMU file's SHA-256 (so a file changed or placed there by a user is recognised as not ours)."""


class ForeignFileError(RuntimeError):
    """A file in the build folder that this project did not build there: never overwritten."""


def sources_digest() -> str:
    """SHA-256 over everything an FMU is built from: the model package, the slave scripts,
    the C runtime and this build script.  (The FMUs' GUID and version carry the digest of
    the Python sources; this one also covers the binary's sources.)"""
    import hashlib
    h = hashlib.sha256()
    files = sorted(PACKAGE.rglob("*.py")) + sorted(PACKAGE.rglob("*.[ch]")) + sorted(FMUS.values()) \
        + sorted((SRC / "fmi2_runtime").glob("*.[ch]")) \
        + sorted((SRC / "fmi2_runtime").glob("*.py")) + [Path(__file__).resolve()]
    for f in files:
        if "__pycache__" in f.parts:
            continue
        h.update(f.relative_to(SRC.parent).as_posix().encode())
        h.update(f.read_bytes())
    return h.hexdigest()


def _built_by_us(path: Path) -> bool:
    """An FMU from a build folder without a manifest (an older build): ours if its
    modelDescription carries this project's version stamp (``<version>+<digest>``)."""
    import re
    try:
        from fmpy import read_model_description
        md = read_model_description(str(path))
    except Exception:  # noqa: BLE001 - not an FMU at all: not ours
        return False
    return bool(re.fullmatch(r"[0-9][0-9.]*\+[0-9a-f]{10}", md.version or "")) and \
        md.modelName == path.stem


def _file_sha(path: Path) -> str:
    import hashlib
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def current_fmus(dest: Path | str = DEFAULT_DEST, rebuild: bool = False, runtime: str = "auto") -> tuple:
    """({role: path}, built): the FMUs in ``dest``, reused while the sources' digest matches
    the one they were built from, built otherwise (or when ``rebuild``).  A file in ``dest``
    that this function did not write (or that changed since) is never overwritten:
    ForeignFileError names it."""
    import json
    dest = Path(dest)
    manifest = dest / MANIFEST
    try:
        known = json.loads(manifest.read_text()) if manifest.is_file() else {}
    except ValueError:
        known = {}
    ours = {name: sha for name, sha in known.get("files", {}).items()}
    paths = {role: dest / name for role, name in FMU_FILES.items()}
    intact = all(p.is_file() and ours.get(p.name) == _file_sha(p) for p in paths.values())
    digest = sources_digest()
    if intact and not rebuild and known.get("digest") == digest:
        return paths, False
    for p in paths.values():
        if p.exists() and ours.get(p.name) != _file_sha(p) and not (not known and _built_by_us(p)):
            raise ForeignFileError(f"{p} was not built here or has changed since: it is not overwritten "
                                   f"(move it away, or run it with --plant/--controller)")
    fmus = build(dest, runtime)
    dest.mkdir(parents=True, exist_ok=True)
    record = {"digest": digest, "files": {Path(p).name: _file_sha(p) for p in fmus.values()}}
    tmp = manifest.with_name(manifest.name + ".tmp")
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    tmp.replace(manifest)
    return fmus, True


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


def _model_info(script: Path) -> tuple:
    """(model name, description) of a slave script: its Fmi2Slave class, read without importing it."""
    import ast
    tree = ast.parse(Path(script).read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.ClassDef) and any(getattr(b, "id", "") == "Fmi2Slave" for b in node.bases):
            description = ""
            for item in node.body:
                if isinstance(item, ast.Assign) and any(getattr(t, "id", "") == "description" for t in item.targets):
                    description = ast.literal_eval(item.value)
            return node.name, description
    raise ValueError(f"{script} defines no Fmi2Slave class")


TIMING_CONTRACT = (
    "Co-simulation (FMI 2.0). Inputs are held over each communication step [t, t+h). After "
    "fmi2DoStep(t, h) the outputs are those at t+h; an output listed under 'depends directly on' "
    "changes with those inputs at the same instant, so a master reads it after setting them; every "
    "other output is final once fmi2DoStep returns.")


def write_documentation(script: Path, folder: Path) -> None:
    """documentation/index.html of an FMU: titled with the model name; its ports and parameters
    with units and ranges, and the timing contract, all from the variable declarations."""
    import html

    role = next(r for r, s in FMUS.items() if s == script)
    decls = list(_declarations()[role])
    name, description = _model_info(script)
    folder.mkdir(parents=True, exist_ok=True)
    esc = html.escape

    def table(rows, head):
        cells = "".join(f"<th>{esc(h)}</th>" for h in head)
        body = "".join("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in r) + "</tr>" for r in rows)
        return f"<table border='1' cellspacing='0' cellpadding='3'><tr>{cells}</tr>{body}</table>"

    def rng(v):
        lo = "(" if v.strict_min else "["
        hi = ")" if v.strict_max else "]"
        return "" if v.min is None and v.max is None else f"{lo}{v.min:g}, {v.max:g}{hi}" \
            if v.min is not None and v.max is not None else ""

    ports = [(v.name, v.causality, v.unit, "" if v.start is None else v.start, ", ".join(v.depends_on) or "-",
              v.description)
             for v in decls if v.causality in ("input", "output")]
    params = [(v.name, v.unit, v.start, rng(v), v.description) for v in decls if v.causality == "parameter"]
    timing = [(v.name, v.start, v.description) for v in decls if v.group == "timing"]
    page = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(name)}</title></head><body>",
            f"<h1>{esc(name)}</h1><p>{esc(description)}</p>",
            "<h2>Ports</h2>", table(ports, ["name", "causality", "unit", "start", "depends directly on",
                                            "description"]),
            "<h2>Timing contract</h2>", f"<p>{esc(TIMING_CONTRACT)}</p>"]
    if timing:
        page.append(table(timing, ["parameter", "default", "meaning"]))
    page += ["<h2>Parameters</h2>", table(params, ["name", "unit", "default", "range", "description"]),
             "<h2>Conventions</h2><p>Positive x extends the rod; positive force pushes toward +x; valve "
             "command 0..10 V, 5 V closed, above 5 V supply to the chamber. Pressures absolute, SI units.</p>",
             "<h2>What the FMU needs</h2><p>The model is the Python package in <code>resources/</code>; the "
             "linux64 binary runs it in a CPython 3 interpreter that it loads into the host's process "
             "(only the standard library is used). No other tool is coupled, hence "
             "needsExecutionTool=\"false\".</p>",
             "</body></html>"]
    (folder / "index.html").write_text("\n".join(page), encoding="utf-8")


def icon(role: str) -> bytes:
    """model.png of an FMU: a small drawing of what it is (cylinder, controller, trajectory)."""
    import io

    import matplotlib
    matplotlib.use("Agg")
    from matplotlib.figure import Figure
    from matplotlib.patches import FancyBboxPatch, Rectangle

    fig = Figure(figsize=(1.28, 1.28), dpi=100)
    ax = fig.add_axes([0, 0, 1, 1])
    ax.set_xlim(0, 1)
    ax.set_ylim(0, 1)
    ax.axis("off")
    if role == "plant":                      # barrel, piston, rod, two ports
        ax.add_patch(Rectangle((0.08, 0.35), 0.6, 0.3, fill=False, lw=2))
        ax.add_patch(Rectangle((0.36, 0.36), 0.06, 0.28, color="0.3"))
        ax.add_patch(Rectangle((0.42, 0.47), 0.5, 0.06, color="0.3"))
        for x in (0.16, 0.6):
            ax.plot([x, x], [0.65, 0.8], color="tab:blue", lw=2)
        ax.text(0.38, 0.12, "plant", ha="center", fontsize=9)
    elif role == "controller":               # a block with the impedance law inside
        ax.add_patch(FancyBboxPatch((0.12, 0.28), 0.76, 0.44, boxstyle="round,pad=0.02", fill=False, lw=2))
        ax.text(0.5, 0.5, "m b k", ha="center", va="center", fontsize=12)
        ax.annotate("", (0.12, 0.5), (0.0, 0.5), arrowprops=dict(arrowstyle="->", lw=1.5))
        ax.annotate("", (1.0, 0.5), (0.88, 0.5), arrowprops=dict(arrowstyle="->", lw=1.5))
        ax.text(0.5, 0.12, "controller", ha="center", fontsize=9)
    else:                                    # ramp and hold
        ax.plot([0.08, 0.3, 0.7, 0.92], [0.3, 0.3, 0.75, 0.75], color="tab:red", lw=2.5)
        ax.plot([0.08, 0.92], [0.2, 0.2], color="0.4", lw=1)
        ax.text(0.5, 0.05, "reference", ha="center", fontsize=9)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    return buf.getvalue()


def add_icon(fmu: Path, role: str) -> None:
    """Put ``model.png`` at the FMU's root (FMI 2.0: the FMU's icon), replacing one there."""
    import zipfile
    fmu = Path(fmu)
    tmp = fmu.with_suffix(".icon.tmp")
    with zipfile.ZipFile(fmu) as src, zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as dst:
        for info in src.infolist():
            if info.filename != "model.png":
                dst.writestr(info, src.read(info.filename))
        dst.writestr("model.png", icon(role))
    tmp.replace(fmu)


VARIABLES_DOC = Path(__file__).resolve().parent / "docs" / "variables.md"
"""The generated reference of every FMU variable (``python build_fmu.py --docs``)."""


def variables_markdown() -> str:
    """docs/variables.md, whole: the sign conventions and every FMU's variables, from the
    declarations and ``conventions.py`` (the file is generated, never edited by hand)."""
    from fmu_src.pneumatic_impedance import conventions
    from fmu_src.pneumatic_impedance.declarations import markdown_table
    decls = _declarations()
    doc = conventions.__doc__.split("\n", 1)[1].strip("\n")
    titles = {"plant": "PneumaticPlant", "controller": "ImpedanceController", "reference": "ReferenceTrajectory"}
    parts = ["# Variables", "",
             "<!-- generated by build_fmu.py --docs from the declarations: do not edit -->", "",
             "Every variable of the three FMUs, generated from the declarations in",
             "`fmu_src/pneumatic_impedance/` (`plant/variables.py`, `controller/variables.py`,",
             "`trajectory_variables.py`) by `python build_fmu.py --docs`. The same declarations",
             "feed the FMUs, their modelDescription and the range checks. Ranges: `(` and `)`",
             "exclude a bound, `[` and `]` include it. Pressures are absolute. Where the",
             "defaults come from: [parameters.md](parameters.md).", "",
             "## Sign conventions", "",
             "Written once, in `fmu_src/pneumatic_impedance/conventions.py`.", "",
             "```text", doc, "```", ""]
    for role, title in titles.items():
        parts += [f"## {title}", "", markdown_table(decls[role]), ""]
    return "\n".join(parts)


def update_variables_doc(path: Path = VARIABLES_DOC) -> bool:
    """Write docs/variables.md if it is missing or stale; True if it changed."""
    new = variables_markdown()
    old = path.read_text(encoding="utf-8") if path.exists() else None
    if new != old:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(new, encoding="utf-8")
    return new != old


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dest", default=str(DEFAULT_DEST), help="output folder (default: %(default)s)")
    parser.add_argument("--runtime", choices=RUNTIMES, default="auto",
                        help="FMI binary: the project's (native), pythonfmu's, or native where "
                             "a C compiler is found (default: %(default)s)")
    parser.add_argument("--docs", "--readme", dest="docs", action="store_true",
                        help="regenerate docs/variables.md (variables and sign conventions) instead")
    args = parser.parse_args(argv)
    if args.docs:
        changed = update_variables_doc()
        print("docs/variables.md " + ("updated" if changed else "already current"))
        return 0
    for role, path in build(args.dest, args.runtime).items():
        print(f"{role}: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
