"""The README's generated sections match the declarations and the sign conventions."""
from pathlib import Path

import build_fmu

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_tables_are_current():
    text = README.read_text(encoding="utf-8")
    for key, body in build_fmu.readme_sections().items():
        assert body in text, f"README section {key!r} is stale: run python build_fmu.py --readme"


def test_readme_quick_start_names_the_main_job_and_the_tests():
    text = README.read_text(encoding="utf-8")
    assert "python -m pip install . && python -m harness contact" in text
    assert 'python -m pip install ".[test]" && python -m pytest' in text
