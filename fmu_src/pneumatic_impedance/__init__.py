"""Pneumatic impedance control after Zhu & Barth (ICRA 2005): plant and controller.

Everything in this package is plain Python with no FMI in it, except
``fmi_adapter`` and its two parts, ``value_access`` and ``call_sequence``: the
modules that know pythonfmu.  Modules import each
other relatively only, so the package also works when an FMU bundles it under a
private name (see ``fmu_src/*_fmu.py``).
"""
__version__ = "0.1.0"
