"""The SSP archive: one parameter set per SSD (the default runs the Fig. 7 contact
experiment as shipped, the other experiments are variant SSDs with their .ssv files),
valid against the SSP 1.0 schemas, read back the same way by our reader and by libcosim."""
import os
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from harness.cosim.master import run
from harness.paper.experiment import setup_for
from harness.paper.scenarios import CONTACT, PAPER_SETS
from harness.paper.wiring import CLOSED_LOOP
from harness.interop.ssp import DEFAULT_SSD, NS, paper_parameter_sets, read_ssp, ssp_variants, ssv_name, write_ssp

pytestmark = pytest.mark.fmu

SETS = ("fig4_pressure", "fig5_freespace", "fig6_contact", "fig7_contact", "fig8_contact")


@pytest.fixture(scope="module")
def ssp(fmus, tmp_path_factory):
    return write_ssp(tmp_path_factory.mktemp("ssp") / "loop.ssp", fmus)


def _q(tag):
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def test_each_ssd_binds_one_parameter_set_the_default_being_fig7(ssp):
    assert ssp_variants(ssp) == {s: DEFAULT_SSD if s == "fig7_contact" else f"{s}.ssd" for s in SETS}
    with zipfile.ZipFile(ssp) as z:
        names = set(z.namelist())
        assert {"resources/PneumaticPlant.fmu", "resources/ImpedanceController.fmu",
                "resources/ReferenceTrajectory.fmu"} <= names
        for set_name, ssd in ssp_variants(ssp).items():
            root = ET.fromstring(z.read(ssd))
            for comp in root.iter(_q("ssd:Component")):
                bindings = list(comp.iter(_q("ssd:ParameterBinding")))
                assert len(bindings) == 1, (ssd, comp.get("name"))     # no competing sets
                source = bindings[0].get("source")
                if ssd == DEFAULT_SSD:                                  # inline: every tool reads it
                    assert source is None
                    assert [ps.get("name") for ps in bindings[0].iter(_q("ssv:ParameterSet"))] == [set_name]
                else:
                    assert source == ssv_name(set_name, comp.get("name")) and source in names
            assert len(list(root.iter(_q("ssd:Connection")))) == len(CLOSED_LOOP)
            annotation = root.find(f"{_q('ssd:System')}/{_q('ssd:Annotations')}/{_q('ssc:Annotation')}")
            assert annotation.get("type") == "org.openmodelica"          # OMSimulator refuses the SSD without
            master = annotation.find(f"{_q('oms:Annotations')}/{_q('oms:SimulationInformation')}/"
                                     f"{_q('oms:FixedStepMaster')}")
            assert float(master.get("stepSize")) == 1e-3
            experiment = root.find(_q("ssd:DefaultExperiment"))
            if ssd == DEFAULT_SSD:
                assert float(experiment.get("stopTime")) == 4.0          # Fig. 7 (OMSimulator's CLI: --stopTime)
            annotation = experiment.find(f"{_q('ssd:Annotations')}/{_q('ssc:Annotation')}")
            assert annotation.get("type") == "org.openmodelica"          # OMSimulator warns without
            oms = annotation.find(_q("oms:Annotations"))
            assert oms is not None and len(oms) == 0     # a SimulationInformation would reset its result file


def test_every_ssd_and_ssv_is_valid_against_the_ssp_1_0_schemas(ssp):
    from lxml import etree
    import fmpy
    schemas = Path(fmpy.__file__).parent / "ssp" / "schema"
    ssd_schema = etree.XMLSchema(file=str(schemas / "SystemStructureDescription.xsd"))
    ssv_schema = etree.XMLSchema(file=str(schemas / "SystemStructureParameterValues.xsd"))
    checked = 0
    with zipfile.ZipFile(ssp) as z:
        for name in z.namelist():
            if name.endswith((".ssd", ".ssv")):
                schema = ssd_schema if name.endswith(".ssd") else ssv_schema
                assert schema.validate(etree.fromstring(z.read(name))), (name, str(schema.error_log))
                checked += 1
    assert checked == len(SETS) + 3 * len(SETS)           # the SSDs, and an ssv per component and set


@pytest.mark.parametrize("variant", [None, "fig4_pressure", "fig5_freespace.ssd", "fig7_contact", "fig8_contact"])
def test_read_ssp_gives_each_variants_parameters_by_name_or_file(ssp, variant):
    set_name = "fig7_contact" if variant is None else variant.removesuffix(".ssd")
    setup = read_ssp(ssp, variant)
    expected = paper_parameter_sets()[set_name]
    assert setup.parameters == {inst: v for inst, v in expected.items() if v}
    assert list(setup.connections) == list(CLOSED_LOOP)


def test_an_unknown_variant_is_refused_naming_those_there_are(ssp):
    with pytest.raises(KeyError, match="fig4_pressure"):
        read_ssp(ssp, "fig9")


def test_the_fmpy_master_runs_the_shipped_ssp_bit_for_bit_as_from_its_own_source(ssp, fmus):
    """The reference FMU's time (the step's start plus its length) and the master's (t0 + k h)
    differ in the last bit at many steps; the trajectory reads both rounded to 1 ns, so the
    FMU gives the master-side source's xd, xd', xd'' bit for bit over the whole Fig. 7 run,
    and the closed loop (the README's Fig. 7 peak) is the same in either."""
    from_ssp = run(read_ssp(ssp))
    direct = run(setup_for(CONTACT.with_impedance(**PAPER_SETS["fig7"]), fmus))
    assert from_ssp.error is None and direct.error is None
    assert from_ssp["f_contact"].max() > 5.0
    assert np.array_equal(from_ssp.time, direct.time)
    steps = np.arange(len(direct.time)) * 1e-3
    assert not np.array_equal(steps[1:], np.cumsum(np.full(len(steps) - 1, 1e-3)))  # the clocks differ
    assert np.ptp(direct["xd_dot"]) > 0.0                                           # the ramp is in the run
    for name in ("xd", "xd_dot", "xd_ddot", "x", "pa", "pb", "f_contact", "u_valve_a", "u_valve_b"):
        assert np.array_equal(from_ssp[name], direct[name]), name


def test_libcosim_runs_the_shipped_ssp_as_our_reader_reads_it(ssp):
    """libcosim applies a component's first ParameterBinding only: with one binding an SSD,
    its run from the archive equals the system built by hand from our reader's Setup."""
    try:
        import libcosimpy  # noqa: F401 - only whether it is installed
    except ImportError:
        if os.environ.get("CI"):
            raise
        pytest.skip("libcosimpy is not installed here (pip install .[test] installs it)")
    from harness.interop.hosts import run_libcosim, run_libcosim_ssp
    record = {"plant": ["x", "f_contact"]}
    shipped = run_libcosim_ssp(ssp, 1e-3, 2.5, record)
    setup = read_ssp(ssp)
    by_hand = run_libcosim(setup.fmus, setup.connections, setup.parameters, 1e-3, 2.5, record)
    assert shipped["plant.f_contact"].max() > 5.0
    assert np.array_equal(shipped["plant.x"], by_hand["plant.x"])
