"""The stability watch on 3-D rods whose tangent is materially non-symmetric (issue: a false "limit point
at load factor 0.3335" on the Bathe-Bolourchi bend in 4 elements).

The GEM rod element's tangent keeps a skew part at equilibrium (a few % of max |K| on coarse curved
meshes, shrinking with the element's turning angle), so its symmetric part is no energy Hessian; out of
plane its inertia changes on stable paths. Independent reference: the Hessian of the model's own total
potential Π = strain energy - load work by second differences (spatial spins through the exponential
map, so the Hessian is symmetric by construction): where it is positive definite the state is a strict
minimum, stable, and the watch must go on; its lowest eigenvalue equals that of K, not of K_s. Real
critical points stay flagged (tests/verification/test_limit_points.py, test_stability.py, the coarse
arches below)."""

import numpy as np
import pytest

from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers import stability as stab
from bendact_cli.mechanics.solvers.newton import assemble_tangent, solve_newton
from tests.verification.test_ch3_formfinding import bathe_model, bending_torsion_model

#: Mattiasson (1981), elliptic-integral solution of the cantilever under a transverse tip load:
#: tip deflection v / L at P L² / EI = 10
MATTIASSON_V_10 = 0.81061


def potential_hessian(model, x, F, load_factor, h_t, h_r):
    """(nf, nf) Hessian of Π(q) = E(x + u, exp(w) F) - λ p·u over the free DoFs (second central
    differences, steps h_t [length] for translations, h_r [rad] for spins)."""
    free = ~model.held_dofs()
    rows, nodes = np.nonzero(free)
    order = np.lexsort((rows, nodes))
    rows, nodes = rows[order], nodes[order]
    hs = np.where(rows < 3, h_t, h_r)
    p = load_factor * model.nodal_loads[:3]

    def pi(v):
        d = np.zeros((6, model.n_nodes))
        d[rows, nodes] = v
        xx = x + d[:3]
        return model.strain_energy(xx, np.einsum("ijn,jkn->ikn", rot.expm_so3(d[3:]), F)) - float(np.sum(p * d[:3]))

    nf = rows.size
    H = np.zeros((nf, nf))
    for a in range(nf):
        for b in range(a, nf):
            e = []
            for sa, sb in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                v = np.zeros(nf)
                v[a] += sa * hs[a]
                v[b] += sb * hs[b]
                e.append(pi(v))
            H[a, b] = H[b, a] = (e[0] - e[1] - e[2] + e[3]) / (4.0 * hs[a] * hs[b])
    return H


def cantilever(n, k=10.0):
    """Straight cantilever of length 1, EI = 1 about both axes, tip load P = k EI / L² across, in 3-D."""
    sec = BeamSection(EA=1e6, GA2=1e6, GA3=1e6, GJ=0.8, EI2=1.0, EI3=1.0)
    x, F = straight_rod((0, 0, 0), (1.0, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, sec, 1.0 / n))
    b.hold(0, "all")
    b.add_load(n, force=(0.0, k, 0.0))
    return b.build()


@pytest.mark.parametrize("model, lam, h_t, h_r", [
    pytest.param(bathe_model(4), 0.34, 1e-3, 1e-5, id="bathe4-0.34"),
    pytest.param(bathe_model(4), 1.0, 1e-3, 1e-5, id="bathe4-1.0", marks=pytest.mark.slow),
    pytest.param(cantilever(4), 1.0, 1e-5, 1e-5, id="cantilever4"),
    pytest.param(bending_torsion_model(8), 1.0, 1e-5, 1e-6, id="bend-3.6.3-8"),
])
def test_stable_states_with_an_indefinite_symmetric_part(model, lam, h_t, h_r):
    """Converged states (watch off) where K_s is indefinite but the potential's Hessian is positive
    definite: the watch's count is 0, and K's eigenvalue nearest zero is the Hessian's lowest (measured
    within 0.06 % on the bends, 1.4 % on the 4-element cantilever at P L²/EI = 10: the element's forces are
    the gradient of its energy only up to terms of the order of its turning angle squared)."""
    levels = 8 if lam == 1.0 and model.nodal_loads.any() == 0 else (lam,)
    r = solve_newton(model, load_steps=levels, stability="off", record_energy=False)
    assert r.success, r.message
    K = assemble_tangent(model, r.x, r.frames)
    K = K.toarray() if hasattr(K, "toarray") else K
    H = potential_hessian(model, r.x, r.frames, lam if model.nodal_loads.any() else 0.0, h_t, h_r)
    wH = np.linalg.eigvalsh(H)
    assert wH[0] > 0.0                                      # a strict minimum: stable
    inertia = stab.tangent_inertia(K)
    assert inertia.negative >= 1                            # the artefact the watch used to stop at
    assert stab.critical_count(K) == 0
    ev = np.linalg.eigvals(K)
    assert ev.real.min() == pytest.approx(wH[0], rel=2.5e-2)


@pytest.mark.parametrize("n", [2, 3, 4])
@pytest.mark.parametrize("steps", [(0.5, 0.75, 1.0), pytest.param(3, marks=pytest.mark.slow),
                                   pytest.param(1, marks=pytest.mark.slow)])
def test_bathe_bend_watched_reaches_the_unwatched_tip(n, steps):
    """The bend has no critical point (energy Hessian above): the watched solve converges to the same
    tip as the unwatched one, with no note of an unstable state. Before: n = 4 stopped at a 'limit point
    at 0.3335', n = 2 at 0.584, n = 3 reported 3 negative eigenvalues at the end."""
    m = bathe_model(n)
    ref = solve_newton(m, load_steps=(0.5, 0.75, 1.0), stability="off")
    res = solve_newton(m, load_steps=steps)
    assert res.success and res.status == 0, res.message
    assert "negative eigenvalue" not in res.message
    assert np.abs(res.x[:, -1] - ref.x[:, -1]).max() < 1e-6
    assert np.all(res.history["negative_eigenvalues"][np.isfinite(res.history["negative_eigenvalues"])] == 0)


@pytest.mark.parametrize("n", [4, pytest.param(10, marks=pytest.mark.slow)])
def test_cantilever_tip_load_is_not_a_bifurcation(n):
    """A straight 3-D cantilever of equal bending stiffnesses (no lateral-torsional buckling) under a
    tip load P L²/EI = 10: converges to Mattiasson's tip deflection (0.4 % at 4 elements, 0.07 % at 10).
    Before: 'bifurcation at load factor 0.026' (4 elements), 0.176 (10)."""
    res = solve_newton(cantilever(n), load_steps=5)
    assert res.success, res.message
    assert res.x[1, -1] == pytest.approx(MATTIASSON_V_10, rel=4e-3 if n == 4 else 1e-3)


def clamped_arch_3d(n, angle_deg, P, span=2.0):
    """test_limit_points' clamped circular arch (crown load P down), left in 3-D: it buckles sideways."""
    from tests.verification.test_limit_points import ARCH
    from bendact_cli.mechanics.model import planar_arc_through

    x, F = planar_arc_through((0, 0, 0), (span, 0, 0), np.radians(angle_deg), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.array([np.arange(n), np.arange(1, n + 1)]), ARCH, x, F))
    b.hold(0, "all")
    b.hold(n, "all")
    b.add_load(n // 2, force=(0.0, -P, 0.0))
    return b.build()


@pytest.mark.parametrize("n, angle_deg", [(4, 30), pytest.param(8, 60, marks=pytest.mark.slow), (4, 60)])
def test_coarse_3d_arch_bifurcation_is_located_where_the_potential_loses_convexity(n, angle_deg):
    """A real critical point on a coarse 3-D mesh (sideways buckling of a clamped arch under a crown
    load; K_s indefinite from the start at 60° in 4 elements): the watch stops at a bifurcation just below
    the root of the lowest eigenvalue of the potential's Hessian (positive at (1 - tol) λ_c, negative at
    (1 + tol) λ_c). Measured: 1.6 % (30°, n = 4), 1.2 % (60°, n = 8) and 4.7 % (60°, n = 4: 30° per
    element) below it, the element's own bias (K's eigenvalue vs the Hessian's); tol 2.5 %, 6 % for the
    last. Before: the symmetric part's inertia stopped at 0.68, 0.91 and 1.34 times that load."""
    from tests.verification.test_limit_points import critical, crown_load_maximum

    m = clamped_arch_3d(n, angle_deg, 1.5 * crown_load_maximum(n, angle_deg, "clamped"))
    res = solve_newton(m, load_steps=8)
    kind, lam, _ = critical(res.message)
    assert res.status == 2 and kind == "bifurcation", res.message
    tol = 0.025 if (n, angle_deg) != (4, 60) else 0.06
    mins = []
    for f in (1.0 - tol, 1.0 + tol):
        r = solve_newton(m, load_steps=(f * lam,), stability="off", record_energy=False)
        assert r.success, r.message
        mins.append(np.linalg.eigvalsh(potential_hessian(m, r.x, r.frames, f * lam, 1e-6, 1e-6))[0])
    assert mins[0] > 0.0 > mins[1], mins
