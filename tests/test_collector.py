"""The cycle collector is paused while a run steps: restored after, shared by concurrent
runs, and safe because a run leaves no cyclic garbage that grows with its length."""
import gc
import threading

import pytest

from harness.cosim.collector import collector_paused
from harness.cosim.master import Setup, run
from harness.paper.experiment import setup_for
from harness.paper.scenarios import CONTACT


@pytest.fixture
def collector_on():
    was = gc.isenabled()
    gc.enable()
    yield
    if was:
        gc.enable()
    else:
        gc.disable()


@pytest.mark.fmu
@pytest.mark.parametrize("enabled_before", [True, False])
def test_a_run_pauses_the_collector_and_leaves_it_as_it_found_it(fmus, enabled_before, collector_on):
    seen = []

    def source(t):
        seen.append(gc.isenabled())
        return {"u_valve_a": 5.0}
    if not enabled_before:
        gc.disable()
    res = run(Setup(fmus={"plant": fmus["plant"]}, connections=[], step=1e-3, stop_time=0.01,
                    sources={"cmd": source}, record={"plant": ["x"], "cmd": ["u_valve_a"]}))
    assert res.error is None
    assert seen and not any(seen)                      # off inside the run
    assert gc.isenabled() is enabled_before            # as before after it


def test_concurrent_pauses_end_with_the_last_of_them(collector_on):
    inside, release = threading.Event(), threading.Event()

    def other():
        with collector_paused():
            inside.set()
            release.wait(10.0)
    t = threading.Thread(target=other)
    with collector_paused():
        t.start()
        assert inside.wait(10.0)
    assert not gc.isenabled()                          # the other run still steps
    release.set()
    t.join(10.0)
    assert gc.isenabled()


def test_a_pause_ends_also_when_the_run_raises(collector_on):
    with pytest.raises(RuntimeError):
        with collector_paused():
            raise RuntimeError("a run that fails")
    assert gc.isenabled()


def _cyclic_garbage_of(setup) -> int:
    """Unreachable objects a run leaves, counted with the collector kept off throughout (else
    its first automatic collection after the run would take them unseen)."""
    gc.disable()
    gc.collect()
    res = run(setup)
    assert res.error is None
    return gc.collect()


@pytest.mark.fmu
def test_a_closed_loop_run_makes_no_cyclic_garbage_that_grows_with_its_length(fmus, collector_on):
    found = {d: _cyclic_garbage_of(setup_for(CONTACT, fmus, duration=d)) for d in (0.5, 2.0)}
    # a cycle made per step would leave 1500 more objects at least after the longer run
    assert found[2.0] <= found[0.5] + 100, found


@pytest.mark.fmu
def test_the_garbage_count_sees_a_cycle_made_per_step(fmus, collector_on):
    """The check above can fail: a source that makes one cycle per point is seen."""
    setup = setup_for(CONTACT, fmus, duration=0.5)
    reference = setup.sources["reference"]

    def cyclic(t):
        a = []
        a.append(a)
        return reference(t)
    setup.sources["reference"] = cyclic
    assert _cyclic_garbage_of(setup) >= 500
