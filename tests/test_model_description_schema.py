"""Every FMU's ``modelDescription.xml`` (the three Python FMUs and the three standalone C
ones) is valid against the FMI 2.0 standard's XML schema, kept in ``tests/fmi2_schema/``
(the standard's own files, their licence header intact).  A broken description is rejected,
so the check is not vacuous.  lxml comes with fmpy; without it the tests skip."""
import copy
import zipfile
from pathlib import Path

import pytest

etree = pytest.importorskip("lxml.etree")

pytestmark = pytest.mark.fmu

SCHEMA = Path(__file__).resolve().parent / "fmi2_schema" / "fmi2ModelDescription.xsd"
ROLES = ("plant", "controller", "reference")


@pytest.fixture(scope="module")
def schema():
    return etree.XMLSchema(etree.parse(str(SCHEMA)))


def _description(fmu):
    with zipfile.ZipFile(fmu) as z:
        return etree.fromstring(z.read("modelDescription.xml"))


def _errors(schema, doc):
    if schema.validate(doc):
        return []
    return [f"line {e.line}: {e.message}" for e in schema.error_log]


@pytest.mark.parametrize("role", ROLES)
@pytest.mark.parametrize("kind", ["python", "c"])
def test_the_model_description_is_valid_fmi2(request, schema, kind, role):
    fmus = request.getfixturevalue("fmus" if kind == "python" else "c_fmus")
    doc = _description(fmus[role])
    assert doc.get("fmiVersion") == "2.0"
    assert _errors(schema, doc) == []


def test_the_schema_rejects_a_broken_description(schema, fmus):
    doc = _description(fmus["plant"])
    no_guid = copy.deepcopy(doc)
    del no_guid.attrib["guid"]
    assert _errors(schema, no_guid)
    bad_causality = copy.deepcopy(doc)
    bad_causality.find("ModelVariables/ScalarVariable").set("causality", "sideways")
    assert _errors(schema, bad_causality)
