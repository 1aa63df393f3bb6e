"""The standalone FMUs: the FMI 2.0 layer in C (``fmu_src/fmi2_native/fmi2_native.c``)
compiled with one model's C (``fmu_src/fmi2_native/generate.MODELS``), no Python inside.

    python -m fmu_build.standalone [--dest build/fmus/c] [--no-win64] [role ...]

``build_native(dest, roles)`` writes ``<ModelName>.fmu`` for every role whose C exists (a
role without it is skipped with a one-line note); ``current_standalone_fmus(dest)`` reuses
them while what they are built from is unchanged (``manifest``'s rules: ``built-from.json``,
a file the build did not write is never overwritten).  Each FMU holds:

- ``modelDescription.xml``, written from the declarations as the Python FMU's is (the same
  variables, value references, units, ranges, starts, causalities, variabilities, model
  structure, default experiment, log categories, model name and modelIdentifier), with its
  own GUID (a digest of the C sources) and ``needsExecutionTool="false"``;
- ``binaries/linux64/<id>.so`` (the C compiler on PATH) and ``binaries/win64/<id>.dll``
  (x86_64-w64-mingw32-gcc where it is on PATH, else left out with a note; libgcc linked
  statically, so the DLL needs nothing beyond KERNEL32 and the C runtime);
- ``sources/``: every C file and header the binary is compiled from (the generated
  variables header too), so ``cc -shared -fPIC sources/*.c -o <id>.so`` builds it alone,
  with ``sources/buildDescription.xml`` (FMI 3.0's form) listing them;
- ``documentation/index.html``: what the FMU is, its ports and parameters.
"""
from __future__ import annotations

import argparse
import ast
import datetime
import hashlib
import html
import os
import re
import shutil
import subprocess
import sys
import tempfile
import uuid
import zipfile
from pathlib import Path
from xml.dom import minidom
from xml.etree.ElementTree import Element, SubElement, tostring

from fmu_src.c_compiler import find_compiler
from fmu_src.fmi2_native.generate import HERE, MODELS, PACKAGE, NativeModel, variables_header
from fmu_src.pneumatic_impedance import __version__
from fmu_src.pneumatic_impedance.model_description import extend_model_description

SRC = HERE.parent
DEFAULT_DEST = Path("build") / "fmus" / "c"
"""Beside the Python FMUs (``build.DEFAULT_DEST``), in their folder's ``c/``."""
LAYER_SOURCES = (HERE / "fmi2_native.c", HERE / "nm_context.c")
INCLUDE_DIRS = (HERE, PACKAGE / "native", PACKAGE / "plant" / "native")
SCRIPTS = {"controller": SRC / "impedance_controller_fmu.py", "plant": SRC / "pneumatic_plant_fmu.py",
           "reference": SRC / "reference_trajectory_fmu.py"}
"""FMU role -> the Python FMU's script (its description, author, license, default experiment)."""
CFLAGS = ("-O2", "-std=c99", "-fno-builtin", "-ffp-contract=off", "-fno-fast-math", "-Wall", "-Wextra")
"""As compiled_model.CFLAGS: no fused multiply-add, libm's own functions."""
MINGW = "x86_64-w64-mingw32-gcc"
LOG_CATEGORIES = (("logStatusWarning", "Log messages with fmi2Warning status."),
                  ("logStatusDiscard", "Log messages with fmi2Discard status."),
                  ("logStatusError", "Log messages with fmi2Error status."),
                  ("logStatusFatal", "Log messages with fmi2Fatal status."),
                  ("logAll", "Log all messages."))
"""The Python FMU's (pythonfmu's Fmi2Slave.log_categories), in its order."""
GENERATION_TOOL = "pneumatic-impedance standalone FMI 2.0 layer (C, no Python)"
FMU_HEADER = "nm_fmu.h"
_INCLUDE = re.compile(r'^\s*#\s*include\s*"([^"]+)"', re.M)


class BuildError(RuntimeError):
    """A model's C did not compile."""


def _note(text: str) -> None:
    print(text, file=sys.stderr)


# --- what goes into the FMU ------------------------------------------------------------
def source_files(model: NativeModel, generated: Path) -> list:
    """Every file the FMU's binary is compiled from: the layer's and the model's C files,
    then each header they include (found beside the including file, in the generated
    folder or in the include folders), in a stable order; names must be unique."""
    c_files = [*LAYER_SOURCES, *model.sources]
    found, todo = {}, list(c_files)
    while todo:
        path = Path(todo.pop(0))
        if path.name in found:
            if found[path.name].resolve() != path.resolve():
                raise BuildError(f"two source files named {path.name}: {found[path.name]} and {path}")
            continue
        found[path.name] = path
        for name in _INCLUDE.findall(path.read_text(encoding="utf-8")):
            if name == FMU_HEADER:
                continue                 # written after the digest of all the others
            for folder in (path.parent, generated, *INCLUDE_DIRS):
                if (folder / name).is_file():
                    todo.append(folder / name)
                    break
            else:
                raise BuildError(f"{path.name} includes {name}, found nowhere")
    return [found[p.name] for p in c_files] + sorted((p for n, p in found.items() if p not in c_files),
                                                     key=lambda p: p.name)


def digest(files) -> str:
    h = hashlib.sha256()
    for f in files:
        h.update(Path(f).name.encode())
        h.update(Path(f).read_bytes())
    return h.hexdigest()


def fmu_header(guid: str) -> str:
    return (f"/* written by fmu_build/standalone.py: the FMU's GUID (checked by fmi2Instantiate and\n"
            f" * in serialized states) */\n#ifndef NM_FMU_H\n#define NM_FMU_H\n#define NM_GUID \"{guid}\"\n#endif\n")


def script_info(role: str) -> dict:
    """description, author, license, default_step and default_stop of the Python FMU's slave
    class, read from its script without importing it (defaults: DeclaredSlave's)."""
    info = {"description": None, "author": None, "license": None, "default_step": 1e-3, "default_stop": 4.0}
    if role not in SCRIPTS:            # a model with no Python FMU (a test's)
        return info
    tree = ast.parse(SCRIPTS[role].read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.Assign):
                    for target in item.targets:
                        if getattr(target, "id", None) in info:
                            info[target.id] = ast.literal_eval(item.value)
    return info


def model_description(role: str, guid: str, version: str, sources: list, date: str | None = None) -> str:
    """modelDescription.xml of ``role``'s standalone FMU, as the Python FMU writes its own
    (pythonfmu's to_xml, completed by model_description.extend_model_description)."""
    model, info = MODELS[role], script_info(role)
    decls = list(model.declarations)
    attrib = dict(fmiVersion="2.0", modelName=model.model_name, guid=guid, generationTool=GENERATION_TOOL,
                  generationDateAndTime=date or datetime.datetime.now(datetime.timezone.utc).isoformat(
                      timespec="seconds"),
                  variableNamingConvention="structured")
    for key in ("description", "author", "license"):
        if info[key] is not None:
            attrib[key] = info[key]
    attrib["version"] = version
    root = Element("fmiModelDescription", attrib)
    cs = SubElement(root, "CoSimulation", dict(
        needsExecutionTool="false", canHandleVariableCommunicationStepSize="true", canInterpolateInputs="false",
        canBeInstantiatedOnlyOncePerProcess="false", canGetAndSetFMUstate="true", canSerializeFMUstate="true",
        modelIdentifier=model.model_name, canNotUseMemoryManagementFunctions="true",
        providesDirectionalDerivative="false"))
    files = SubElement(cs, "SourceFiles")
    for f in sources:
        if f.suffix == ".c":
            SubElement(files, "File", name=f.name)
    categories = SubElement(root, "LogCategories")
    for name, description in LOG_CATEGORIES:
        SubElement(categories, "Category", name=name, description=description)
    SubElement(root, "DefaultExperiment", startTime=str(0.0), stopTime=str(float(info["default_stop"])),
               stepSize=str(float(info["default_step"])))
    variables = SubElement(root, "ModelVariables")
    for vr, v in enumerate(decls):
        sv = SubElement(variables, "ScalarVariable", dict(name=v.name, valueReference=str(vr),
                                                          description=v.description, causality=v.causality,
                                                          variability=v.fmi_variability))
        start = {}
        if v.causality in ("parameter", "input"):
            start["start"] = (f"{v.start:.16g}" if v.type == "Real" else str(bool(v.start)).lower()
                              if v.type == "Boolean" else str(int(v.start)))
        SubElement(sv, v.type, start)
    structure = SubElement(root, "ModelStructure")
    if any(v.causality == "output" for v in decls):
        SubElement(structure, "Outputs")
    extend_model_description(root, decls)
    text = minidom.parseString(tostring(root, encoding="unicode")).toprettyxml(indent="\t", encoding="UTF-8")
    return text.decode("utf-8")


def build_description(model: NativeModel, sources: list) -> str:
    """sources/buildDescription.xml in FMI 3.0's form."""
    files = "\n".join(f'      <SourceFile name="{f.name}"/>' for f in sources if f.suffix == ".c")
    return (f'<?xml version="1.0" encoding="UTF-8"?>\n<fmiBuildDescription fmiVersion="3.0">\n'
            f'  <BuildConfiguration modelIdentifier="{model.model_name}">\n'
            f'    <SourceFileSet language="C99">\n{files}\n    </SourceFileSet>\n'
            f'    <Library name="m" description="the C maths library (sin, cos, floor)"/>\n'
            f'  </BuildConfiguration>\n</fmiBuildDescription>\n')


def documentation(role: str) -> str:
    """documentation/index.html: what the FMU is, its ports and parameters."""
    model, info, esc = MODELS[role], script_info(role), html.escape
    decls = list(model.declarations)

    def table(rows, head):
        cells = "".join(f"<th>{esc(h)}</th>" for h in head)
        body = "".join("<tr>" + "".join(f"<td>{esc(str(c))}</td>" for c in r) + "</tr>" for r in rows)
        return f"<table border='1' cellspacing='0' cellpadding='3'><tr>{cells}</tr>{body}</table>"

    ports = [(v.name, v.causality, v.unit, "" if v.start is None else v.start, ", ".join(v.depends_on) or "-",
              v.description) for v in decls if v.causality in ("input", "output")]
    params = [(v.name, v.unit, v.start, "" if v.min is None and v.max is None else v.range_text(), v.description)
              for v in decls if v.causality in ("parameter", "calculatedParameter")]
    return "\n".join([
        f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{esc(model.model_name)}</title></head><body>",
        f"<h1>{esc(model.model_name)}</h1><p>{esc(info['description'] or '')}</p>",
        "<h2>What this FMU is</h2><p>An FMI 2.0 co-simulation FMU compiled from C alone: the model's C and "
        "the project's FMI layer, with no Python inside and nothing to install. It answers every FMI call as "
        "the Python FMU of the same name does (the same variables, value references, range checks, messages, "
        "error state, FMU states) and gives the same outputs. Binaries: linux64 and, where built, win64; "
        "<code>sources/</code> holds every file needed to compile it again "
        "(<code>cc -shared -fPIC sources/*.c -o " + esc(model.model_name) + ".so</code>).</p>",
        "<h2>Ports</h2>", table(ports, ["name", "causality", "unit", "start", "depends directly on",
                                        "description"]),
        "<h2>Parameters</h2>", table(params, ["name", "unit", "default", "range", "description"]),
        "<h2>Timing</h2><p>Inputs are held over each communication step [t, t+h). After fmi2DoStep(t, h) "
        "the outputs are those at t+h. A step must start where the last one ended (within 1e-9 of the "
        "FMU's time).</p>",
        "</body></html>"])


# --- compiling --------------------------------------------------------------------------
def _compile(cmd: list, what: str) -> None:
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise BuildError(f"{what} did not compile:\n{done.stderr}")
    if done.stderr.strip():
        raise BuildError(f"{what} compiled with warnings:\n{done.stderr}")


def compile_linux(folder: Path, sources: list, out: Path, cc: list | None = None) -> Path:
    cc = cc or find_compiler()
    _compile([*cc, *CFLAGS, "-fPIC", "-shared", "-fvisibility=hidden", "-pthread", f"-I{folder}",
              *(str(folder / f.name) for f in sources if f.suffix == ".c"), "-o", str(out), "-lm",
              "-Wl,--no-undefined"], f"{out.name} (linux64)")
    return out


def compile_win64(folder: Path, sources: list, out: Path) -> Path:
    _compile([MINGW, *CFLAGS, "-shared", "-static-libgcc", "-s", f"-I{folder}",
              *(str(folder / f.name) for f in sources if f.suffix == ".c"), "-o", str(out), "-Wl,--no-undefined"],
             f"{out.name} (win64)")
    return out


def dll_imports(dll: Path) -> list:
    """The DLLs a win64 binary imports (x86_64-w64-mingw32-objdump -p)."""
    objdump = shutil.which("x86_64-w64-mingw32-objdump")
    if not objdump:
        return []
    text = subprocess.run([objdump, "-p", str(dll)], capture_output=True, text=True).stdout
    return re.findall(r"DLL Name:\s*(\S+)", text)


ALLOWED_IMPORTS = re.compile(r"(?i)^(kernel32|msvcrt|ucrtbase|api-ms-win-crt-[a-z0-9-]+)\.dll$")


# --- the FMU ---------------------------------------------------------------------------
class NoCompiler(BuildError):
    """No C compiler: the standalone FMUs cannot be built here."""


def build_one(role: str, dest: Path, win64: bool = True) -> Path:
    """``role``'s standalone FMU in ``dest``; returns its path."""
    model = MODELS[role]
    cc = find_compiler()
    if not cc:
        raise NoCompiler("no C compiler (cc or gcc on PATH, or CC)")
    ident = model.model_name
    with tempfile.TemporaryDirectory(prefix="nm_fmu_") as tmp:
        tmp = Path(tmp)
        generated = tmp / "generated"
        generated.mkdir()
        (generated / model.header_name).write_text(variables_header(model))
        sources = source_files(model, generated)
        sha = digest(sources)
        guid = str(uuid.uuid5(uuid.NAMESPACE_URL, f"{ident}:c:{sha}"))
        version = f"{__version__}+c.{sha[:10]}"
        root = tmp / "fmu"
        src = root / "sources"
        src.mkdir(parents=True)
        for f in sources:
            shutil.copyfile(f, src / f.name)
        (src / FMU_HEADER).write_text(fmu_header(guid))
        sources = [*sources, src / FMU_HEADER]
        (src / "buildDescription.xml").write_text(build_description(model, sources))
        (root / "modelDescription.xml").write_text(model_description(role, guid, version, sources), encoding="utf-8")
        (root / "documentation").mkdir()
        (root / "documentation" / "index.html").write_text(documentation(role), encoding="utf-8")
        (root / "binaries" / "linux64").mkdir(parents=True)
        compile_linux(src, sources, root / "binaries" / "linux64" / f"{ident}.so", cc)
        if win64 and shutil.which(MINGW):
            (root / "binaries" / "win64").mkdir(parents=True)
            dll = compile_win64(src, sources, root / "binaries" / "win64" / f"{ident}.dll")
            extra = [d for d in dll_imports(dll) if not ALLOWED_IMPORTS.match(d)]
            if extra:
                raise BuildError(f"{dll.name} imports {', '.join(extra)}: a bare Windows may lack them")
        elif win64:
            _note(f"{ident}: no {MINGW} on PATH: the FMU has no win64 binary")
        dest.mkdir(parents=True, exist_ok=True)
        staging = dest / f".{ident}.fmu.{os.getpid()}.tmp"
        with zipfile.ZipFile(staging, "w", zipfile.ZIP_DEFLATED) as z:
            for f in sorted(p for p in root.rglob("*") if p.is_file()):
                z.write(f, f.relative_to(root).as_posix())
        out = dest / f"{ident}.fmu"
        os.replace(staging, out)     # a killed build never leaves a broken .fmu in place
    return out


def build_native(dest: Path | str = DEFAULT_DEST, roles=("controller", "plant", "reference"),
                 win64: bool = True) -> dict:
    """Build the standalone FMU of each of ``roles`` whose C exists into ``dest``; returns
    {role: path of the .fmu}.  A role without C is skipped with a one-line note."""
    dest, out = Path(dest), {}
    for role in roles:
        model = MODELS[role]
        missing = [str(p) for p in model.sources if not Path(p).is_file()]
        if missing:
            _note(f"{role}: no C model yet ({', '.join(missing)}): no standalone {model.model_name}.fmu")
            continue
        out[role] = build_one(role, dest, win64)
    return out


ROLES = ("plant", "controller", "reference")
_VERSION_STAMP = re.compile(r"[0-9][0-9.]*\+c\.[0-9a-f]{10}")


def have_compiler() -> bool:
    """True where the standalone FMUs can be built (a C compiler on PATH, or CC)."""
    return bool(find_compiler())


def fmu_paths(dest: Path | str = DEFAULT_DEST, roles=ROLES) -> dict:
    """{role: the file the build writes in ``dest``} for each of ``roles`` whose C exists."""
    return {role: Path(dest) / f"{MODELS[role].model_name}.fmu" for role in roles
            if all(Path(p).is_file() for p in MODELS[role].sources)}


def sources_digest(roles=ROLES, win64: bool = True) -> str:
    """SHA-256 over everything the standalone FMUs are built from: each model's C files and
    headers (the variables header written from the declarations included), its
    modelDescription.xml, documentation and build description as they would be written (but
    for the date, GUID and version), this module, and whether a win64 binary is made."""
    h = hashlib.sha256()
    h.update(Path(__file__).read_bytes())
    h.update(f"{__version__}|{win64 and bool(shutil.which(MINGW))}".encode())
    with tempfile.TemporaryDirectory(prefix="nm_digest_") as tmp:
        for role in fmu_paths(DEFAULT_DEST, roles):
            model = MODELS[role]
            generated = Path(tmp) / role
            generated.mkdir()
            (generated / model.header_name).write_text(variables_header(model))
            sources = source_files(model, generated)
            for f in sources:
                h.update(f.name.encode())
                h.update(f.read_bytes())
            sources = [*sources, Path(FMU_HEADER)]
            for text in (model_description(role, "-", "-", sources, date="-"), documentation(role),
                         build_description(model, sources)):
                h.update(text.encode())
    return h.hexdigest()


def _built_by_us(path: Path) -> bool:
    """A standalone FMU in a folder without a manifest (an older build): ours if its
    modelDescription carries this builder's generation tool and version stamp."""
    try:
        from fmpy import read_model_description
        md = read_model_description(str(path))
    except Exception:  # noqa: BLE001 - not an FMU at all: not ours
        return False
    return md.generationTool == GENERATION_TOOL and bool(_VERSION_STAMP.fullmatch(md.version or "")) \
        and md.modelName == path.stem


def current_standalone_fmus(dest: Path | str = DEFAULT_DEST, rebuild: bool = False, roles=ROLES,
                            win64: bool = True) -> tuple:
    """({role: path}, built): the standalone FMUs in ``dest``, reused while what they are built
    from (``sources_digest``) is unchanged, built otherwise or when ``rebuild``; as
    ``manifest.current_fmus`` does for the Python FMUs (its ``built-from.json``; a file there
    that the build did not write is never overwritten: ForeignFileError).  BuildError where
    they must be built and no C compiler is found."""
    from .manifest import reuse
    dest = Path(dest)
    return reuse(dest, fmu_paths(dest, roles), sources_digest(roles, win64),
                 lambda: build_native(dest, roles, win64), rebuild, _built_by_us)


KINDS = ("python", "c")
"""The project's two kinds of FMU: the Python-backed ones (``build``, the reference) and these."""


def kind_of(fmu) -> str:
    """"c" for a standalone FMU of this builder, "python" for one packaged by pythonfmu (the
    project's Python FMUs), "other" for any other FMU (a user's)."""
    try:
        with zipfile.ZipFile(fmu) as z:
            head = z.read("modelDescription.xml")[:2000].decode("utf-8", "replace")
    except (OSError, KeyError, zipfile.BadZipFile):
        return "other"
    tool = re.search(r'generationTool="([^"]*)"', head)
    tool = html.unescape(tool.group(1)) if tool else ""
    return "c" if tool == GENERATION_TOOL else "python" if tool.startswith("PythonFMU") else "other"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="build the standalone (C, no Python) FMUs")
    parser.add_argument("roles", nargs="*", help=f"of {', '.join(MODELS)} (default: all)")
    parser.add_argument("--dest", type=Path, default=DEFAULT_DEST)
    parser.add_argument("--no-win64", action="store_true", help="leave out the win64 binary")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.roles) - set(MODELS))
    if unknown:
        parser.error(f"unknown roles {', '.join(unknown)}; known: {', '.join(MODELS)}")
    try:
        built = build_native(args.dest, tuple(args.roles or MODELS), win64=not args.no_win64)
    except BuildError as e:
        _note(str(e))
        return 1
    for role, path in built.items():
        print(f"built standalone C {role} FMU: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
