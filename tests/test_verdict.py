"""The stability verdict on synthetic signals: a decaying oscillation is stable, a sustained
one is not (with its frequency and peak to peak), a single stick-slip step is no
oscillation, a trip, a saturated force and a failed run are unstable; steady values exist
only once the reference has stopped; the valve-activity metrics measure what they say."""
import math

import numpy as np
import pytest

from harness.cosim.master import Result
from harness.paper import verdict as vd
from harness.paper.metrics import summarise
from harness.paper.valves import valve_at_limit_fraction, valve_hf_rms
from harness.paper.scenarios import CONTACT

K, WALL, XD = 1600.0, 0.0556, 0.060
T = np.arange(0, 4.0 + 5e-4, 1e-3)
STOP = 1.833                                   # the contact scenario's ramp ends here


def contact_cols(f_contact, **extra):
    """A piston at rest on the wall, the actuator force at k dx: only ``f_contact`` moves."""
    n = len(T)
    x = np.full(n, WALL + 1e-5)
    cols = {"x": x, "xd": np.full(n, XD), "f_contact": np.asarray(f_contact, dtype=float),
            "f_act": K * (XD - x), "pa": np.full(n, 2.1e5), "pb": np.full(n, 1.9e5),
            "u_valve_a": np.full(n, 4.5), "u_valve_b": np.full(n, 5.5), "force_saturated": np.zeros(n),
            "fault": np.zeros(n)}
    cols.update(extra)
    return cols


def judge(cols, **kw):
    return vd.judge(T, cols, k=K, wall=WALL, reference_stop_s=STOP, **kw)


def test_a_decaying_oscillation_is_stable():
    ring = np.where(T > 2.0, 20 * np.exp(-(T - 2.0) / 0.1) * np.sin(2 * np.pi * 90 * T), 0.0)
    v = judge(contact_cols(7.0 + ring))
    assert v.stable and v.instability == "" and not v.oscillations
    assert v.criteria == "contact" and v.window_s == [pytest.approx(3.0), 4.0]


@pytest.mark.parametrize("frequency", [3.7, 23.0, 87.3])
def test_a_sustained_oscillation_is_unstable_with_its_frequency_and_amplitude(frequency):
    amplitude = 8.0
    v = judge(contact_cols(20.0 + amplitude * np.sin(2 * np.pi * frequency * T + 0.4)))
    assert not v.stable
    osc = v.oscillations[0]
    assert osc.signal == "contact force"
    assert osc.frequency_Hz == pytest.approx(frequency, rel=0.05)
    assert osc.peak_to_peak == pytest.approx(2 * amplitude, rel=0.05)
    assert "sustained oscillation of contact force" in v.instability and "Hz" in v.instability


def test_an_oscillation_within_the_contact_band_is_not_sustained():
    """1 N + 5 % of k dx peak to peak is the spec's band of no sustained oscillation."""
    band = vd.CONTACT_PP_ABS + vd.CONTACT_PP_REL * K * (XD - WALL)
    assert judge(contact_cols(7.0 + 0.45 * band * np.sin(2 * np.pi * 80 * T))).stable
    assert not judge(contact_cols(7.0 + 0.55 * band * np.sin(2 * np.pi * 80 * T))).stable


def test_a_single_stick_slip_step_in_the_window_is_no_oscillation():
    v = judge(contact_cols(np.where(T < 3.1, 17.8, 13.4)))
    assert v.stable, v.instability


def test_other_signals_name_what_oscillates():
    n = len(T)
    cols = contact_cols(np.full(n, 7.0), pa=2.1e5 + 3e4 * np.sin(2 * np.pi * 60 * T),
                        u_valve_a=5 + 5 * np.sign(np.sin(2 * np.pi * 60 * T)))
    v = judge(cols)
    assert [o.signal for o in v.oscillations] == ["chamber pressure", "valve command"]
    assert all(o.frequency_Hz == pytest.approx(60, rel=0.05) for o in v.oscillations)


def test_a_steady_force_off_k_dx_is_unstable():
    cols = contact_cols(np.full(len(T), 7.0))
    cols["f_act"] = cols["f_act"] + 2.0
    v = judge(cols)
    assert not v.stable and "steady actuator force +2.0 N off k dx" in v.instability
    assert judge(cols, force_law=False).stable            # the load-cell law's force carries f_loadcell


def test_a_monitor_trip_saturation_and_a_failed_run_are_unstable():
    trip = contact_cols(np.full(len(T), 7.0), fault=np.where(T >= 1.5, 4.0, 0.0))
    v = judge(trip)
    assert not v.stable and "monitor trip (code 4) at 1.50 s" in v.instability
    saturated = contact_cols(np.full(len(T), 7.0), force_saturated=np.where(T > 3.9, 1.0, 0.0))
    v = judge(saturated)
    assert not v.stable and "force saturation" in v.instability and "+x" in v.instability
    earlier = contact_cols(np.full(len(T), 7.0), force_saturated=np.where(T < 1.0, -1.0, 0.0))
    assert judge(earlier).stable                          # saturated once, not at the end
    v = judge(contact_cols(np.full(len(T), 7.0)), error="plant: fmi2DoStep failed")
    assert not v.stable and v.instability.startswith("run failed") and "fmi2DoStep" in v.instability


def test_a_run_that_ends_before_the_reference_has_stopped_is_not_judged_at_rest():
    ringing = contact_cols(20.0 + 8.0 * np.sin(2 * np.pi * 50 * T))
    v = vd.judge(T, ringing, k=K, wall=WALL, reference_stop_s=3.5)
    assert v.stable and v.window_s is None and "not judged at rest" in v.criteria


def test_free_motion_tracking_error_names_the_oscillation():
    xd = 0.075 + 0.025 * np.sin(2 * np.pi * 1.5 * T)
    x = xd + 6e-3 * np.sin(2 * np.pi * 12.0 * T)
    v = vd.judge(T, {"x": x, "xd": xd}, reference_stop_s=math.inf, tracking_from=0.9)
    assert not v.stable and v.instability.startswith("tracking error")
    assert v.oscillations[0].frequency_Hz == pytest.approx(12.0, rel=0.05)
    assert vd.judge(T, {"x": xd + 1e-3 * np.sin(2 * np.pi * 1.5 * T), "xd": xd}).stable


def test_the_reference_stops_when_its_rates_are_zero_to_the_end():
    t = np.arange(0, 2, 1e-3)
    ramp = [CONTACT.reference(ti) for ti in t]
    stop = vd.reference_stop(t, [r[1] for r in ramp], [r[2] for r in ramp])
    assert stop == pytest.approx(0.5 + 0.040 / 0.030, abs=1.5e-3)
    assert vd.reference_stop(t, np.cos(t), -np.sin(t)) == math.inf
    assert vd.reference_stop(t, np.zeros_like(t), np.zeros_like(t)) == 0.0


def _result(duration, f_contact_of_t):
    t = np.arange(0, duration + 5e-4, 1e-3)
    xd = np.array([CONTACT.reference(ti)[0] for ti in t])
    x = np.minimum(xd, WALL)
    cols = {"x": x, "xd": xd, "f_contact": f_contact_of_t(t, x), "f_act": K * (xd - x),
            "pa": np.full(len(t), 2e5), "pb": np.full(len(t), 2e5), "fault": np.zeros(len(t)),
            "u_valve_a": np.full(len(t), 5.0), "u_valve_b": np.full(len(t), 5.0)}
    return Result(t, cols, {})


def test_steady_values_only_once_the_reference_has_stopped():
    settled = summarise(CONTACT, _result(4.0, lambda t, x: np.where(x >= WALL, 7.0, 0.0)))
    assert settled["stable"] and settled["steady_window_s"][0] >= STOP
    assert settled["steady_contact_force_N"] == pytest.approx(7.0)
    assert settled["steady_force_error_N"] == pytest.approx(7.0 - settled["target_contact_force_N"])
    assert settled["target_contact_force_N"] < settled["k_times_dx_N"]      # the wall (3e5 N/m) in series
    assert settled["settling_time_s"] >= 0
    early = summarise(CONTACT, _result(STOP + 0.2, lambda t, x: np.where(x >= WALL, 7.0, 0.0)))
    for key in ("steady_contact_force_N", "steady_actuator_force_N", "steady_force_error_N", "settling_time_s"):
        assert math.isnan(early[key]), key
    ringing = summarise(CONTACT, _result(4.0, lambda t, x: np.where(x >= WALL, 20 + 8 * np.sin(2 * np.pi * 90 * t), 0)))
    assert not ringing["stable"] and math.isnan(ringing["steady_contact_force_N"])
    assert math.isnan(ringing["settling_time_s"]) and ringing["peak_contact_force_N"] > 20


def test_valve_activity_above_50_hz_and_at_the_limits():
    t = np.arange(0, 2, 1e-3)
    slow = 5 + 3 * np.sin(2 * np.pi * 5 * t)
    chatter = 0.4 * np.sin(2 * np.pi * 150 * t)
    assert valve_hf_rms(t, slow, slow) < 0.01                       # actuation is not chatter
    assert valve_hf_rms(t, slow, slow + chatter) == pytest.approx(0.4 / math.sqrt(2), rel=0.05)
    clipped = np.clip(5 + 8 * np.sin(2 * np.pi * 5 * t), 0.0, 10.0)
    share = valve_at_limit_fraction(clipped, np.full(len(t), 5.0))
    assert share == pytest.approx(np.mean((clipped == 0) | (clipped == 10)))
    assert 0.2 < share < 0.6 and valve_at_limit_fraction(slow, slow) == 0.0
    assert math.isnan(valve_hf_rms(np.arange(0, 2, 0.02), slow[::20], slow[::20]))   # 50 Hz is beyond Nyquist


def test_broadband_jitter_from_sensor_noise_is_no_oscillation_but_a_limit_cycle_in_it_is():
    """Noise makes the contact force jitter over the whole band: not periodic, so not an
    oscillation of the loop; the same jitter with a limit cycle riding on it is one."""
    rng = np.random.default_rng(7)
    jitter = 2.0 * rng.standard_normal(len(T))          # ~12 N peak to peak, broadband
    assert vd.periodic_share(T, jitter) < 0.2
    assert judge(contact_cols(7.0 + jitter)).stable
    cycle = 7.0 + jitter + 10.0 * np.sin(2 * np.pi * 75 * T)
    assert vd.periodic_share(T, cycle - 7.0) > vd.PERIODIC_SHARE
    v = judge(contact_cols(cycle))
    assert not v.stable and v.oscillations[0].frequency_Hz == pytest.approx(75, rel=0.05)


def test_a_limit_cycle_with_harmonics_is_periodic():
    square = np.sign(np.sin(2 * np.pi * 30 * T))
    assert vd.periodic_share(T, square) > vd.PERIODIC_SHARE


def test_contact_lost_at_rest_is_unstable():
    bounce = np.where((T > 3.2) & (np.sin(2 * np.pi * 3 * T) > 0.95), 0.0, 7.0)
    v = judge(contact_cols(bounce))
    assert not v.stable and "contact lost at rest" in v.instability


def test_a_tracking_error_at_the_references_frequency_is_forced_not_an_oscillation():
    """A sine tracked with an error that follows it (friction the compensation does not
    know): a question of accuracy; an error at a frequency of its own is an oscillation."""
    t = np.arange(0, 2.5 + 5e-4, 1e-3)
    xd = 0.075 + 0.025 * np.sin(2 * np.pi * 1.5 * t)
    lagging = 0.075 + 0.025 * np.sin(2 * np.pi * 1.5 * t - 0.4)            # ~10 mm behind
    ringing = xd + 0.005 * np.sin(2 * np.pi * 31.0 * t)
    assert vd.forced(t, lagging - xd, xd) and not vd.forced(t, ringing - xd, xd)
    cols = {"x": lagging, "xd": xd, "fault": np.zeros(len(t)), "force_saturated": np.zeros(len(t))}
    assert vd.judge(t, cols, k=800.0).stable
    v = vd.judge(t, {**cols, "x": ringing}, k=800.0)
    assert not v.stable and v.oscillations[0].frequency_Hz == pytest.approx(31.0, rel=0.05)


def test_a_slow_transient_still_settling_is_no_sustained_oscillation():
    slow = 7.0 + 6.0 * np.cos(2 * np.pi * 0.9 * (T - 3.0))                # under one period left
    assert judge(contact_cols(slow)).stable
