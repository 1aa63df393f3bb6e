"""The documentation says what the code does: the generated reference is current, the
quick-start commands are the ones CI runs, every relative link leads to a file and a
heading that exist, nothing points outside the repository, and the README's results table
is what a fresh run gives."""
import re
from pathlib import Path

import pytest

import build_fmu

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
DOCS = [README, ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


def test_variables_doc_is_current():
    text = (ROOT / "docs" / "variables.md").read_text(encoding="utf-8")
    assert text == build_fmu.variables_markdown(), "docs/variables.md is stale: run python build_fmu.py --docs"


def test_readme_quick_start_names_the_main_job_and_the_tests():
    """.ci/run takes the first line starting with python after each marker."""
    text = README.read_text(encoding="utf-8")
    for marker, command in (("<!-- quickstart-main -->", "python -m pip install . && python -m harness contact"),
                            ("<!-- quickstart-test -->", 'python -m pip install ".[test]" && python -m pytest')):
        after = text.split(marker, 1)[1].splitlines()
        assert next(line for line in after if line.startswith("python")) == command


def _prose(text: str) -> str:
    """The Markdown outside fenced code blocks."""
    return re.sub(r"^```.*?^```", "", text, flags=re.S | re.M)


def _anchors(path: Path) -> set:
    """The heading anchors a Markdown renderer gives ``path`` (GitHub's rule: lower case,
    punctuation dropped, spaces to hyphens, -1, -2 ... for repeats)."""
    seen, out = {}, set()
    for line in _prose(path.read_text(encoding="utf-8")).splitlines():
        m = re.match(r"#{1,6}\s+(.*?)\s*#*$", line)
        if m:
            slug = re.sub(r"[^\w\- ]", "", m.group(1).lower()).replace(" ", "-")
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            out.add(slug if n == 0 else f"{slug}-{n}")
    return out


@pytest.mark.parametrize("doc", DOCS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_leads_to_an_existing_file_and_heading(doc):
    broken = []
    for target in LINK.findall(_prose(doc.read_text(encoding="utf-8"))):
        if re.match(r"[a-z]+:", target):            # http:, https:, mailto:
            continue
        file, _, anchor = target.partition("#")
        path = (doc.parent / file).resolve() if file else doc
        if not path.exists() or ROOT not in (path, *path.parents):
            broken.append(f"{target}: no such file in the repository")
        elif anchor and anchor not in _anchors(path):
            broken.append(f"{target}: no heading #{anchor} in {path.name}")
    assert not broken, f"{doc.name}: " + "; ".join(broken)


def test_nothing_points_outside_the_repository():
    outside = "../" + "shared"
    texts = [*DOCS, *ROOT.glob("*.py"), *ROOT.glob("*/**/*.py")]
    hits = [str(p.relative_to(ROOT)) for p in texts if outside in p.read_text(encoding="utf-8", errors="replace")]
    assert not hits


def test_citation_names_the_software_and_the_paper():
    yaml = pytest.importorskip("yaml")       # PyYAML comes with dask, in the test extra
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    assert cff["cff-version"] == "1.2.0"
    assert {"cff-version", "message", "title", "authors"} <= set(cff)
    assert cff["license"] == "MIT" and "MIT" in (ROOT / "LICENSE").read_text(encoding="utf-8")
    paper, = [r for r in cff["references"] if r["type"] == "conference-paper"]
    assert paper["title"] == "Impedance Control of a Pneumatic Actuator for Contact Tasks"
    assert [a["family-names"] for a in paper["authors"]] == ["Zhu", "Barth"] and paper["year"] == 2005


def _results_rows() -> dict:
    """{paper figure: (experiment, paper, this model)} from the README's results table."""
    table = README.read_text(encoding="utf-8").split("<!-- results -->\n", 1)[1].split("\n\n", 1)[0]
    rows = [[c.strip() for c in line.strip("|").split("|")] for line in table.splitlines()[2:]]
    return {r[0]: r[1:] for r in rows}


def _number(cell: str) -> float:
    return float(re.search(r"[-+]?\d+(\.\d+)?", cell).group())


@pytest.mark.fmu
def test_readme_results_table_is_what_a_fresh_run_gives(fmus):
    """The table is a copy of measured figures: it must agree with the code that makes them
    (within 5 %, the table rounds), so it cannot drift from the model it describes."""
    from harness.paper.experiment import run_scenario
    from harness.paper.scenarios import CONTACT, FREESPACE, PAPER_PEAK_FORCE, PAPER_SETS, PRESSURE
    rows = _results_rows()
    measured = {"Fig. 4": run_scenario(PRESSURE, fmus)[1]["pressure_rms_error_Pa"] / 1e3,
                "Fig. 5": run_scenario(FREESPACE, fmus)[1]["tracking_rms_m"] * 1e3}
    for fig, imp in PAPER_SETS.items():
        label = fig.replace("fig", "Fig. ")
        experiment, paper, _ = rows[label]
        assert [_number(s) for s in re.findall(r"= ([\d.]+)", experiment)] == [imp["m"], imp["b"], imp["k"]]
        assert _number(paper) == PAPER_PEAK_FORCE[fig]
        measured[label] = run_scenario(CONTACT.with_impedance(**imp), fmus)[1]["peak_contact_force_N"]
    stale = {fig: f"README {rows[fig][2]!r}, measured {value:.3g}" for fig, value in measured.items()
             if abs(_number(rows[fig][2]) - value) > 0.05 * abs(value)}
    assert not stale, f"README results table is stale: {stale}"


def test_commands_doc_lists_what_each_role_needs_from_the_loop():
    from harness.paper import interface
    text = (ROOT / "docs" / "commands.md").read_text(encoding="utf-8")
    assert interface.doc_block(text) == interface.markdown_table(), \
        "docs/commands.md's interface table is stale: run python -m harness.paper.interface"
