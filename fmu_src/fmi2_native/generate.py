"""The C tables of a model's variables, written from its declarations.

Each standalone (pure-C) FMU's model includes ``<prefix>_variables.h``: one enum of value
references and one ``NmVariable`` table (``native_model.h``) with each variable's type,
causality, variability, closed range, start, unit and range text.  The header is written
at build time from the same ``Declarations`` that make the Python FMU, so a variable
changed in ``declarations`` changes the C at the next build, and C that names a variable
no longer declared does not compile.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from ..pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
from ..pneumatic_impedance.declarations import Declarations
from ..pneumatic_impedance.plant.variables import PLANT_VARIABLES
from ..pneumatic_impedance.trajectory_variables import TRAJECTORY_VARIABLES

HERE = Path(__file__).resolve().parent
PACKAGE = HERE.parent / "pneumatic_impedance"


@dataclass(frozen=True)
class NativeModel:
    """One model's C: its FMU name, the prefix of its generated names, its declarations and
    the C files that implement it (``native_model.h``'s ``NM_MODEL``)."""

    model_name: str
    prefix: str
    declarations: Declarations
    sources: tuple

    @property
    def header_name(self) -> str:
        return f"{self.prefix.lower()}_variables.h"


MODELS = {
    "controller": NativeModel("ImpedanceController", "CTRL", CONTROLLER_VARIABLES,
                              (PACKAGE / "controller" / "native" / "controller_model.c",)),
    "plant": NativeModel("PneumaticPlant", "PLANT", PLANT_VARIABLES,
                         (PACKAGE / "plant" / "native" / "plant_model.c",)),
    "reference": NativeModel("ReferenceTrajectory", "REF", TRAJECTORY_VARIABLES,
                             (PACKAGE / "native" / "trajectory_model.c",)),
}
"""FMU role -> its C model."""

_TYPES = {"Real": "NM_REAL", "Integer": "NM_INTEGER", "Boolean": "NM_BOOLEAN"}
_CAUSALITIES = {"parameter": "NM_PARAMETER", "calculatedParameter": "NM_CALCULATED_PARAMETER",
                "input": "NM_INPUT", "output": "NM_OUTPUT"}
_VARIABILITIES = {"fixed": "NM_FIXED", "tunable": "NM_TUNABLE", "discrete": "NM_DISCRETE",
                  "continuous": "NM_CONTINUOUS"}


def c_double(x: float) -> str:
    """``x`` as an exact C99 literal (hexadecimal), infinities from math.h."""
    x = float(x)
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    return x.hex()


def c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def variables_header(model: NativeModel) -> str:
    """The text of ``<prefix>_variables.h``."""
    p, decls = model.prefix, model.declarations
    vrs = [f"    {p}_VR_{v.name} = {i}," for i, v in enumerate(decls)]
    rows = []
    for v in decls:
        lo, hi = v.closed_range()
        start = 0.0 if v.start is None else float(v.start)
        rows.append(f"    {{{c_string(v.name)}, {_TYPES[v.type]}, {_CAUSALITIES[v.causality]}, "
                    f"{_VARIABILITIES[v.fmi_variability]}, {c_double(lo)}, {c_double(hi)}, "
                    f"{c_double(start)}, {c_string(v.unit)}, {c_string(v.range_text())}}},")
    guard = f"{p}_VARIABLES_H"
    return "\n".join([
        f"/* {model.model_name}'s variables, written by fmu_src/fmi2_native/generate.py from its",
        " * declarations at build time: do not edit. */",
        f"#ifndef {guard}", f"#define {guard}", "", "#include <math.h>", "", '#include "native_model.h"', "",
        "enum {", *vrs, f"    {p}_N_VARIABLES = {len(decls.variables)}", "};", "",
        f"static const NmVariable {p}_VARIABLES[{p}_N_VARIABLES] = {{", *rows, "};", "", "#endif", ""])


def write_header(model: NativeModel, folder: Path) -> Path:
    """Write ``<prefix>_variables.h`` into ``folder``; returns its path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / model.header_name
    path.write_text(variables_header(model))
    return path
