"""The controller FMU drives a plant that is not ours (examples/controller_with_other_plant.py)."""
import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.fmu
EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "controller_with_other_plant.py"


def test_the_controller_tracks_a_sine_on_another_cylinder(tmp_path):
    spec = importlib.util.spec_from_file_location("controller_with_other_plant", EXAMPLE)
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    result, err = example.run_example(duration=4.0, fmu_dir=tmp_path)
    assert result.error is None
    assert np.ptp(result["x_meas"][2500:]) > 0.05      # it really moves +-30 mm
    assert err < 1e-3
