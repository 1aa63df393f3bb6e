"""The imports go one way (docs/layout.md, "Which way the imports go"):

    fmu_src  <-  fmu_build  <-  build_fmu.py  <-  harness
    inside harness:  cosim  <-  paper  <-  studies, interop, bench  <-  cli (and the other top-level modules)

Every module's imports are parsed with ``ast`` (lazy imports inside functions included,
relative imports resolved); one that points against the arrows fails the test, naming the
file, the line and both rooms.  Inside the command line, the same one way:

    cli_*.py (the helpers)  <-  commands/  <-  cli.py  <-  __main__.py"""
import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LEVEL = {"fmu_src": 0, "fmu_build": 1, "build_fmu": 2, "harness.cosim": 3, "harness.paper": 4,
         "harness.studies": 5, "harness.interop": 5, "harness.bench": 5, "harness": 6}
"""Room -> its level: a module may import its own level and those below.  ``harness`` is the
top: the command line (``cli*.py`` and ``commands/``), ``golden.py``, ``__main__.py``, the package
itself and ``tools/`` (old command paths)."""
TOP_PACKAGES = {"tools", "commands"}
"""Packages of harness/ at the top level (they may import any room)."""
CLI_LEVEL = {"helper": 0, "harness.commands": 1, "harness.cli": 2, "harness.__main__": 3}
"""The command line's parts -> their level: the helpers (``harness/cli_*.py``: options,
output, exit codes, the FMUs and the scenario of a command) import no command and not the
entry; the commands import no other command and not the entry; ``cli.py`` (the parser and
``main``) imports them; ``__main__.py`` imports it."""


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(path: Path):
    """(module imported, line) for every import in ``path``, relative ones made absolute;
    ``from X import y`` gives ``X.y`` (y may be a module or a name in X: both are in X's room)."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                parts = parts[:len(parts) - (node.level - 1)]
                base = ".".join(parts + ([node.module] if node.module else []))
            for alias in node.names:
                yield f"{base}.{alias.name}", node.lineno


def room(module: str):
    """The room of a project module (a key of LEVEL), None for a module not of the project."""
    parts = module.split(".")
    if parts[0] in ("fmu_src", "fmu_build", "build_fmu"):
        return parts[0]
    if parts[0] != "harness":
        return None
    if len(parts) > 1 and f"harness.{parts[1]}" in LEVEL:
        return f"harness.{parts[1]}"
    return "harness"


def sources() -> list:
    return [ROOT / "build_fmu.py", *sorted((ROOT / "fmu_build").rglob("*.py")),
            *sorted((ROOT / "fmu_src").rglob("*.py")), *sorted((ROOT / "harness").rglob("*.py"))]


def test_every_package_of_harness_has_its_place_in_the_direction():
    packages = {p.parent.name for p in (ROOT / "harness").glob("*/__init__.py")}
    unplaced = sorted(p for p in packages if f"harness.{p}" not in LEVEL and p not in TOP_PACKAGES)
    assert not unplaced, (f"harness/{unplaced[0]}/ has no place in the import direction: add it to LEVEL "
                          "here and to docs/layout.md")


def test_the_parser_resolves_relative_and_lazy_imports():
    found = dict(imported(ROOT / "harness" / "paper" / "experiment.py"))
    assert "harness.cosim.master.run" in found                    # from ..cosim.master import run
    assert "harness.paper.scenarios.Scenario" in found            # from .scenarios import Scenario
    assert room("harness.cosim.master.run") == "harness.cosim" and room("harness.cli") == "harness"
    assert room("numpy") is None
    assert room("fmu_build.manifest.current_fmus") == "fmu_build" and room("build_fmu.build") == "build_fmu"


@pytest.mark.parametrize("path", sources(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_module_imports_against_the_direction(path):
    mine = room(module_name(path))
    against = []
    for target, line in imported(path):
        theirs = room(target)
        if theirs is not None and LEVEL[theirs] > LEVEL[mine]:
            against.append(f"{path.relative_to(ROOT)}:{line} imports {target} ({theirs} is above {mine})")
    assert not against, "; ".join(against) + " (docs/layout.md#which-way-the-imports-go)"


def cli_part(module: str):
    """The command line's part of a module (a key of CLI_LEVEL), None for one not of it."""
    parts = module.split(".")
    if ".".join(parts[:2]) in ("harness.cli", "harness.__main__"):
        return ".".join(parts[:2])
    if parts[:2] == ["harness", "commands"]:
        return ".".join(parts[:3]) if len(parts) > 2 and parts[2] != "__init__" else "harness.commands"
    if len(parts) > 1 and parts[0] == "harness" and parts[1].startswith("cli_"):
        return "helper"
    return None


def cli_level(part: str) -> int:
    return CLI_LEVEL["harness.commands" if part.startswith("harness.commands.") else part]


def test_the_command_line_has_its_own_direction():
    assert cli_part("harness.cli_input.UsageError") == "helper" and cli_part("harness.cli.main") == "harness.cli"
    assert cli_part("harness.commands.studies.cmd_sweep") == "harness.commands.studies"
    assert cli_part("harness.studies.sweep") is None and cli_part("harness.commands") == "harness.commands"


@pytest.mark.parametrize("path", [*sorted((ROOT / "harness").glob("cli*.py")), ROOT / "harness" / "__main__.py",
                                  *sorted((ROOT / "harness" / "commands").glob("*.py"))],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_part_of_the_command_line_imports_against_its_direction(path):
    mine = cli_part(module_name(path))
    against = []
    for target, line in imported(path):
        theirs = cli_part(target)
        if theirs is None or theirs == mine:
            continue
        if cli_level(theirs) > cli_level(mine) or (cli_level(theirs) == cli_level(mine) and mine != "helper"):
            against.append(f"{path.relative_to(ROOT)}:{line} imports {target}")
    assert not against, "; ".join(against) + " (cli_*.py <- commands/ <- cli.py <- __main__.py: docs/layout.md)"


def test_every_package_is_in_the_distribution():
    """pyproject.toml lists the packages by hand: a package missing there is absent from a
    non-editable install (`pip install .`), and its imports fail only there."""
    tomllib = pytest.importorskip("tomllib")      # Python 3.11 on
    root = ROOT
    listed = set(tomllib.loads((root / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(root).parts) for top in ("fmu_src", "fmu_build", "harness")
             for p in (root / top).rglob("__init__.py") if "__pycache__" not in p.parts}
    assert found <= listed, f"not in pyproject.toml's packages: {sorted(found - listed)}"
