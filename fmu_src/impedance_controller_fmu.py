"""FMU script of the impedance controller: a thin adapter over ``pneumatic_impedance.controller``.

pythonfmu's loader imports this file by its name and finds the slave class by
the text ``class <Name>(Fmi2Slave):``.  The physics package bundled beside it is
imported under a private name tied to this script and to the folder it was
unpacked into, so that neither the
plant FMU's copy nor an installed copy of the project can shadow it.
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
_controller = importlib.import_module(_pkg + ".controller.controller")
_variables = importlib.import_module(_pkg + ".controller.variables")
Fmi2Slave = _adapter.DeclaredSlave


class ImpedanceController(Fmi2Slave):
    """Zhu & Barth's impedance controller without load cell, with sliding-mode pressure loops."""

    description = ("Impedance control of a pneumatic actuator after Zhu & Barth, ICRA 2005: "
                   "sliding-mode pressure control of both chambers (8)-(17); the target impedance (19) "
                   "as a reference model driven by the environment force from the pressures and (18), "
                   "tracked by a motion loop whose force is (20), without a load cell; pressure sum "
                   "Psum (22)-(24). Discrete time at sample_period, one sample of computational delay "
                   "by default (computational_delay).")
    author = "pneumatic-impedance-fmu project"
    license = "MIT"
    declarations = _variables.CONTROLLER_VARIABLES
    model_factory = _controller.ImpedanceController
    script_file = __file__
