"""Build the FMUs (plant, controller, reference trajectory), both kinds.

    python build_fmu.py [--dest build/fmus] [--runtime auto|native|pythonfmu]
    python build_fmu.py --docs

pythonfmu packages each FMU: its slave script and its own copy of the plain-Python
package ``fmu_src/pneumatic_impedance``; numpy/scipy are not needed by the FMUs, only
the Python standard library.  The linux64 binary is then replaced by the project's own
FMI runtime (``fmu_src/fmi2_runtime``), which answers bad values and illegal calls with
fmi2Error instead of pythonfmu's fmi2Fatal; ``auto`` falls back to pythonfmu's binary,
with a warning, where no C compiler is found.  The FMUs run in any process that has
Python 3 loaded (see docs/integration.md).

The standalone FMUs (C alone, no Python inside; ``fmu_build.standalone``) are built into
``<dest>/c``; where no C compiler is found they are skipped with one line.

The work is done by the package ``fmu_build`` (one module per job); this script is its
command line, and the names other code imports from it stay here.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from fmu_build.build import DEFAULT_DEST, OPTIONS, RUNTIMES, _compiled_plant_step, build
from fmu_build.documentation import TIMING_CONTRACT, add_icon, icon, write_documentation
from fmu_build.manifest import MANIFEST, ForeignFileError, current_fmus, sources_digest
from fmu_build.sources import FMU_FILES, FMUS, PACKAGE, SRC
from fmu_build.standalone import KINDS, NoCompiler, current_standalone_fmus, kind_of
from fmu_build.variables_doc import VARIABLES_DOC, update_variables_doc, variables_markdown

__all__ = ["DEFAULT_DEST", "OPTIONS", "RUNTIMES", "build", "_compiled_plant_step", "TIMING_CONTRACT",
           "add_icon", "icon", "write_documentation", "MANIFEST", "ForeignFileError", "current_fmus",
           "sources_digest", "FMU_FILES", "FMUS", "PACKAGE", "SRC", "VARIABLES_DOC", "update_variables_doc",
           "variables_markdown", "KINDS", "NoCompiler", "current_standalone_fmus", "kind_of",
           "current_kind", "main"]


def current_kind(fmu_dir, kind: str = "python", rebuild: bool = False, runtime: str = "auto") -> tuple:
    """({role: path}, built) of one kind of the project's FMUs: the Python FMUs in ``fmu_dir``
    or the standalone C ones in ``fmu_dir/c``, each reused while its sources are unchanged."""
    if kind == "python":
        return current_fmus(fmu_dir, rebuild=rebuild, runtime=runtime)
    if kind == "c":
        return current_standalone_fmus(Path(fmu_dir) / "c", rebuild=rebuild)
    raise ValueError(f"kind {kind!r}: one of {', '.join(KINDS)}")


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
    try:
        fmus, _ = current_standalone_fmus(Path(args.dest) / "c", rebuild=True)
    except NoCompiler as e:
        print(f"standalone C FMUs: skipped ({e})")
        return 0
    for role, path in fmus.items():
        print(f"{role} (standalone C): {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
