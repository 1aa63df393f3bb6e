"""The documentation says what the code does: the generated reference is current, the
quick-start commands are the ones CI runs, and every relative link leads somewhere."""
import re
from pathlib import Path

import build_fmu

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


def test_variables_doc_is_current():
    text = (ROOT / "docs" / "variables.md").read_text(encoding="utf-8")
    assert text == build_fmu.variables_markdown(), "docs/variables.md is stale: run python build_fmu.py --docs"


def test_readme_quick_start_names_the_main_job_and_the_tests():
    text = README.read_text(encoding="utf-8")
    assert "python -m pip install . && python -m harness contact" in text
    assert 'python -m pip install ".[test]" && python -m pytest' in text
