"""What the FMUs are built from: the slave scripts, the plain-Python model package bundled
into each FMU, and the variable declarations (for the documentation)."""
from __future__ import annotations

import sys
from pathlib import Path

SRC = Path(__file__).resolve().parents[1] / "fmu_src"
if not SRC.is_dir():  # installed (non-editable): the sources live in the installed package
    import fmu_src as _installed
    SRC = Path(_installed.__file__).resolve().parent
PACKAGE = SRC / "pneumatic_impedance"
FMUS = {"plant": SRC / "pneumatic_plant_fmu.py",
        "controller": SRC / "impedance_controller_fmu.py",
        "reference": SRC / "reference_trajectory_fmu.py"}
"""FMU role -> slave script; the FMU file is named after the slave class."""
FMU_FILES = {"plant": "PneumaticPlant.fmu", "controller": "ImpedanceController.fmu",
             "reference": "ReferenceTrajectory.fmu"}
"""FMU role -> the file the build writes (named after the slave class)."""


def declarations() -> dict:
    """FMU role -> its variable declarations, imported from the sources being built."""
    sys.path.insert(0, str(SRC.parent))
    try:
        from fmu_src.pneumatic_impedance.controller.variables import CONTROLLER_VARIABLES
        from fmu_src.pneumatic_impedance.plant.variables import PLANT_VARIABLES
        from fmu_src.pneumatic_impedance.trajectory_variables import TRAJECTORY_VARIABLES
    finally:
        sys.path.pop(0)
    return {"plant": PLANT_VARIABLES, "controller": CONTROLLER_VARIABLES, "reference": TRAJECTORY_VARIABLES}


def model_info(script: Path) -> tuple:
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
