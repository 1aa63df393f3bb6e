"""Flow function (13)-(16): analytic values and the sign convention of (14)."""
import math

import pytest

from fmu_src.pneumatic_impedance.gas import OrificeFlow, flow_constants

T = 293.15


def test_constants_of_eq16_match_the_paper():
    c1, c2, cr = flow_constants(1.4, 287.0)
    assert c1 == pytest.approx(0.040418, abs=1e-6)
    assert c2 == pytest.approx(0.156174, abs=1e-6)
    assert cr == pytest.approx(0.5283, abs=1e-4)


def test_choked_value_is_c1_pu_over_sqrt_t():
    f = OrificeFlow(1.4, 287.0, T, 0.995)
    for pu in (2e5, 6.2e5, 1e6):
        for ratio in (0.0, 0.1, 0.3, f.cr):
            assert f.psi(pu, ratio * pu) == pytest.approx(f.c1 * pu / math.sqrt(T), rel=1e-12)


def test_unchoked_branch_is_continuous_at_cr_and_has_its_maximum_there():
    f = OrificeFlow(1.4, 287.0, T, 0.995)
    pu = 6e5

    def unchoked(r):
        return f.c2 * pu / math.sqrt(T) * r ** (1 / 1.4) * math.sqrt(1 - r ** (0.4 / 1.4))
    assert unchoked(f.cr) == pytest.approx(f.c1 * pu / math.sqrt(T), rel=1e-12)
    eps = 1e-6
    assert f.psi(pu, (f.cr + eps) * pu) == pytest.approx(f.psi(pu, f.cr * pu), rel=1e-9)
    # the subsonic formula peaks at the critical ratio: flow decreases on both sides
    assert unchoked(f.cr - 1e-3) < unchoked(f.cr) > unchoked(f.cr + 1e-3)


def test_zero_at_zero_drop_and_continuous_at_the_regularisation_threshold():
    f = OrificeFlow(1.4, 287.0, T, 0.995)
    pu = 4e5
    assert f.psi(pu, pu) == 0.0
    r = f.linear_ratio
    exact = f.c2 * pu / math.sqrt(T) * r ** (1 / 1.4) * math.sqrt(1 - r ** (0.4 / 1.4))
    assert f.psi(pu, r * pu) == pytest.approx(exact, rel=1e-12)
    assert f.psi(pu, (r + 1e-12) * pu) == pytest.approx(exact, rel=1e-6)
    # finite slope: halfway into the linear zone the flux is half the threshold value
    assert f.psi(pu, (1 + r) / 2 * pu) == pytest.approx(exact / 2, rel=1e-12)


def test_reverse_flow_is_antisymmetric():
    f = OrificeFlow(1.4, 287.0, T, 0.995)
    for a, b in ((6e5, 2e5), (3e5, 2.9e5), (1e5, 7e5)):
        assert f.psi(a, b) == pytest.approx(-f.psi(b, a), rel=1e-15)


@pytest.mark.parametrize("p_chamber", [1.2e5, 3e5, 5.5e5])
def test_signs_of_eq14(p_chamber):
    f = OrificeFlow(1.4, 287.0, T, 0.995)
    ps, patm = 6.2e5, 101325.0
    assert f.valve_mass_flow(+1e-6, p_chamber, ps, patm) > 0      # supply -> chamber
    assert f.valve_mass_flow(-1e-6, p_chamber, ps, patm) < 0      # chamber -> exhaust
    assert f.valve_mass_flow(0.0, p_chamber, ps, patm) == 0.0
    # (13): m_dot = A Psi with Psi(Ps, P) for A >= 0 and Psi(P, Patm) for A < 0
    assert f.valve_mass_flow(2e-6, p_chamber, ps, patm) == pytest.approx(2e-6 * f.psi(ps, p_chamber))
    assert f.valve_mass_flow(-2e-6, p_chamber, ps, patm) == pytest.approx(-2e-6 * f.psi(p_chamber, patm))


def test_flow_reverses_when_the_chamber_is_above_the_upstream_pressure():
    f = OrificeFlow(1.4, 287.0, T, 0.995)
    ps, patm = 6.2e5, 101325.0
    assert f.valve_mass_flow(+1e-6, 7e5, ps, patm) < 0     # chamber above supply: flows back
    assert f.valve_mass_flow(-1e-6, 0.9e5, ps, patm) > 0   # chamber below atmosphere: sucks in
