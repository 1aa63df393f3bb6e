"""A short, seeded run of the call-sequence fuzzer (``harness/interop/fuzz.py``; the long run
is ``python -m harness.interop.fuzz --seed 1 --sequences 2000``), and proof that it sees what
it looks for: defects planted in the unpacked FMUs' Python are reported as contradictions,
crashes and hangs."""
import re
import uuid
from pathlib import Path

import pytest

from fmu_src.pneumatic_impedance.fmi_adapter import source_digest
from harness.interop.fuzz import fuzz

pytestmark = [pytest.mark.fmu, pytest.mark.native_runtime]


def test_a_short_seeded_fuzz_run_finds_no_crash_no_hang_and_no_contradiction(fmus):
    figures = fuzz(fmus, seed=7, sequences=30, batch=15, timeout=300)
    assert figures["sequences"] == 30 and figures["calls"] > 5000
    assert figures["crashes"] == [] and figures["hangs"] == []
    assert figures["contradictions"] == []


def test_the_standalone_c_fmus_in_all_three_roles_too(c_fmus):
    figures = fuzz(c_fmus, seed=7, sequences=30, batch=15, timeout=300)
    assert figures["sequences"] == 30 and figures["calls"] > 5000
    assert not (figures["crashes"] or figures["hangs"] or figures["contradictions"]), figures


def test_without_foreign_states_too(fmus):
    figures = fuzz(fmus, seed=8, sequences=15, batch=15, timeout=300, foreign=False)
    assert figures["calls"] > 2000 and not (figures["crashes"] or figures["hangs"] or figures["contradictions"])


def _plant(old: str, new: str, roles=("plant", "controller", "reference"), module="fmi_adapter.py"):
    """A ``prepare`` that edits ``module`` of the bundled adapter of the unpacked FMUs (and
    gives each the GUID of its changed sources, which fmi2Instantiate checks)."""
    def prepare(folders):
        for role in roles:
            resources = Path(folders[role]) / "resources"
            path = resources / "pneumatic_impedance" / module
            text = path.read_text()
            assert old in text
            path.write_text(text.replace(old, new, 1))
            md = Path(folders[role]) / "modelDescription.xml"
            xml = md.read_text()
            name = re.search(r'modelName="([^"]+)"', xml).group(1)
            digest = source_digest(resources / "pneumatic_impedance", next(resources.glob("*_fmu.py")))
            md.write_text(re.sub(r'guid="[^"]+"', f'guid="{uuid.uuid5(uuid.NAMESPACE_URL, f"{name}:{digest}")}"',
                                 xml, count=1))
    return prepare


def test_a_refused_value_that_is_stored_all_the_same_is_a_contradiction(fmus):
    stored = _plant('            return sequence.refuse(f"{e}; value refused")',
                    '            self.values[var.name] = value\n'
                    '            return sequence.refuse(f"{e}; value refused")', module="value_access.py")
    figures = fuzz(fmus, seed=7, sequences=15, batch=15, timeout=300, prepare=stored)
    assert any("was stored" in c for c in figures["contradictions"]), figures["contradictions"][:3]


def test_an_error_that_does_not_enter_the_error_state_is_a_contradiction(fmus):
    forgetful = _plant('        if self.error is None:\n            self.error = msg',
                       '        pass', module="call_sequence.py")
    figures = fuzz(fmus, seed=7, sequences=15, batch=15, timeout=300, prepare=forgetful)
    assert any("in its error state" in c for c in figures["contradictions"]), figures["contradictions"][:3]


def test_a_crash_is_a_signal_and_a_hang_a_timeout(fmus):
    step = "    def fmi2_do_step(self, current_time, step_size) -> int:\n"
    crash = _plant(step, step + "        if step_size == 10.0:\n            import os; os.abort()\n")
    figures = fuzz(fmus, seed=7, sequences=15, batch=15, timeout=300, prepare=crash)
    assert figures["crashes"] and "exit status -6" in figures["crashes"][0]
    hang = _plant(step, step + "        while step_size == 10.0:\n            pass\n")
    figures = fuzz(fmus, seed=7, sequences=15, batch=15, timeout=5, prepare=hang)   # any slowness is a hang here too
    assert figures["hangs"] and "no answer within 5 s" in figures["hangs"][0]


def test_an_unexpected_exception_is_a_contradiction_by_its_traceback(fmus):
    get = "    def _get(self, vrs, fmi_type):\n"
    bug = _plant(get, get + "        if len(vrs) == 40:\n            1 / 0\n", module="value_access.py")
    figures = fuzz(fmus, seed=7, sequences=15, batch=15, timeout=300, prepare=bug)
    assert any("logged a traceback" in c for c in figures["contradictions"]), figures["contradictions"][:3]
