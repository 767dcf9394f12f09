"""Semi-wave utilisation after activation, thesis section 5.2 (eqs. 87-95).

References used here are independent of the implementation: the limit K(0) = pi/2, a direct
numerical integration of the elastica (Kirchhoff's pendulum, EI theta'' = -P sin theta), the
physical form of the interaction (eq. 87/88 with an actual section), and the quadratic eq. 95.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.special import ellipj, ellipk

from bendact_cli.design import utilisation as ut
from bendact_cli.errors import DesignError

RTOL_ALGEBRA = 1e-12  # two closed forms of the same expression: round-off only
RTOL_EQ95 = 1e-12  # brief: the eq. 95 root satisfies the equality to 1e-12
RTOL_ODE = 1e-7  # solve_ivp with rtol=atol=1e-11 over one semi-wave
RTOL_SMALL_ANGLE = 1e-6  # theta0 = 1e-9 rad: the bending term is O(15 theta0 lambda) of the axial one

PSI_RECT = 0.33  # Fig. 38
FU_OVER_E_FIG38 = 400e6 / 30e9  # fu = 400 MPa, E = 30 GPa


angles = st.floats(min_value=1e-3, max_value=3.0)
slender = st.floats(min_value=0.05, max_value=10.0)
psis = st.floats(min_value=0.1, max_value=0.5)
ratios = st.floats(min_value=1e-4, max_value=0.05)


@settings(max_examples=200, deadline=None)
@given(angles, slender, psis, ratios)
def test_eq94_equals_eq93_at_crown(theta0, lam, psi, ratio):
    """Eq. 94 is eq. 93 at omega = 0."""
    u93 = ut.semiwave_utilisation(theta0, lam, psi, ratio, omega=0.0).total
    u94 = ut.midspan_utilisation(theta0, lam, psi, ratio)
    assert u93 == pytest.approx(u94, rel=RTOL_ALGEBRA)


def test_small_inflexion_angle_tends_to_pure_axial_term():
    """theta0 -> 0: U -> 4 K^2/(pi^2 lambda^2) with K(0) = pi/2, i.e. 1 / lambda^2 (Euler load)."""
    lam = np.array([0.2, 0.5, 1.0, 2.5])
    theta0 = 1e-9
    res = ut.semiwave_utilisation(theta0, lam, PSI_RECT, FU_OVER_E_FIG38)
    np.testing.assert_allclose(res.total, 1.0 / lam**2, rtol=RTOL_SMALL_ANGLE)
    np.testing.assert_allclose(res.axial, 1.0 / lam**2, rtol=RTOL_SMALL_ANGLE)
    np.testing.assert_allclose(res.axial_share, 1.0, rtol=RTOL_SMALL_ANGLE)
    # first-order correction: bending/axial = pi k lambda sqrt(E/fu) / (K sqrt(Psi)) -> theta0 lambda sqrt(E/fu)/sqrt(Psi)
    ratio = res.bending / res.axial
    np.testing.assert_allclose(ratio, theta0 * lam / np.sqrt(FU_OVER_E_FIG38 * PSI_RECT), rtol=1e-6)


@pytest.mark.parametrize("theta0", [0.1, 0.6, 1.2, 2.0, 2.8])
def test_g_h_and_length_against_integrated_elastica(theta0):
    """Eqs. 58/89 and l/lc = 2K/pi against the integrated pendulum equation (P = EI = 1).

    Start at the inflexion omega = -pi/2 (theta = -theta0, M = 0); at arc length s the section
    parameter is omega = am(s - K, m) (eq. 54 inverted), where -N/P must equal g and
    |M|/(P lc) must equal |h| with lc = pi (eq. 59).
    """
    k = np.sin(theta0 / 2)
    m = k * k
    K = ellipk(m)
    s_end = 2 * K  # semi-wave length in units of sqrt(EI/P)
    sol = solve_ivp(
        lambda s, y: [y[1], -np.sin(y[0])], (0, s_end), [-theta0, 0.0], rtol=1e-11, atol=1e-11, dense_output=True
    )
    s = np.linspace(0, s_end, 41)
    theta, kappa = sol.sol(s)
    _, _, _, omega = ellipj(s - K, m)  # am(u, m)
    g_num = np.cos(theta)  # -N/P, eq. 57a
    h_num = np.abs(kappa) / np.pi  # |M| / (P lc) with EI = P = 1, lc = pi
    np.testing.assert_allclose(ut.axial_factor(omega, k), g_num, atol=RTOL_ODE)
    np.testing.assert_allclose(np.abs(ut.bending_factor(omega, k)), h_num, atol=RTOL_ODE)
    # the semi-wave ends at the next inflexion: theta = +theta0, zero curvature
    assert theta[-1] == pytest.approx(theta0, abs=RTOL_ODE)
    assert kappa[-1] == pytest.approx(0.0, abs=1e-6)
    assert ut.semiwave_length_ratio(k) * np.pi == pytest.approx(s_end, rel=RTOL_ALGEBRA)


def test_eq88_physical_equals_eq93_nondimensional():
    """Eq. 88 for a real rectangle (Psi = 1/3 exactly) and force vs eq. 93 via lambda of eq. 91."""
    b_w, d = 0.06, 0.02  # m
    A, I = b_w * d, b_w * d**3 / 12
    W = I / (d / 2)
    E, fu = 30e9, 400e6
    for theta0 in (0.05, 0.4, 1.1):
        k = np.sin(theta0 / 2)
        P = 2.0e3  # N
        lc = np.pi * np.sqrt(E * I / P)  # eq. 59
        length = ut.semiwave_length_ratio(k) * lc
        lam = length / np.pi * np.sqrt(A / I) * np.sqrt(fu / E)  # eq. 91
        psi = I / (A * (d / 2) ** 2)
        assert psi == pytest.approx(1 / 3)
        for omega in (0.0, 0.3, -1.0, np.pi / 2):
            u_phys = ut.utilisation_from_forces(P, lc, fu, A, W, omega, k)
            u_nd = ut.semiwave_utilisation(theta0, lam, psi, fu / E, omega).total
            assert u_nd == pytest.approx(u_phys, rel=RTOL_ALGEBRA)


@settings(max_examples=100, deadline=None)
@given(angles, slender, psis, ratios)
def test_crown_is_the_most_utilised_section(theta0, lam, psi, ratio):
    omega = np.linspace(-np.pi / 2, np.pi / 2, 101)
    u = ut.semiwave_utilisation(theta0, lam, psi, ratio, omega).total
    assert np.max(u) <= ut.midspan_utilisation(theta0, lam, psi, ratio) * (1 + RTOL_ALGEBRA)


@settings(max_examples=200, deadline=None)
@given(angles, psis, ratios, st.floats(min_value=0.05, max_value=1.0))
def test_eq95_root_satisfies_equality(theta0, psi, ratio, limit):
    lam = ut.min_rod_slenderness(theta0, psi, ratio, limit)
    assert ut.midspan_utilisation(theta0, lam, psi, ratio) == pytest.approx(limit, rel=RTOL_EQ95)
    # the bound is a minimum: a slightly stockier rod exceeds the limit
    assert ut.midspan_utilisation(theta0, lam * (1 - 1e-6), psi, ratio) > limit


def test_eq95_vectorised_and_small_angle_limit():
    theta0 = np.linspace(1e-8, 1.0, 7)
    lam = ut.min_rod_slenderness(theta0[:, None], np.array([0.25, 0.33]), FU_OVER_E_FIG38)
    assert lam.shape == (7, 2)
    # theta0 -> 0: 1/lambda^2 = 0.3
    assert lam[0, 0] == pytest.approx(1 / np.sqrt(0.3), rel=1e-6)
    assert np.all(np.diff(lam, axis=0) > 0)  # more curvature needs a more slender rod


def test_fig40_axial_share_in_unit_interval_and_decreasing():
    """Fig. 40 text: 'for low theta0 the axial effect is the most limiting; as the curvature increases
    bending dominates'; also 'low slenderness leads to higher utilisation due to axial forces'."""
    theta0 = np.linspace(1e-4, 1.98, 400)  # up to the maximum of k/K(k) (1.985 rad)
    lam = np.array([0.2, 0.5, 1.0, 1.5, 2.5])
    share = ut.axial_share(theta0[:, None], lam, PSI_RECT, FU_OVER_E_FIG38)
    assert np.all((share >= 0) & (share <= 1))
    assert np.all(np.diff(share, axis=0) < 0)
    assert np.all(np.diff(share, axis=1) < 0)  # stockier rods: more axial share
    assert np.all(share[0] > 0.95)
    # at theta0 = 0.1 (10 % deck gradient) the axial share is low but not negligible
    s01 = ut.axial_share(0.1, 1.0, PSI_RECT, FU_OVER_E_FIG38)
    assert 0.02 < s01 < 0.5


def test_fig38_39_41_trends():
    """Fig. 38: lower slenderness -> higher utilisation; Fig. 39: higher Psi -> lower; Fig. 41: higher fu/E -> lower."""
    theta0 = np.linspace(0.05, 1.5, 30)[:, None]
    u_lam = ut.midspan_utilisation(theta0, np.array([0.5, 1.0, 2.0]), PSI_RECT, FU_OVER_E_FIG38)
    assert np.all(np.diff(u_lam, axis=1) < 0)
    assert np.all(np.diff(u_lam, axis=0) > 0)
    u_psi = ut.midspan_utilisation(theta0, 1.0, np.array([0.25, 0.31, 0.33, 0.5]), FU_OVER_E_FIG38)
    assert np.all(np.diff(u_psi, axis=1) < 0)
    u_mat = ut.midspan_utilisation(theta0, 1.0, PSI_RECT, np.array([2.5e-3, 5e-3, 10e-3, 20e-3]))
    assert np.all(np.diff(u_mat, axis=1) < 0)


def test_negative_inflexion_angle_is_symmetric():
    assert ut.midspan_utilisation(-0.7, 1.2, 0.3, 0.01) == pytest.approx(ut.midspan_utilisation(0.7, 1.2, 0.3, 0.01))


@pytest.mark.parametrize(
    "kwargs, key",
    [
        (dict(inflexion_angle=3.2, rod_slenderness=1.0, shape_factor=0.3, fu_over_E=0.01), "inflexion_angle"),
        (dict(inflexion_angle=0.3, rod_slenderness=0.0, shape_factor=0.3, fu_over_E=0.01), "rod_slenderness"),
        (dict(inflexion_angle=0.3, rod_slenderness=1.0, shape_factor=-1, fu_over_E=0.01), "shape_factor"),
        (dict(inflexion_angle=0.3, rod_slenderness=1.0, shape_factor=0.3, fu_over_E=np.nan), "fu_over_E"),
    ],
)
def test_bad_input_names_the_variable(kwargs, key):
    with pytest.raises(DesignError) as exc:
        ut.semiwave_utilisation(**kwargs)
    assert exc.value.key == key


def test_min_slenderness_rejects_bad_limit():
    with pytest.raises(DesignError) as exc:
        ut.min_rod_slenderness(0.3, 0.3, 0.01, utilisation_limit=0.0)
    assert exc.value.key == "utilisation_limit"


def test_g_h_against_mechanics_elastica_section_forces():
    """Eq. 89 vs eq. 58 as implemented in mechanics.elastica: g = -N/P, |h| = |M|/(P lc), l = half-wave."""
    from bendact_cli.mechanics import elastica

    omega = np.linspace(-np.pi / 2, np.pi / 2, 25)[:, None]
    k = np.sin(np.array([0.05, 0.5, 1.3, 2.5]) / 2)
    P, lc = 3.7e3, 2.2
    N, _, M = elastica.section_forces(omega, k, P, lc)
    np.testing.assert_allclose(ut.axial_factor(omega, k), -N / P, rtol=RTOL_ALGEBRA, atol=1e-15)
    np.testing.assert_allclose(np.abs(ut.bending_factor(omega, k)), np.abs(M) / (P * lc), rtol=RTOL_ALGEBRA, atol=1e-15)
    np.testing.assert_allclose(ut.semiwave_length_ratio(k) * lc, elastica.half_wave_length(k, lc), rtol=RTOL_ALGEBRA)
