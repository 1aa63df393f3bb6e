"""FMU script of the reference trajectory: a thin adapter over ``pneumatic_impedance.trajectory``.

pythonfmu's loader imports this file by its name and finds the slave class by
the text ``class <Name>(Fmi2Slave):``.  The physics package bundled beside it is
imported under a private name tied to this script and to the folder it was
unpacked into, so that neither the other FMUs' copies nor an installed copy
of the project can shadow it.
"""
import hashlib
import importlib.util
import sys
from pathlib import Path


def _bundled_package(name="pneumatic_impedance"):
    # Repeated in each FMU script on purpose: it has to run before any bundled module
    # can be imported, so it cannot live in one.
    here = Path(__file__).resolve().parent
    init = here / name / "__init__.py"
    folder = hashlib.sha1(str(here).encode()).hexdigest()[:10]
    private = f"_{Path(__file__).stem}__{name}_{folder}"

    class Finder:   # the import system loads the package under its lock: no thread sees it half-run
        @staticmethod
        def find_spec(fullname, path=None, target=None):
            return None if fullname != private else importlib.util.spec_from_file_location(
                private, init, submodule_search_locations=[str(init.parent)])

    sys.meta_path.append(Finder)
    try:
        return importlib.import_module(private + ".fmi_adapter"), private
    finally:
        sys.meta_path.remove(Finder)


_adapter, _pkg = _bundled_package()
_trajectory = importlib.import_module(_pkg + ".trajectory")
_variables = importlib.import_module(_pkg + ".trajectory_variables")
Fmi2Slave = _adapter.DeclaredSlave


class ReferenceTrajectory(Fmi2Slave):
    """The reference of the paper's experiments, for masters that run the closed loop from an SSP file."""

    description = ("Reference trajectory of Zhu & Barth's experiments: xd, xd', xd'' (ramp-hold or "
                   "sine) and the pressure demands of the pressure-tracking experiment.")
    author = "pneumatic-impedance-fmu project"
    license = "MIT"
    declarations = _variables.TRAJECTORY_VARIABLES
    model_factory = _trajectory.TrajectorySource
    script_file = __file__
