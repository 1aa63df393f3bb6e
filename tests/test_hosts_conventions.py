"""What an FMU importer looks for besides the binary: the icon, the documentation titled
with the model name and listing every port with its unit and the timing contract, and
flags that say what the FMU needs."""
import html
import io
import re
import zipfile

import pytest
from fmpy import read_model_description

pytestmark = pytest.mark.fmu


@pytest.mark.parametrize("role", ["plant", "controller", "reference"])
def test_each_fmu_has_its_icon_and_documentation_from_its_declarations(fmus, role):
    from matplotlib import image
    md = read_model_description(str(fmus[role]))
    with zipfile.ZipFile(fmus[role]) as z:
        names = set(z.namelist())
        png = image.imread(io.BytesIO(z.read("model.png")), format="png")
        page = z.read("documentation/index.html").decode("utf-8")
    assert png.shape[0] >= 64 and png.shape[1] >= 64 and png[..., :3].min() < 0.5     # drawn, not blank
    assert re.search(r"<title>(.*?)</title>", page).group(1) == md.modelName
    text = html.unescape(re.sub(r"<[^>]+>", " ", page))
    rows = {}
    for row in re.findall(r"<tr>(.*?)</tr>", page):
        cells = [html.unescape(c) for c in re.findall(r"<td>(.*?)</td>", row)]
        if cells:
            rows.setdefault(cells[0], cells)                          # the ports' table comes first
    for v in md.modelVariables:
        if v.causality in ("input", "output"):
            assert v.name in rows, v.name
            assert rows[v.name][1] == v.causality, v.name
            assert (rows[v.name][2] or "1") == (v.unit or "1"), v.name     # no unit written: "1"
    assert "Timing contract" in text and "fmi2DoStep" in text
    assert not any(n.startswith("sources/") for n in names)           # see build_fmu.OPTIONS


def test_needs_execution_tool_is_false_and_the_documentation_says_what_is_needed(fmus):
    for fmu in fmus.values():
        assert read_model_description(str(fmu)).coSimulation.needsExecutionTool is False
        with zipfile.ZipFile(fmu) as z:
            assert "CPython" in z.read("documentation/index.html").decode("utf-8")
