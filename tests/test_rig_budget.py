"""The real-time budget replay (``harness.bench.rig_budget``) times the controller FMU as a rig
calls it; it is only a fair measure if it computes what the closed loop computed."""
import numpy as np
import pytest

from harness.paper.experiment import setup_for
from harness.cosim.master import run
from harness.bench.rig_budget import budget, controller_samples
from harness.paper.scenarios import CONTACT


@pytest.mark.fmu
def test_the_controller_alone_fed_the_recorded_inputs_gives_the_recorded_valve_commands(fmus):
    setup = setup_for(CONTACT, fmus, duration=0.5)
    result = run(setup)
    assert result.error is None
    seconds, outputs = controller_samples(fmus["controller"], result, setup.parameters["controller"], setup.step)
    assert len(seconds) == len(result.time) and np.all(seconds > 0.0)
    for name in ("u_valve_a", "u_valve_b", "fd"):
        assert np.array_equal(outputs[name], result[name]), name   # deterministic: bit for bit
    assert np.ptp(result["u_valve_a"]) > 0.2                         # the commands really moved


def test_budget_percentiles_and_margins_of_a_known_sample_set():
    samples = np.full(1000, 20e-6)
    samples[-1] = 500e-6                       # one late sample: the maximum only
    b = budget(samples, 1e-3)
    assert b["median_us"] == pytest.approx(20.0) and b["p99_us"] == pytest.approx(20.0)
    assert b["max_us"] == pytest.approx(500.0)
    assert b["margin_p99"] == pytest.approx(50.0)
    assert 20.0 < b["p999_us"] < 500.0         # numpy's linear interpolation between the two


@pytest.fixture(scope="module")
def native_controller(tmp_path_factory):
    from fmu_src.c_compiler import find_compiler
    if not find_compiler():
        pytest.skip("no C compiler: no standalone C FMU, no C rig")
    from fmu_build.standalone import build_native
    return build_native(tmp_path_factory.mktemp("native"), roles=("controller",), win64=False)["controller"]


@pytest.mark.fmu
def test_the_c_rig_replays_the_standalone_controller_as_fmpy_does(fmus, native_controller, tmp_path):
    """The C host (``controller_rig.c``) makes the calls the fmpy replay makes, so the
    standalone controller computes there what it computes in the closed loop."""
    from harness.bench.rig_budget import controller_samples_c
    setup = setup_for(CONTACT, {**fmus, "controller": native_controller}, duration=0.3)
    result = run(setup)
    assert result.error is None
    seconds, outputs = controller_samples_c(native_controller, result, setup.parameters["controller"],
                                            setup.step, tmp_path)
    assert len(seconds) == len(result.time) and np.all(seconds > 0.0)
    _, via_fmpy = controller_samples(native_controller, result, setup.parameters["controller"], setup.step)
    for name in ("u_valve_a", "u_valve_b", "fd"):
        assert np.array_equal(outputs[name], result[name]), name
        assert np.array_equal(outputs[name], via_fmpy[name]), name
