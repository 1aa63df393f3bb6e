"""The one place that reaches into fmpy's private parts.

fmpy's ``FMU2Slave`` binds every FMI function of the FMU's binary at instantiation and
keeps the raw ctypes functions in its private dict ``_functions`` (name -> function, e.g.
``"fmi2DoStep"``); its public methods wrap each call in argument conversion (and, with
``fmiCallLogger``, logging).  The master's hot path, the FMU-state calls and the C stepping
loop need the raw functions, and fmpy has no public way to them.  Everything that does
goes through :func:`raw_function` (or :func:`raw_functions`), so that a future fmpy
(pyproject pins ``fmpy<0.4``) that renames the dict is fixed here alone.
"""
from __future__ import annotations

from types import MappingProxyType
from typing import Mapping


def raw_function(fmu, name: str):
    """The raw ctypes function of the FMI call ``name`` (``"fmi2DoStep"``, ``"fmi2GetReal"``,
    ...) of the instantiated fmpy ``FMU2Slave`` ``fmu``; called with the FMI C arguments (the
    component first, ``fmu.component``), it returns the fmi2Status as an int.  KeyError: the
    FMU's binary has no such function."""
    return raw_functions(fmu)[name]


def raw_functions(fmu) -> Mapping:
    """Every raw ctypes function of the instantiated fmpy ``FMU2Slave`` ``fmu``, by FMI call
    name (a read-only view)."""
    return MappingProxyType(fmu._functions)
