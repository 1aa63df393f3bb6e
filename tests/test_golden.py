"""Golden results: a fresh run of the paper's scenarios against the reference CSVs checked in
under ``tests/golden/<scenario>/<Model>_ref.csv`` (``harness/golden.py`` says what each holds).

Tolerance: relative 1e-9 of each column's range over the file (of its largest magnitude where
the column is constant).  The runs are deterministic and the files hold every double exactly
(shortest round-trip text), so on the machine that wrote them the comparison is exact; the
tolerance only absorbs the last-bit differences of libm (exp, sin, pow, ...) across machines.
A real change to a run's numbers (the controller law, the plant's model, the master) is far
larger: regenerate the files with ``python -m harness.golden --write`` and have a reviewer read
the diff."""
import numpy as np
import pytest

from harness import golden

pytestmark = pytest.mark.fmu


def test_a_fresh_run_matches_the_golden_files(fmus):
    problems = golden.check(fmus)
    report = "\n".join(f"{path}\n" + "\n".join("  " + line for line in lines) for path, lines in problems.items())
    assert not problems, (f"the runs differ from the golden files:\n{report}\n"
                          f"If the change is intended, regenerate them with `{golden.REGENERATE}` "
                          "and have a reviewer read the diff of tests/golden/.")


def test_the_comparison_sees_a_difference_beyond_the_tolerance():
    t = np.arange(5) * 0.01
    want = {"time": t, "x": np.array([0.0, 1.0, 2.0, 3.0, 4.0]), "c": np.full(5, 7.0)}
    assert golden.differences(want, {k: v.copy() for k, v in want.items()}) == []
    near = {**want, "x": want["x"] + 3e-9}
    assert golden.differences(want, near) == []
    far = {**want, "x": want["x"] + np.array([0, 0, 1e-6, 0, 0])}
    (problem,) = golden.differences(want, far)
    assert problem.startswith("x: 1 rows differ")
    assert golden.differences(want, {**want, "c": want["c"] + 1e-7}) != []
