"""FMU script of the pneumatic plant: a thin adapter over ``pneumatic_impedance.plant``.

pythonfmu's loader imports this file by its name and finds the slave class by
the text ``class <Name>(Fmi2Slave):``.  The physics package bundled beside it is
imported under a private name tied to this script and to the folder it was
unpacked into, so that neither the
controller FMU's copy nor an installed copy of the project can shadow it.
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
_plant = importlib.import_module(_pkg + ".plant.simulator")
_variables = importlib.import_module(_pkg + ".plant.variables")
Fmi2Slave = _adapter.DeclaredSlave


class PneumaticPlant(Fmi2Slave):
    """Double-acting cylinder (Festo SLT-20-150 class) with two 3-way proportional valves."""

    description = ("Pneumatic cylinder (bore 20 mm, rod 8 mm, stroke 150 mm) fed by two 3-way "
                   "proportional valves (MPYE-5-1/8 class): chamber pressures (6), valve flow "
                   "(13)-(16), piston (18) with stick-slip friction, end stops, wall, sensors. "
                   "After Zhu & Barth, ICRA 2005.")
    author = "pneumatic-impedance-fmu project"
    license = "MIT"
    declarations = _variables.PLANT_VARIABLES
    model_factory = _plant.PlantSimulator
    script_file = __file__
