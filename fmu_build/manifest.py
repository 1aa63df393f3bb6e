"""A build folder's manifest, ``built-from.json``: the digest of the sources its FMUs were
built from and each FMU file's SHA-256.  ``current_fmus`` reuses the FMUs while the
sources are unchanged, rebuilds them otherwise, and never overwrites a file in the folder
that the build did not write there (or that changed since)."""
from __future__ import annotations

from pathlib import Path

from .build import DEFAULT_DEST, build
from .sources import FMU_FILES, FMUS, PACKAGE, SRC

MANIFEST = "built-from.json"
"""In a build folder: the digest of the sources the FMUs there were built from, and each
FMU file's SHA-256 (so a file changed or placed there by a user is recognised as not ours)."""
BUILDER = Path(__file__).resolve().parent
"""This package: the build's own code is part of what the FMUs are built from."""
OTHER_BUILDERS = ("standalone.py",)
"""This package's builders of other kinds of FMU: not part of what the Python FMUs are built from."""


class ForeignFileError(RuntimeError):
    """A file in the build folder that this project did not build there: never overwritten."""


def sources_digest() -> str:
    """SHA-256 over everything an FMU is built from: the model package, the slave scripts,
    the C runtime and its Python part, and the build's own code (this package).  (The FMUs'
    GUID and version carry the digest of the Python sources; this one also covers the
    binary's sources.)"""
    import hashlib
    h = hashlib.sha256()
    files = sorted(PACKAGE.rglob("*.py")) + sorted(PACKAGE.rglob("*.[ch]")) + sorted(FMUS.values()) \
        + sorted((SRC / "fmi2_runtime").glob("*.[ch]")) \
        + sorted((SRC / "fmi2_runtime").glob("*.py")) \
        + sorted(f for f in BUILDER.glob("*.py") if f.name not in OTHER_BUILDERS)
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
    dest = Path(dest)
    return reuse(dest, {role: dest / name for role, name in FMU_FILES.items()}, sources_digest(),
                 lambda: build(dest, runtime), rebuild, _built_by_us)


def reuse(dest: Path, paths: dict, digest: str, build_all, rebuild: bool = False, built_by_us=None) -> tuple:
    """({role: path}, built) for any kind of FMU: ``paths`` {role: the file the build writes}
    are reused while ``dest``'s manifest records ``digest`` and their SHA-256s, else
    ``build_all()`` ({role: path}) builds them and the manifest is written anew.  A file
    there that the manifest does not record as ours is refused (ForeignFileError), except,
    in a folder without a manifest, one that ``built_by_us(path)`` recognises."""
    import json
    dest = Path(dest)
    manifest = dest / MANIFEST
    try:
        known = json.loads(manifest.read_text()) if manifest.is_file() else {}
    except ValueError:
        known = {}
    ours = {name: sha for name, sha in known.get("files", {}).items()}
    intact = all(p.is_file() and ours.get(p.name) == _file_sha(p) for p in paths.values())
    if intact and not rebuild and known.get("digest") == digest:
        return dict(paths), False
    for p in paths.values():
        if p.exists() and ours.get(p.name) != _file_sha(p) and \
                not (not known and built_by_us is not None and built_by_us(p)):
            raise ForeignFileError(f"{p} was not built here or has changed since: it is not overwritten "
                                   f"(move it away, or run it with --plant/--controller)")
    fmus = build_all()
    dest.mkdir(parents=True, exist_ok=True)
    record = {"digest": digest, "files": {Path(p).name: _file_sha(p) for p in fmus.values()}}
    tmp = manifest.with_name(manifest.name + ".tmp")
    tmp.write_text(json.dumps(record, indent=1) + "\n")
    tmp.replace(manifest)
    return fmus, True
