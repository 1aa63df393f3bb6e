"""The sampled loop linearised at rest (``harness.studies.linearise``): where the paper's law,
applied directly, loses stability with a sample of delay, and that the reference-model
realisation does not."""
import pytest

from harness.studies.linearise import radius

FIG8 = dict(m=2.0, b=800.0, k=3200.0)


def test_the_paper_law_applied_directly_is_unstable_mid_stroke_with_a_sample_of_delay():
    r, f = radius(0.075, {**FIG8, "reference_model": False})
    assert r > 1.0 and 50.0 < f < 150.0          # the damping loop, beyond the force loop's reach


@pytest.mark.parametrize("x0", [0.01, 0.14])
@pytest.mark.parametrize("m", [0.25, 4.0])
def test_the_reference_model_is_stable_at_both_ends_of_the_stroke_for_light_and_heavy_targets(x0, m):
    r, _ = radius(x0, dict(m=m, b=400.0 * m, k=1600.0 * m))
    assert r < 1.0


def test_the_reference_model_is_stable_pressed_on_a_stiff_wall():
    r, _ = radius(0.075, dict(m=4.0, b=1600.0, k=6400.0),
                  {"wall_on": True, "wall_position": 0.075, "wall_stiffness": 3e6}, xd=0.08)
    assert r < 1.0
