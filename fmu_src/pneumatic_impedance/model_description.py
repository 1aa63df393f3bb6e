"""What pythonfmu does not write into the modelDescription, from the declarations.

Units, ranges and nominals of the variables, ``<UnitDefinitions>``, and a
``<ModelStructure>`` with the real output dependencies and the InitialUnknowns
(pythonfmu writes outputs as depending on every input, and no InitialUnknowns).
"""
from __future__ import annotations

import math
from xml.etree.ElementTree import Element, SubElement

from .declarations import DISPLAY_UNITS, UNITS


def extend_model_description(root: Element, decls: list) -> Element:
    """Complete pythonfmu's ``root`` for the variables ``decls`` (in registration order)."""
    index = {v.name: i + 1 for i, v in enumerate(decls)}
    for sv, var in zip(root.find("ModelVariables"), decls):
        child = sv[0]
        if var.type == "Real":
            if var.unit:
                child.set("unit", var.unit)
            lo, hi = var.closed_range()          # inclusive, as FMI 2.0 reads min and max
            for key, value in (("min", lo), ("max", hi), ("nominal", var.nominal)):
                if value is not None and math.isfinite(value):
                    child.set(key, repr(float(value)))   # shortest text that reads back exactly
        elif var.type == "Integer":
            for key in ("min", "max"):
                value = getattr(var, key)
                if value is not None:
                    child.set(key, str(int(value)))
    # UnitDefinitions right after <CoSimulation> (schema order)
    pos = list(root).index(root.find("CoSimulation")) + 1
    units = Element("UnitDefinitions")
    for name in sorted({v.unit for v in decls if v.type == "Real" and v.unit}):
        u = SubElement(units, "Unit", name=name)
        SubElement(u, "BaseUnit", {k: str(e) for k, e in UNITS[name].items()})
        for shown, (factor, offset) in DISPLAY_UNITS.get(name, {}).items():
            attrs = {"name": shown, "factor": repr(factor)}
            if offset:
                attrs["offset"] = repr(offset)
            SubElement(u, "DisplayUnit", attrs)
    root.insert(pos, units)
    # ModelStructure with the real dependencies
    structure = root.find("ModelStructure")
    for child in list(structure):
        structure.remove(child)
    outputs = SubElement(structure, "Outputs")
    initial = SubElement(structure, "InitialUnknowns")
    params = [str(index[v.name]) for v in decls if v.causality == "parameter"]
    for var in decls:
        if var.causality == "output":
            deps = " ".join(str(index[n]) for n in var.depends_on)
            SubElement(outputs, "Unknown", index=str(index[var.name]), dependencies=deps)
    for var in decls:  # InitialUnknowns: outputs and calculated parameters, in index order
        if var.causality == "output":
            SubElement(initial, "Unknown", index=str(index[var.name]),
                       dependencies=" ".join(params + [str(index[n]) for n in var.depends_on]))
        elif var.causality == "calculatedParameter":
            SubElement(initial, "Unknown", index=str(index[var.name]), dependencies=" ".join(params))
    return root
