"""Closed-form inflexional elastica (thesis eqs. 50-64) against direct integration of the ODE.

The elastica ODE in the frame of the line of thrust (eqs. 50-57): ``theta' = P y / EI``
(from ``M = EI kappa = -P y`` with ``kappa = -theta'``), ``x' = cos(theta)``, ``y' = -sin(theta)``,
hence ``theta'' = -(P/EI) sin(theta)``; started at the inflexion ``theta = -theta0, x = y = 0``.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import elastica as el

ODE_TOL = 1e-8          # solve_ivp rtol=atol=1e-11 over three half-waves: error well below this
IDENTITY_TOL = 1e-12    # algebraic identities evaluated in double precision


def _ode(EI, P, theta0, s_end, s_eval):
    def rhs(s, z):
        th, x, y = z
        return [P * y / EI, np.cos(th), -np.sin(th)]
    sol = solve_ivp(rhs, (0.0, s_end), [-theta0, 0.0, 0.0], t_eval=s_eval, rtol=1e-11, atol=1e-11,
                    method="DOP853")
    return sol.y


@pytest.mark.parametrize("theta0_deg", [5, 20, 40, 60, 90, 120, 150, 170])
@pytest.mark.parametrize("EI,P", [(1 / np.pi**2, 1.0), (23.72e3, 50e3)])
def test_closed_form_matches_ode_over_three_half_waves(theta0_deg, EI, P):
    """Eqs. 51, 54, 56: theta, s, x, y vs solve_ivp over omega in [-pi/2, 5pi/2] (3 half-waves)."""
    theta0 = np.radians(theta0_deg)
    k = el.inflexion_parameter(theta0)
    lc = el.critical_length(EI, P)
    omega = np.linspace(-np.pi / 2, 2.5 * np.pi, 61)
    s = el.arc_length(omega, k, lc)
    x, y = el.coordinates(omega, k, lc)
    th, xo, yo = _ode(EI, P, theta0, s[-1], np.clip(s, 0.0, s[-1]))   # s[0] = 0 up to round-off
    scale = lc
    assert np.max(np.abs(el.theta_of_omega(omega, k) - th)) < ODE_TOL
    assert np.max(np.abs(x - xo)) / scale < ODE_TOL
    assert np.max(np.abs(y - yo)) / scale < ODE_TOL
    # eq. 58 vs eq. 57 evaluated with the ODE state
    N, V, M = el.section_forces(omega, k, P, lc)
    assert np.max(np.abs(N + P * np.cos(th))) / P < ODE_TOL
    # eq. 57b prints V = +P sin(theta) but eq. 58b is -P sin(theta): 58b (normal = tangent turned +90 deg)
    assert np.max(np.abs(V + P * np.sin(th))) / P < ODE_TOL
    assert np.max(np.abs(M + P * yo)) / (P * lc) < ODE_TOL


def test_half_wave_lengths_and_inflexions():
    """Inflexions at omega = -pi/2 + j pi: y = 0, M = 0, |theta| = theta0; half-wave = 2K lc/pi."""
    k = np.sin(np.radians(20))
    lc = 2.5
    om = -np.pi / 2 + np.pi * np.arange(5)
    x, y = el.coordinates(om, k, lc)
    assert np.allclose(y, 0, atol=IDENTITY_TOL)
    assert np.allclose(np.abs(el.theta_of_omega(om, k)), np.radians(40), atol=IDENTITY_TOL)
    s = el.arc_length(om, k, lc)
    assert np.allclose(np.diff(s), el.half_wave_length(k, lc), rtol=IDENTITY_TOL)
    # small-k limit: Euler half-wave length equals the critical length
    assert el.half_wave_length(1e-9, lc) == pytest.approx(lc, rel=1e-12)


def test_thesis_chapter3_inflexional_elastica_length_ratio():
    """thesis_tables.yaml ch.3 note: L/chord = K(k)/(2E(k) - K(k)) for k = sin 15 deg (L0 = 10.725 for chord 10)."""
    k = np.sin(np.radians(15))
    s = el.arc_length(np.pi / 2, k)
    x, _ = el.coordinates(np.pi / 2, k)
    assert 10 * s / x == pytest.approx(10.725, abs=5e-4)


@given(theta0=st.floats(0.05, 3.0), branch=st.integers(-3, 3), frac=st.floats(-0.999, 0.999))
@settings(max_examples=50, deadline=None)
def test_omega_of_theta_inverts_theta_of_omega_on_every_branch(theta0, branch, frac):
    """Eq. 51 on half-wave b: omega = b pi + (-1)^b asin(sin(theta/2)/k) recovers theta and the branch."""
    k = el.inflexion_parameter(theta0)
    theta = frac * theta0
    om = el.omega_of_theta(theta, k, branch)
    assert el.theta_of_omega(om, k) == pytest.approx(theta, abs=1e-11)
    assert el.branch_of_omega(om) == branch
    assert np.sign(np.cos(om)) == (1 if branch % 2 == 0 else -1) or abs(np.cos(om)) < 1e-12


def test_omega_of_theta_rejects_non_real_elastica():
    with pytest.raises(DesignError) as exc:
        el.omega_of_theta(np.radians(50), np.sin(np.radians(20)), key="theta_prev[0]")
    assert exc.value.key == "theta_prev[0]"
    assert "no real elastica" in exc.value.message


def test_arc_length_inverse_is_unbounded():
    """omega_of_arc_length inverts arc_length over several half-waves (Jacobi amplitude)."""
    k = np.array([0.1, 0.5, 0.9])[:, None]
    om = np.linspace(-np.pi / 2, 3.4 * np.pi, 40)[None, :]
    s = el.arc_length(om, k, 3.0)
    assert np.allclose(el.omega_of_arc_length(s, k, 3.0), om, atol=1e-10)


def test_static_invariants_constant_along_elastica():
    """Eq. 96: H = M^2/(2EI) + N = P(2k^2 - 1) and sqrt(N^2 + V^2) = P along the elastica."""
    EI, P = 23.72e3, 50e3
    k = 0.3
    lc = el.critical_length(EI, P)
    om = np.linspace(-2.0, 7.0, 101)
    N, V, M = el.section_forces(om, k, P, lc)
    H, PP = el.static_invariants(N, V, M, EI)
    assert np.allclose(H, P * (2 * k * k - 1), rtol=1e-12)
    assert np.allclose(PP, P, rtol=1e-12)


def test_scaling_relations():
    """Eqs. 59, 63, 64 are mutually consistent; dimensionless coordinates scale with lc (eq. 60)."""
    EI, P = 23.72e3, 50e3
    lc = el.critical_length(EI, P)
    assert el.stiffness_for_critical_length(P, lc) == pytest.approx(EI, rel=1e-14)
    assert el.force_for_critical_length(EI, lc) == pytest.approx(P, rel=1e-14)
    om = np.linspace(-np.pi / 2, np.pi / 2, 7)
    z, xi, eta = el.dimensionless_coordinates(om, 0.4)
    x, y = el.coordinates(om, 0.4, lc)
    assert np.allclose(x, lc * xi) and np.allclose(y, lc * eta)
    assert np.allclose(el.arc_length(om, 0.4, lc), lc * z)


def test_curvature_is_moment_over_stiffness_and_derivative_of_rotation():
    """kappa = M/EI = d(-theta)/ds (finite difference)."""
    EI, P, k = 2.0, 3.0, 0.6
    lc = el.critical_length(EI, P)
    smp = el.sample_elastica(k, -np.pi / 2, 2.0, 2001, EI=EI, P=P)
    assert np.allclose(smp.kappa, smp.M / EI, rtol=1e-12)
    dth = np.gradient(-smp.theta, smp.s)
    assert np.allclose(dth[2:-2], smp.kappa[2:-2], atol=1e-4)
    assert np.allclose(np.diff(smp.s), smp.s[-1] / 2000, rtol=1e-8)   # uniform in s


def test_incomplete_integrals_robust_where_scipy_ellipkinc_fails():
    """Regression: SciPy 1.17 ellipkinc/ellipeinc are wrong at this argument; ours match quadrature."""
    from scipy.integrate import quad

    phi, m = -1.1796149435821597, 0.13052619222005157**2
    F_ref = -quad(lambda t: 1 / np.sqrt(1 - m * np.sin(t) ** 2), phi, 0, epsabs=1e-14)[0]
    E_ref = -quad(lambda t: np.sqrt(1 - m * np.sin(t) ** 2), phi, 0, epsabs=1e-14)[0]
    assert el.ellipf(phi, m) == pytest.approx(F_ref, abs=1e-13)
    assert el.ellipe_inc(phi, m) == pytest.approx(E_ref, abs=1e-13)


@given(phi=st.floats(-12.0, 12.0), m=st.floats(0.0, 0.99))
@settings(max_examples=50, deadline=None)
def test_incomplete_integrals_are_the_integrals(phi, m):
    """F' = 1/sqrt(1 - m sin^2), E' = sqrt(1 - m sin^2), quasi-periodicity, F(0) = E(0) = 0."""
    from scipy.special import ellipe, ellipk
    d = 1e-6
    dF = (el.ellipf(phi + d, m) - el.ellipf(phi - d, m)) / (2 * d)
    dE = (el.ellipe_inc(phi + d, m) - el.ellipe_inc(phi - d, m)) / (2 * d)
    w = np.sqrt(1 - m * np.sin(phi) ** 2)
    assert dF == pytest.approx(1 / w, rel=1e-6) and dE == pytest.approx(w, rel=1e-6)
    assert el.ellipf(phi + np.pi, m) - el.ellipf(phi, m) == pytest.approx(2 * ellipk(m), rel=1e-12)
    assert el.ellipe_inc(phi + np.pi, m) - el.ellipe_inc(phi, m) == pytest.approx(2 * ellipe(m), rel=1e-12)
    assert el.ellipf(0.0, m) == 0.0 and el.ellipe_inc(0.0, m) == 0.0
