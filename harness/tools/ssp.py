"""SSP 1.0 archive of the closed loop, written from the master's one connection list,
and read back into a master ``Setup``.

The archive holds the three FMUs (plant, controller, reference trajectory) under
``resources/``, ``SystemStructure.ssd`` with the connections, and one named parameter
set (ssv) per experiment of the paper, both inline in the SSD (as Ecos reads them) and
as standalone ``resources/<set>.ssv`` files.  The literal prefixes ssd:, ssc:, ssv: are
used, since some tools look them up literally.
"""
from __future__ import annotations

import tempfile
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

from fmpy import read_model_description

from ..cosim.connections import Connection
from ..paper.wiring import CLOSED_LOOP
from ..cosim.master import Setup
from fmu_src.pneumatic_impedance.trajectory import RampHold, Sine
from ..paper.scenarios import CONTACT, FREESPACE, PAPER_SETS, PRESSURE, Scenario

NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
for _prefix, _uri in NS.items():
    ET.register_namespace(_prefix, _uri)


def _q(tag: str) -> str:
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def reference_parameters(scenario: Scenario) -> dict:
    """Parameters of the ReferenceTrajectory FMU that reproduce ``scenario``'s master-side source."""
    ref = scenario.reference
    if isinstance(ref, RampHold):
        p = {"kind": 1, "x_start": ref.start, "x_end": ref.end, "speed": ref.speed, "t_start": ref.t_start}
    elif isinstance(ref, Sine):
        p = {"kind": 2, "centre": ref.centre, "amplitude": ref.amplitude, "frequency": ref.frequency,
             "t_start": ref.t_start}
    else:
        raise TypeError(f"no FMU form for the reference {ref!r}")
    d = scenario.pressure_demand
    if d is not None:
        p.update(pa_mean=d.mean, pa_amplitude=d.amplitude, pa_frequency=d.frequency, pb_mean=d.p_b)
    return p


def paper_parameter_sets() -> dict:
    """One parameter set per experiment: {set name: {instance: {variable: value}}}."""
    cases = {"fig4_pressure": PRESSURE, "fig5_freespace": FREESPACE}
    cases.update({f"{fig}_contact": CONTACT.with_impedance(**imp) for fig, imp in PAPER_SETS.items()})
    return {name: {"plant": s.plant_parameters(), "controller": s.controller_parameters(),
                   "reference": reference_parameters(s)} for name, s in cases.items()}


def _parameter_set(parent, name: str, values: dict, types: dict):
    ps = ET.SubElement(parent, _q("ssv:ParameterSet"), version="1.0", name=name)
    params = ET.SubElement(ps, _q("ssv:Parameters"))
    for var, value in values.items():
        p = ET.SubElement(params, _q("ssv:Parameter"), name=var)
        kind = types[var]
        if kind == "Boolean":
            ET.SubElement(p, _q("ssv:Boolean"), value=str(bool(value)).lower())
        elif kind in ("Integer", "Enumeration"):
            ET.SubElement(p, _q("ssv:Integer"), value=str(int(value)))
        else:
            ET.SubElement(p, _q("ssv:Real"), value=repr(float(value)))
    return ps


def write_ssp(path: Path, fmus: dict, connections=CLOSED_LOOP, parameter_sets: dict | None = None,
              stop_time: float = 4.0) -> Path:
    """Write the SSP archive; ``fmus`` maps instance names to FMU files."""
    path = Path(path)
    parameter_sets = parameter_sets if parameter_sets is not None else paper_parameter_sets()
    root = ET.Element(_q("ssd:SystemStructureDescription"), version="1.0", name="PneumaticImpedanceLoop",
                      generationTool="pneumatic-impedance-fmu harness")
    system = ET.SubElement(root, _q("ssd:System"), name="closed_loop")
    elements = ET.SubElement(system, _q("ssd:Elements"))
    used = {c.src for c in connections} | {c.dst for c in connections}
    for inst, fmu in fmus.items():
        if inst not in used:
            continue
        md = read_model_description(str(fmu))
        types = {v.name: v.type for v in md.modelVariables}
        comp = ET.SubElement(elements, _q("ssd:Component"), name=inst, type="application/x-fmu-sharedlibrary",
                             source=f"resources/{Path(fmu).name}")
        conns = ET.SubElement(comp, _q("ssd:Connectors"))
        for v in md.modelVariables:
            if v.causality in ("input", "output"):
                c = ET.SubElement(conns, _q("ssd:Connector"), name=v.name, kind=v.causality)
                attrs = {"unit": v.unit} if getattr(v, "unit", None) else {}
                ET.SubElement(c, _q(f"ssc:{'Integer' if v.type == 'Enumeration' else v.type}"), attrs)
        bindings = ET.SubElement(comp, _q("ssd:ParameterBindings"))
        for set_name, per_instance in parameter_sets.items():
            if per_instance.get(inst):
                values = ET.SubElement(ET.SubElement(bindings, _q("ssd:ParameterBinding")),
                                       _q("ssd:ParameterValues"))
                _parameter_set(values, set_name, per_instance[inst], types)
    conn_el = ET.SubElement(system, _q("ssd:Connections"))
    for c in connections:
        ET.SubElement(conn_el, _q("ssd:Connection"), startElement=c.src, startConnector=c.src_var,
                      endElement=c.dst, endConnector=c.dst_var)
    ET.SubElement(root, _q("ssd:DefaultExperiment"), startTime="0", stopTime=repr(float(stop_time)))
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("SystemStructure.ssd", ET.tostring(root, encoding="UTF-8", xml_declaration=True))
        for inst, fmu in fmus.items():
            if inst in used:
                z.write(fmu, f"resources/{Path(fmu).name}")
        for set_name, per_instance in parameter_sets.items():  # standalone copies, one file a set
            ps = ET.Element(_q("ssv:ParameterSet"), version="1.0", name=set_name)
            params = ET.SubElement(ps, _q("ssv:Parameters"))
            for inst, values in per_instance.items():
                for var, value in values.items():
                    p = ET.SubElement(params, _q("ssv:Parameter"), name=f"{inst}.{var}")
                    tag = ("ssv:Boolean" if isinstance(value, bool) else
                           "ssv:Integer" if isinstance(value, int) else "ssv:Real")
                    ET.SubElement(p, _q(tag), value=str(value).lower() if isinstance(value, bool) else repr(value))
            z.writestr(f"resources/{set_name}.ssv", ET.tostring(ps, encoding="UTF-8", xml_declaration=True))
    return path


def read_ssp(path: Path, parameter_set: str, step: float = 1e-3, stop_time: float | None = None,
             workdir: Path | None = None) -> Setup:
    """A master ``Setup`` from an SSP archive and the name of one of its parameter sets."""
    workdir = Path(workdir or tempfile.mkdtemp(prefix="ssp_"))
    with zipfile.ZipFile(path) as z:
        z.extractall(workdir)
    root = ET.parse(workdir / "SystemStructure.ssd").getroot()
    fmus, params = {}, {}
    for comp in root.iter(_q("ssd:Component")):
        name = comp.get("name")
        fmus[name] = workdir / comp.get("source")
        for ps in comp.iter(_q("ssv:ParameterSet")):
            if ps.get("name") != parameter_set:
                continue
            for p in ps.iter(_q("ssv:Parameter")):
                child = p[0]
                tag = child.tag.split("}")[1]
                raw = child.get("value")
                value = raw == "true" if tag == "Boolean" else int(raw) if tag == "Integer" else float(raw)
                params.setdefault(name, {})[p.get("name")] = value
    connections = [Connection(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                              c.get("endConnector")) for c in root.iter(_q("ssd:Connection"))]
    exp = root.find(_q("ssd:DefaultExperiment"))
    stop = stop_time if stop_time is not None else float(exp.get("stopTime"))
    return Setup(fmus=fmus, connections=connections, parameters=params, step=step, stop_time=stop)
