"""The event-locating Dormand-Prince integrator on problems with known solutions."""
import math

import pytest

from fmu_src.pneumatic_impedance.ode import StepBudget, TooManySteps, integrate

G = 9.81


def decay(t, y):
    return [-y[0]]


def falling(t, y):
    """Ball in free fall: height and velocity."""
    return [y[1], -G]


def test_exponential_decay_matches_exp_minus_t_to_the_tolerance():
    for rtol in (1e-6, 1e-9):
        r = integrate(decay, 0.0, [1.0], 2.0, 1e-3, rtol=rtol, atol=[rtol * 1e-3], h_max=0.5)
        assert r.reached_end and r.event is None and r.event_index is None
        assert r.t == 2.0                                   # lands exactly on t_end
        assert abs(r.y[0] - math.exp(-2.0)) <= 10 * rtol * math.exp(-2.0)
        assert r.dydt == [-r.y[0]]                           # the last stage is f(t_end, y)
        assert 0.0 < r.h_next <= 0.5


def test_a_dropped_ball_hits_the_ground_at_the_analytic_time_within_event_tol():
    h0, tol = 1.0, 1e-10
    t_hit = math.sqrt(2.0 * h0 / G)
    events = {"ceiling": lambda y: y[0] - 2.0, "ground": lambda y: y[0]}
    r = integrate(falling, 0.0, [h0, 0.0], 5.0, 1e-3, rtol=1e-8, atol=[1e-10, 1e-10], h_max=0.1,
                  events=events, event_tol=tol)
    assert not r.reached_end and r.event == "ground" and r.event_index == 1
    assert r.dydt is None
    assert 0.0 <= r.t - t_hit <= tol + 1e-14                 # located just past the root
    assert r.y[0] <= 0.0 and abs(r.y[0]) <= G * t_hit * (tol + 1e-14)
    # bounce (elastic) and fall again: the next impact is two flight times later
    r2 = integrate(falling, r.t, [0.0, -r.y[1]], 5.0, r.h_next, rtol=1e-8, atol=[1e-10, 1e-10],
                   h_max=0.1, events={"ground": lambda y: y[0]}, event_tol=tol)
    assert r2.event == "ground" and r2.event_index == 0
    assert abs(r2.t - 3.0 * t_hit) <= 1e-8


def test_no_event_fires_without_a_sign_change():
    r = integrate(falling, 0.0, [1.0, 0.0], 0.3, 1e-3, rtol=1e-8, atol=[1e-10, 1e-10], h_max=0.1,
                  events={"ground": lambda y: y[0]})
    assert r.reached_end and r.t == 0.3
    assert r.y[0] == pytest.approx(1.0 - 0.5 * G * 0.3 ** 2, abs=1e-12)   # quadratic: exact in DP5


def test_a_step_budget_runs_out_after_exactly_its_steps_and_is_shared_by_calls():
    def run(budget):
        args = dict(rtol=1e-8, atol=[1e-12], h_max=1.0, budget=budget)
        r = integrate(decay, 0.0, [1.0], 1.0, 1e-4, **args)
        return integrate(decay, r.t, r.y, 2.0, r.h_next, dydt=r.dydt, **args)

    big = StepBudget(10_000)
    run(big)
    used = 10_000 - big.left
    assert used > 10                                          # both calls took steps
    exact = StepBudget(used)
    assert run(exact).t == 2.0 and exact.left == 0            # deterministic: same count again
    with pytest.raises(TooManySteps, match="budget ran out.*the ODE is too stiff"):
        run(StepBudget(used - 1, "the ODE"))
