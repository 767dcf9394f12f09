"""Snap-through of a pinned shallow sinusoidal arch, through the limit point by arc length (issue #15).

Reference (closed form): the low pinned arch y₀ = e sin(πx/L) (radius of gyration r, EI, EA, stress free)
under the dead load q₀ sin(πx/L) (downward) — Fung & Kaplan, "Buckling of low arches or curved beams of
small curvature", NACA TN 2840 (1952); the same problem in Simitses, "An introduction to the elastic
stability of structures" (1976), the sinusoidal low arch. In shallow-arch (Marguerre) theory the
sinusoidal load excites only the first mode: with w = a sin(πx/L) the midspan height, the thrust
N = EA (π/L)² (a² - e²)/4 is uniform and the equilibrium is, with α = a/r, ε = e/r and Q = q₀/(EI (π/L)⁴ r),

    Q(α) = (ε - α) - α (α² - ε²) / 4,

a cubic with a maximum (the snap-through, upper limit point) at α = +√((ε² - 4)/3) and a minimum (lower
limit point) at α = -√((ε² - 4)/3), Q_low = 2ε - Q_up, for ε > 2; the antisymmetric bifurcation (N = -4 EI
(π/L)²) comes first only for ε > √22 ≈ 4.69 (Fung & Kaplan's boundary between symmetric snap-through and
asymmetric buckling). The tests take ε = 3 and 4 (symmetric snap-through: Q_up = 4.0758, 8.0000).

Model: the engine's Reissner-Simo rod on the sinusoid (stress free there), pinned ends (translations held),
planar, the load as tributary nodal forces, shear stiffness 10 EA (practically unshearable), e/L = 1 %. The
continuation (:func:`bendact_cli.mechanics.continuation.arc_length`) follows the path through both limit
points onto the inverted branch. Measured (ε = 3): upper limit 4.0638 / 4.0709 / 4.0727 on 16 / 32 / 64
elements (errors -2.9e-3, -1.2e-3, -7.4e-4, O(h²) to a remainder of ~6e-4 from the shallow-arch theory at e/L =
1 % and the interpolated peak); lower limit 1.9250 (1.9242); the whole path within 8e-4 of Q(α) at 64 elements.
"""

import numpy as np
import pytest

from bendact_cli.mechanics.continuation import arc_length
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, rod_from_points

#: 64 elements: the limit loads within this of the closed form (measured ≤ 7.4e-4 upper, 6e-4 lower)
LIMIT_TOL_64 = 1.5e-3
#: the whole path Q(α) at 64 elements (measured 8.0e-4 / 8.8e-4 of Q_up)
PATH_TOL_64 = 1.5e-3
RISE_OVER_SPAN = 0.01


def closed_form_path(alpha, eps):
    """Q(α) of the module docstring: the non-dimensional load at midspan height α = a/r (ε = e/r)."""
    return (eps - alpha) - alpha * (alpha**2 - eps**2) / 4.0


def closed_form_limits(eps):
    a = np.sqrt((eps**2 - 4.0) / 3.0)
    up = closed_form_path(a, eps)
    return up, 2.0 * eps - up


def sinusoidal_arch(n, eps, L):
    """Pinned shallow sinusoidal arch on n elements; nodal loads for Q = 1. Returns (model, x, F, r, mid)."""
    e, E, A = RISE_OVER_SPAN * L, 1.0e9, 1.0e-3
    r = e / eps
    I = A * r * r
    k = np.pi / L
    s = np.linspace(0.0, L, n + 1)
    x, F = rod_from_points(np.vstack([s, e * np.sin(k * s), 0 * s]))
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]),
                                    BeamSection(E * A, 10 * E * A, 10 * E * A, E * I, E * I, E * I), x, F))
    b.hold(idx[0], ["ux", "uy"])
    b.hold(idx[-1], ["ux", "uy"])
    q0 = E * I * k**4 * r                                  # Q = 1
    trib = np.zeros(n + 1)
    trib[:-1] += 0.5 * np.diff(s)
    trib[1:] += 0.5 * np.diff(s)
    fy = -q0 * np.sin(k * s) * trib
    for i in range(n + 1):
        b.add_load(idx[i], force=(0.0, fy[i], 0.0))
    return b.build().planar(), x, F, r, int(idx[n // 2])


@pytest.mark.parametrize("eps, L", [(3.0, 1.0), (4.0, 3.0)])
def test_pinned_shallow_arch_snap_through_matches_closed_form(eps, L):
    q_up, q_low = closed_form_limits(eps)
    a_lim = np.sqrt((eps**2 - 4.0) / 3.0)
    errors = []
    for n in (16, 32, 64):
        m, x, F, r, mid = sinusoidal_arch(n, eps, L)
        e = RISE_OVER_SPAN * L
        res = arc_length(m, x, F, m.nodal_loads, arc=0.05 * e, max_arc=0.1 * e, max_steps=400,
                         stop_after_limits=2, tol=1e-8)
        assert res.success and len(res.limit_points) == 2, res.message
        (l_up, _), (l_low, _) = res.limit_points
        errors.append(l_up / q_up - 1.0)
        alpha = (e + res.displacement(mid, 1)) / r
        neg = np.array([p.negative for p in res.points])
        # stable (positive definite) up to the snap, one negative eigenvalue between the two limits
        assert np.all(neg[alpha > a_lim + 0.05] == 0) and np.all(neg[np.abs(alpha) < a_lim - 0.05] == 1)
        # past the lower limit: on the inverted branch
        assert alpha[-1] < -a_lim
    errors = np.array(errors)
    assert abs(errors[-1]) < LIMIT_TOL_64, errors
    assert np.all(np.diff(np.abs(errors)) < 0) and abs(errors[0]) > 2.0 * abs(errors[-1]), errors
    assert abs(l_low - q_low) < LIMIT_TOL_64 * q_up
    assert np.max(np.abs(res.lam - closed_form_path(alpha, eps))) < PATH_TOL_64 * q_up
