"""SSP 1.0 archive of the closed loop, written from the master's one connection list,
and read back into a master ``Setup``.

SSP 1.0 applies every ParameterBinding of an element, in order, a later value winning:
several bindings are not alternatives, and tools differ where an archive offers some
(one applies the first only, another the last only, a third none).  So each SSD carries
ONE parameter set:

* ``SystemStructure.ssd`` (the default every tool opens): the Fig. 7 contact experiment,
  bound inline, one ParameterBinding per component; it runs as shipped.
* ``<experiment>.ssd``, one variant per other experiment of the paper (SSP allows several
  SSDs in an archive), each component bound to ``resources/<experiment>_<component>.ssv``
  (the names in a component's parameter source are its FMU's variable names).
* the FMUs (plant, controller, reference trajectory) under ``resources/``.

The system carries OMSimulator's annotation (``org.openmodelica``: a fixed-step master),
without which OMSimulator refuses the SSD, and so does the DefaultExperiment (empty), without
which OMSimulator warns of deprecated content.  The literal prefixes ssd:, ssc:, ssv: are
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
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"}
DEFAULT_SSD = "SystemStructure.ssd"
DEFAULT_EXPERIMENT = "fig7_contact"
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


def paper_experiments() -> dict:
    """One scenario per experiment of the paper, by parameter-set name."""
    cases = {"fig4_pressure": PRESSURE, "fig5_freespace": FREESPACE}
    cases.update({f"{fig}_contact": CONTACT.with_impedance(**imp) for fig, imp in PAPER_SETS.items()})
    return cases


def paper_parameter_sets() -> dict:
    """One parameter set per experiment: {set name: {instance: {variable: value}}}."""
    return {name: {"plant": s.plant_parameters(), "controller": s.controller_parameters(),
                   "reference": reference_parameters(s)} for name, s in paper_experiments().items()}


def _value_element(parent, kind: str, value):
    if kind == "Boolean":
        ET.SubElement(parent, _q("ssv:Boolean"), value=str(bool(value)).lower())
    elif kind in ("Integer", "Enumeration"):
        ET.SubElement(parent, _q("ssv:Integer"), value=str(int(value)))
    else:
        ET.SubElement(parent, _q("ssv:Real"), value=repr(float(value)))


def _parameter_set(name: str, values: dict, types: dict, parent=None):
    """An ssv:ParameterSet (inside ``parent``, or standalone) with typed values."""
    attrs = dict(version="1.0", name=name)
    ps = ET.SubElement(parent, _q("ssv:ParameterSet"), attrs) if parent is not None else \
        ET.Element(_q("ssv:ParameterSet"), attrs)
    params = ET.SubElement(ps, _q("ssv:Parameters"))
    for var, value in values.items():
        if var not in types:
            raise KeyError(f"parameter {var!r} is no variable of the FMU")
        _value_element(ET.SubElement(params, _q("ssv:Parameter"), name=var), types[var], value)
    return ps


def _xml(root) -> bytes:
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)


def ssv_name(set_name: str, instance: str) -> str:
    """Archive path of an experiment's parameter file for one component."""
    return f"resources/{set_name}_{instance}.ssv"


def _ssd(name: str, set_name: str, models: dict, connections, values: dict, step: float,
         stop_time: float, inline: bool) -> bytes:
    """One SSD of the system with the parameter set ``set_name`` bound, inline or by file."""
    root = ET.Element(_q("ssd:SystemStructureDescription"), version="1.0", name=name,
                      generationTool="pneumatic-impedance-fmu harness")
    system = ET.SubElement(root, _q("ssd:System"), name="closed_loop")
    elements = ET.SubElement(system, _q("ssd:Elements"))
    for inst, (fmu, md) in models.items():
        types = {v.name: v.type for v in md.modelVariables}
        comp = ET.SubElement(elements, _q("ssd:Component"), name=inst, type="application/x-fmu-sharedlibrary",
                             source=f"resources/{Path(fmu).name}")
        conns = ET.SubElement(comp, _q("ssd:Connectors"))
        for v in md.modelVariables:
            if v.causality in ("input", "output"):
                c = ET.SubElement(conns, _q("ssd:Connector"), name=v.name, kind=v.causality)
                attrs = {"unit": v.unit} if getattr(v, "unit", None) else {}
                ET.SubElement(c, _q(f"ssc:{'Integer' if v.type == 'Enumeration' else v.type}"), attrs)
        if values.get(inst):
            bindings = ET.SubElement(comp, _q("ssd:ParameterBindings"))
            if inline:
                binding = ET.SubElement(bindings, _q("ssd:ParameterBinding"))
                _parameter_set(set_name, values[inst], types, ET.SubElement(binding, _q("ssd:ParameterValues")))
            else:
                ET.SubElement(bindings, _q("ssd:ParameterBinding"), source=ssv_name(set_name, inst))
    conn_el = ET.SubElement(system, _q("ssd:Connections"))
    for c in connections:
        ET.SubElement(conn_el, _q("ssd:Connection"), startElement=c.src, startConnector=c.src_var,
                      endElement=c.dst, endConnector=c.dst_var)
    annotation = ET.SubElement(ET.SubElement(system, _q("ssd:Annotations")), _q("ssc:Annotation"),
                               type="org.openmodelica")
    info = ET.SubElement(ET.SubElement(annotation, _q("oms:Annotations")), _q("oms:SimulationInformation"))
    ET.SubElement(info, _q("oms:FixedStepMaster"), description="oms-ma", stepSize=repr(float(step)))
    experiment = ET.SubElement(root, _q("ssd:DefaultExperiment"), startTime="0", stopTime=repr(float(stop_time)))
    # OMSimulator reads its own annotation here too and warns "Wrong/deprecated content"
    # where there is none.  An empty oms:Annotations: an oms:SimulationInformation would set
    # its result file, logging interval and buffer size, an absent attribute to ""/0.
    ET.SubElement(ET.SubElement(ET.SubElement(experiment, _q("ssd:Annotations")), _q("ssc:Annotation"),
                                type="org.openmodelica"), _q("oms:Annotations"))
    return _xml(root)


def write_ssp(path: Path, fmus: dict, connections=CLOSED_LOOP, parameter_sets: dict | None = None,
              stop_time: float | dict | None = None, default: str | None = None, step: float = 1e-3) -> Path:
    """Write the SSP archive; ``fmus`` maps instance names to FMU files.

    ``parameter_sets`` {set: {instance: {variable: value}}} (default: the paper's
    experiments); ``default`` names the set of ``SystemStructure.ssd`` (default: the Fig. 7
    contact experiment where present, else the first set); every other set becomes a
    variant ``<set>.ssd``.  ``stop_time``: seconds, or {set: seconds} (default: each
    experiment's duration, else 4 s)."""
    path = Path(path)
    parameter_sets = parameter_sets if parameter_sets is not None else paper_parameter_sets()
    if not parameter_sets:
        raise ValueError("write_ssp needs at least one parameter set")
    if default is None:
        default = DEFAULT_EXPERIMENT if DEFAULT_EXPERIMENT in parameter_sets else next(iter(parameter_sets))
    if default not in parameter_sets:
        raise KeyError(f"default parameter set {default!r}: one of {', '.join(parameter_sets)}")
    durations = {n: s.duration for n, s in paper_experiments().items()}
    stops = {n: (stop_time.get(n, durations.get(n, 4.0)) if isinstance(stop_time, dict) else
                 stop_time if stop_time is not None else durations.get(n, 4.0)) for n in parameter_sets}
    used = {c.src for c in connections} | {c.dst for c in connections}
    models = {inst: (fmu, read_model_description(str(fmu))) for inst, fmu in fmus.items() if inst in used}
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for set_name, per_instance in parameter_sets.items():
            is_default = set_name == default
            z.writestr(DEFAULT_SSD if is_default else f"{set_name}.ssd",
                       _ssd(set_name, set_name, models, connections, per_instance, step, stops[set_name],
                            inline=is_default))
            for inst, values in per_instance.items():
                if inst in models and values:
                    types = {v.name: v.type for v in models[inst][1].modelVariables}
                    z.writestr(ssv_name(set_name, inst), _xml(_parameter_set(set_name, values, types)))
        for fmu, _ in models.values():
            z.write(fmu, f"resources/{Path(fmu).name}")
    return path


def ssp_variants(path: Path) -> dict:
    """{parameter-set name: SSD file} of an archive written by ``write_ssp``."""
    out = {}
    with zipfile.ZipFile(path) as z:
        for name in z.namelist():
            if name.endswith(".ssd") and "/" not in name:
                out[ET.fromstring(z.read(name)).get("name")] = name
    return out


def _read_set(ps) -> dict:
    values = {}
    for p in ps.iter(_q("ssv:Parameter")):
        child = p[0]
        tag = child.tag.split("}")[1]
        raw = child.get("value")
        values[p.get("name")] = raw == "true" if tag == "Boolean" else int(raw) if tag == "Integer" else float(raw)
    return values


def read_ssp(path: Path, variant: str | None = None, step: float = 1e-3, stop_time: float | None = None,
             workdir: Path | None = None) -> Setup:
    """A master ``Setup`` from an SSP archive: its default SSD, or a variant named by its
    parameter set (``"fig4_pressure"``) or its file (``"fig4_pressure.ssd"``).  Every
    ParameterBinding of a component is applied in order, later values winning (SSP 1.0)."""
    workdir = Path(workdir or tempfile.mkdtemp(prefix="ssp_"))
    with zipfile.ZipFile(path) as z:
        z.extractall(workdir)
    variants = ssp_variants(path)
    if variant is None:
        ssd = DEFAULT_SSD
    elif variant in variants.values():
        ssd = variant
    elif variant in variants:
        ssd = variants[variant]
    else:
        raise KeyError(f"{Path(path).name} has no variant {variant!r}: one of "
                       f"{', '.join(sorted(variants))} (or their .ssd files)")
    root = ET.parse(workdir / ssd).getroot()
    fmus, params = {}, {}
    for comp in root.iter(_q("ssd:Component")):
        name = comp.get("name")
        fmus[name] = workdir / comp.get("source")
        for binding in comp.iter(_q("ssd:ParameterBinding")):
            source = binding.get("source")
            sets = ([ET.parse(workdir / source).getroot()] if source else
                    list(binding.iter(_q("ssv:ParameterSet"))))
            for ps in sets:
                params.setdefault(name, {}).update(_read_set(ps))
    connections = [Connection(c.get("startElement"), c.get("startConnector"), c.get("endElement"),
                              c.get("endConnector")) for c in root.iter(_q("ssd:Connection"))]
    exp = root.find(_q("ssd:DefaultExperiment"))
    stop = stop_time if stop_time is not None else float(exp.get("stopTime"))
    return Setup(fmus=fmus, connections=connections, parameters=params, step=step, stop_time=stop)
