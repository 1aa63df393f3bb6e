"""What a plant or a controller FMU must offer to run in the closed loop, derived from the
loop itself: the wiring (``wiring.CLOSED_LOOP``: what each role sends and receives), the
parameters the scenarios set (``Scenario.plant_parameters``, ``.controller_parameters``)
and the recorded outputs the summary and the figures read (``READ``).  Expected
causality, type and unit are the project's declarations of that role.

``check_fmu`` compares an FMU's modelDescription with it before anything runs, so that a
replacement ``--plant`` or ``--controller`` that does not fit is refused in one line;
``markdown_table`` writes the same requirement into docs/commands.md."""
from __future__ import annotations

import zipfile
from pathlib import Path
from typing import Dict, Iterable, List, NamedTuple, Optional

from .wiring import CLOSED_LOOP

ROLES = ("plant", "controller")
READ = {"position": ("x",), "contact": ("x", "f_contact"), "pressure": ("pa", "pb")}
"""Figure kind -> recorded outputs the run's summary (``metrics.summarise``) and figure
(``figures.scenario_figure``) cannot do without (the others they read only if present)."""


class Need(NamedTuple):
    name: str
    causality: str
    type: str
    unit: str
    why: str


class InterfaceError(ValueError):
    """An FMU that cannot take its role in the loop: one line naming what is wrong."""


def _declarations(role: str):
    from .scenarios import declarations_of
    return declarations_of(role)


def required(role: str, scenarios: Optional[Iterable] = None) -> List[Need]:
    """The variables the loop needs of ``role`` ("plant" or "controller"): wired inputs and
    outputs, the recorded outputs the summary reads, the parameters ``scenarios`` set
    (default: every experiment of the paper)."""
    from .scenarios import SCENARIOS
    scenarios = list(SCENARIOS.values()) if scenarios is None else list(scenarios)
    decls = _declarations(role)
    out: Dict[str, Need] = {}

    def need(name: str, why: str) -> None:
        if name not in out:
            v = decls[name]
            out[name] = Need(name, v.causality, v.type, v.unit, why)
    for c in CLOSED_LOOP:
        if c.dst == role:
            need(c.dst_var, f"wired from the {c.src}")
        if c.src == role:
            need(c.src_var, f"wired to the {c.dst}")
    for s in scenarios:
        for name in READ[s.figure]:
            if name in decls.by_name and decls[name].causality == "output":
                need(name, "read by the summary")
    setters: Dict[str, list] = {}
    for s in scenarios:
        params = s.plant_parameters() if role == "plant" else s.controller_parameters()
        for name in params:
            setters.setdefault(name, []).append(s.name)
    for name, names in setters.items():
        need(name, f"set by the {', '.join(names)} scenario{'s' if len(names) > 1 else ''}")
    return list(out.values())


def _variables(path: Path):
    """(model description, binary present for this platform) of an FMU, or InterfaceError."""
    import fmpy
    from fmpy import read_model_description
    try:
        md = read_model_description(str(path))
    except Exception as e:  # noqa: BLE001 - fmpy raises plain Exceptions of many kinds
        first = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InterfaceError(f"cannot read its modelDescription.xml: {first}") from None
    if md.coSimulation is None:
        raise InterfaceError("not a co-simulation FMU (its modelDescription has no <CoSimulation>)")
    binary = f"binaries/{fmpy.platform}/{md.coSimulation.modelIdentifier}{fmpy.sharedLibraryExtension}"
    with zipfile.ZipFile(path) as z:
        if binary not in z.namelist():
            raise InterfaceError(f"has no binary for this platform ({binary} is missing from the archive)")
    return md


def _loads(path: Path) -> None:
    """InterfaceError if fmpy cannot load the FMU's binary (the unpacked folder is the one
    the run reuses, ``fmu_handle``)."""
    import shutil
    from fmpy.fmi2 import FMU2Slave
    from harness.cosim.fmu_handle import _unpacked
    folder, md, shared = _unpacked(path)
    try:
        FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="check")
    except Exception as e:  # noqa: BLE001 - fmpy's "Cannot find shared library", dlopen's OSError
        text = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise InterfaceError(f"fmpy cannot load its binary: {text}") from None
    finally:
        if not shared:
            shutil.rmtree(folder, ignore_errors=True)


def check_fmu(role: str, path: Path, scenarios: Optional[Iterable] = None) -> None:
    """InterfaceError naming every variable the loop needs of ``role`` that the FMU at
    ``path`` lacks or declares with another causality or type; also if fmpy cannot read it
    or it has no binary for this platform."""
    md = _variables(Path(path))
    _loads(Path(path))
    have = {v.name: v for v in md.modelVariables}
    missing, mistyped = [], []
    for n in required(role, scenarios):
        v = have.get(n.name)
        if v is None:
            missing.append(f"{n.name} ({n.causality} {n.type})")
        elif v.causality != n.causality or v.type != n.type:
            mistyped.append(f"{n.name} (is {v.causality} {v.type}, needs {n.causality} {n.type})")
    if missing or mistyped:
        parts = ([f"missing {', '.join(missing)}"] if missing else []) + \
                ([f"wrong causality or type: {', '.join(mistyped)}"] if mistyped else [])
        raise InterfaceError(f"does not fit the {role}'s place in the loop: " + "; ".join(parts)
                             + " (docs/commands.md lists what each role needs)")


def markdown_table() -> str:
    """What each role needs, for docs/commands.md (generated: tests/test_docs.py checks it)."""
    rows = ["| role | name | causality | type | unit | why |", "|---|---|---|---|---|---|"]
    for role in ROLES:
        for n in required(role):
            rows.append(f"| {role} | `{n.name}` | {n.causality} | {n.type} | {n.unit or '-'} | {n.why} |")
    return "\n".join(rows)


DOC = Path(__file__).resolve().parents[2] / "docs" / "commands.md"
BEGIN, END = "<!-- interface: generated by python -m harness.paper.interface -->", "<!-- interface end -->"


def doc_block(text: str) -> str:
    """The generated table in docs/commands.md's text (between BEGIN and END)."""
    return text.split(BEGIN, 1)[1].split(END, 1)[0].strip("\n")


def update_doc(path: Path = DOC) -> bool:
    """Rewrite the table in docs/commands.md; True if it changed."""
    text = path.read_text(encoding="utf-8")
    head, rest = text.split(BEGIN, 1)
    new = head + BEGIN + "\n" + markdown_table() + "\n" + END + rest.split(END, 1)[1]
    if new != text:
        path.write_text(new, encoding="utf-8")
    return new != text


if __name__ == "__main__":
    print("docs/commands.md " + ("updated" if update_doc() else "already current"))
