"""The Python the FMI runtime runs before any of the FMU's own: find the slave class of the
FMU unpacked at a resource URI (``load``), and turn an exception of the slave into an FMI
status and a message (``describe``).

The build puts this file into each FMU's ``resources/`` beside the slave script
(``fmu_src/fmi2_runtime.install``); the runtime (``fmi2_python_host.c``) executes it from
there once per process, as a module under a private name that is not put in
``sys.modules``.  Only the standard library is used: it runs in the host's Python.

Modules are loaded by the import system (``importlib.import_module`` through a finder for
the one name), never put into ``sys.modules`` by hand: the import system holds a module's
own lock while it executes, so a thread that asks for a module another thread is still
executing waits for it to finish (``exec_module`` releases the GIL; modules put in place
by hand were seen half-executed).  The bundled pythonfmu's finder sits last on
``sys.meta_path``: an installed pythonfmu wins.
"""
import hashlib
import importlib
import importlib.util
import sys
import traceback
from pathlib import Path
from urllib.parse import unquote, urlparse

ERROR = 3
"""fmi2Error, the status of an exception that carries none."""


class Finder:
    """A meta-path finder for one module name, at one path (a package if ``package``)."""

    def __init__(self, name, path, package=False):
        self.name, self.path, self.package = name, path, package

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        where = [str(self.path.parent)] if self.package else None
        return importlib.util.spec_from_file_location(fullname, self.path, submodule_search_locations=where)


def resources(uri):
    """The resources folder of a resource URI (a file: URI, or a plain path)."""
    return Path(unquote(urlparse(uri).path) if uri.startswith("file:") else uri).resolve()


def load(uri):
    """(slave class, resources folder) of the FMU unpacked at the resource URI ``uri``: the
    one class of the slave script (``slavemodule.txt`` names it) with ``fmi2_do_step``,
    imported under a name private to that folder."""
    res = resources(uri)
    stem = (res / "slavemodule.txt").read_text().strip()
    if importlib.util.find_spec("pythonfmu") is None:   # the copy pythonfmu bundles
        sys.meta_path.append(Finder("pythonfmu", res / "pythonfmu" / "__init__.py", package=True))
    name = f"_fmi2rt_{stem}_{hashlib.sha1(str(res).encode()).hexdigest()[:10]}"
    finder = Finder(name, res / (stem + ".py"))
    sys.meta_path.append(finder)
    try:
        module = importlib.import_module(name)
    finally:
        sys.meta_path.remove(finder)
    found = [c for c in vars(module).values() if isinstance(c, type)
             and c.__module__ == name and hasattr(c, "fmi2_do_step")]
    if len(found) != 1:
        raise ImportError(f"{stem}.py must define one slave class with fmi2_do_step, not {len(found)}")
    return found[0], str(res)


def describe(exc):
    """(FMI status, message) of an exception from the slave: the status it carries
    (``fmi_status``; no message if the slave ``logged`` it already), else fmi2Error with the
    traceback."""
    status = getattr(exc, "fmi_status", None)
    if status is not None:
        return int(status), "" if getattr(exc, "logged", False) else str(exc)
    if isinstance(exc, KeyboardInterrupt):   # the host's process is being stopped
        return ERROR, "interrupted: " + (str(exc) or type(exc).__name__)
    return ERROR, "internal error: " + "".join(
        traceback.format_exception(type(exc), exc, exc.__traceback__)).rstrip()
