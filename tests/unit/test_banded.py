"""The band LU of the Newton tangent (issue 14 goal 2, mechanics/solvers/banded.py).

Checked against independent solvers: numpy's dense solve and determinant on random band systems of
many sizes / bandwidths / numberings (a band, a shuffled band, a ring, dense and CSC input), the dense
LAPACK LU and SuperLU on real tangents (rods planar and spatial, tied arches with their cable polygon,
rigid deviator links, two braced arches in 3D, a 10 000-element cantilever), the block system of the
bordered solve; the zero-pivot and mechanism paths; the operation-count choice; Newton's iteration
counts on the rod families against the dense / SuperLU solve it replaces.
"""

import dataclasses
import os
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers import banded, bordered, newton
from bendact_cli.mechanics.solvers.bordered import _solve_bordered
from bendact_cli.mechanics.solvers.newton import (_Pattern, _Singular, _solve, assemble_tangent, lu_dense,
                                                  lu_solve_dense, solve_newton)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model  # noqa: E402

SEC = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=2e4, EI2=1e4, EI3=1.5e4)
EPS = np.finfo(float).eps


def cantilever(n, planar=False):
    x, F = straight_rod((0, 0, 0), (10.0, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, SEC, 10.0 / n))
    b.hold(0, "all")
    b.add_load(n, force=(0.0, 3.0, 0.3))
    m = b.build()
    return m.planar() if planar else m


def perturbed_tangent(m, seed=0):
    """(pattern, K) at a state off equilibrium with large rotations."""
    rng = np.random.default_rng(seed)
    Lc = m.characteristic_length()
    x = m.target_positions(m.positions + 0.1 * Lc * rng.standard_normal(m.positions.shape))
    F = m.target_frames(np.einsum("ijn,jkn->ikn", rot.expm_so3(0.5 * rng.standard_normal((3, m.n_nodes))), m.frames))
    pat = _Pattern(m, m.free_dofs())
    return pat, assemble_tangent(m, x, F, pat)


def random_structure(nf, b, kind, rng):
    """(rows, cols) of a symmetric structure: a band of half-width b, the same shuffled, or a ring (a
    band plus the couplings of the first and last b DoFs: a chain closed by a tie)."""
    i, j = np.nonzero(np.abs(np.subtract.outer(np.arange(nf), np.arange(nf))) <= b)
    if kind == "ring" and nf > 2 * b + 2:
        a = np.arange(b + 1)
        e = nf - 1 - np.arange(b + 1)
        ii, jj = np.meshgrid(a, e, indexing="ij")
        i = np.concatenate([i, ii.ravel(), jj.ravel()])
        j = np.concatenate([j, jj.ravel(), ii.ravel()])
    if kind == "shuffled":
        p = rng.permutation(nf)
        i, j = p[i], p[j]
    return i, j


def random_matrix(nf, i, j, rng):
    """A well-conditioned (diagonally dominant, non-symmetric) matrix on the structure (i, j)."""
    A = np.zeros((nf, nf))
    A[i, j] = rng.standard_normal(i.size)
    A[np.arange(nf), np.arange(nf)] += np.abs(A).sum(axis=1) + 1.0
    return A * rng.choice([-1.0, 1.0], nf)[:, None]   # row signs: det of either sign


# ----------------------------------------------------------------------------- random band systems
@pytest.mark.parametrize("kind", ["band", "shuffled", "ring"])
def test_band_lu_equals_the_dense_solve_on_random_systems(kind):
    rng = np.random.default_rng({"band": 1, "shuffled": 2, "ring": 3}[kind])
    for nf in (1, 2, 7, 40, 151, 400):
        for b in (0, 1, 3, 11, 30):
            if b >= nf:
                continue
            i, j = random_structure(nf, b, kind, rng)
            A = random_matrix(nf, i, j, rng)
            plan = banded.BandPlan(nf, i, j)
            # the numbering recovers a narrow band: the band itself, a shuffled band and a ring by RCM
            # (a ring's RCM band folds the chain and its tie: ~2-4 times the chain's)
            assert max(plan.kl, plan.ku) <= (b if kind == "band" else 4 * b + 2)
            if kind == "ring" and nf > 4 * b + 4:
                assert plan.ordering in ("rcm", "bfs")
            R = rng.standard_normal((nf, 3))
            ref = np.linalg.solve(A, R)
            for K in (A, sp.csc_matrix(A)):
                sign = []
                lu = banded.band_factor(K, plan, det_sign=sign)
                x = lu.solve(R)
                assert np.abs(x - ref).max() <= 1e-10 * np.abs(ref).max()
                x1 = lu.solve(R[:, 0])
                assert x1.shape == (nf,) and np.abs(x1 - ref[:, 0]).max() <= 1e-10 * np.abs(ref).max()
                assert sign[0] == np.linalg.slogdet(A)[0]


def test_band_gather_of_a_csc_matrix_in_another_layout():
    """A CSC matrix whose layout is not the plan's (explicit zeros dropped, unsorted duplicates) is
    gathered entry by entry; an entry outside the band is refused."""
    rng = np.random.default_rng(4)
    nf, b = 30, 3
    i, j = random_structure(nf, b, "band", rng)
    A = random_matrix(nf, i, j, rng)
    plan = banded.BandPlan(nf, i, j)
    coo = sp.coo_matrix(A)
    half = 0.5 * coo.data
    K = sp.coo_matrix((np.concatenate([half, half]), (np.concatenate([coo.row, coo.row]),
                                                        np.concatenate([coo.col, coo.col]))), shape=A.shape).tocsc()
    K.data[:3] = 0.0
    K.eliminate_zeros()
    A2 = K.toarray()
    r = rng.standard_normal(nf)
    assert np.allclose(banded.band_factor(K, plan).solve(r), np.linalg.solve(A2, r), rtol=1e-12, atol=1e-14)
    far = sp.csc_matrix(([1.0], ([0], [nf - 1])), shape=(nf, nf)) + sp.csc_matrix(A)
    with pytest.raises(ValueError, match="outside"):
        banded.band_factor(far, plan)


@pytest.mark.parametrize("no_numba", ["0", "1"])
def test_band_lu_reports_zero_pivots_and_non_finite_entries(monkeypatch, no_numba):
    monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)   # (band_factor compiled and NumPy)
    rng = np.random.default_rng(5)
    nf, b = 40, 4
    i, j = random_structure(nf, b, "band", rng)
    plan = banded.BandPlan(nf, i, j)
    A = random_matrix(nf, i, j, rng)
    Z = A.copy()
    Z[17] = 0.0                                      # a DoF without stiffness
    with pytest.raises(_Singular, match="zero pivot"):
        _solve_band(Z, plan)
    N = A.copy()
    N[3, 3] = np.nan
    with pytest.raises(_Singular, match="non-finite"):
        _solve_band(N, plan)
    N[3, 3] = A[3, 3]
    N[3, 5] = -np.inf                                # (an off-diagonal entry, above the diagonal)
    with pytest.raises(_Singular, match="non-finite"):
        _solve_band(N, plan)
    with pytest.raises(_Singular, match="non-finite"):
        _solve_band(sp.csc_matrix(N), plan)
    H = np.abs(A) * 1e306                            # finite entries whose sum overflows: no alarm
    with np.errstate(over="ignore"):
        assert np.isfinite(H).all() and not np.isfinite(H.sum())
        assert np.isfinite(_solve_band(H, plan)).all()
    # the dense test gives the same verdicts
    for M in (Z, N):
        with pytest.raises(_Singular):
            _solve(M, np.ones(nf), True)


def _solve_band(K, plan):
    return banded.band_factor(K, plan, _Singular).solve(np.ones(plan.nf))


def test_rank_deficient_band_matrix_is_singular_for_band_and_dense_lu():
    """A band matrix of rank nf - 1 (a rod's rigid-body mode: the stiffness of a free-free chain of
    springs) is reported singular by both LUs."""
    nf = 60
    k = 1.0 + np.random.default_rng(6).random(nf - 1)
    A = np.zeros((nf, nf))
    for e, ke in enumerate(k):                     # (a test fixture: the spring chain's assembly)
        A[e:e + 2, e:e + 2] += ke * np.array([[1.0, -1.0], [-1.0, 1.0]])
    i, j = np.nonzero(A)
    plan = banded.BandPlan(nf, i, j)
    assert (plan.kl, plan.ku) == (1, 1)
    with pytest.raises(_Singular):
        _solve_band(A, plan)
    with pytest.raises(_Singular):
        _solve(A, np.ones(nf), True)


# ----------------------------------------------------------------------------- real tangents
def _tied_arch_tangents(params):
    """The tangents (pattern, K) the staged tied-arch engine factorises (the last of each pattern)."""
    from bendact_cli.design.tied_arch import analyse_tied_arch

    seen = {}
    orig = bordered.assemble_tangent

    def spy(model, x, F, pat=None):
        K = orig(model, x, F, pat)
        seen[id(pat.free_idx)] = (pat, K.copy())
        return K

    bordered.assemble_tangent = spy
    try:
        analyse_tied_arch(params, ())
    finally:
        bordered.assemble_tangent = orig
    return list(seen.values())


def _arch_params():
    import test_staged_vs_tied_arch as arches

    t24 = arches.table24_params()
    return [t24, dataclasses.replace(t24, elements_per_segment=40),
            arches.arch(8.0, 7, 0.6, EI=120e3, deviator_joint="rigid", elements_per_segment=3)]


def _check_against(pat, K, Kref_solve, rng):
    R = rng.standard_normal((pat.nf, 2))
    x = banded.band_factor(K, pat.band_plan, _Singular).solve(R)
    ref = Kref_solve(R)
    Kd = K.toarray() if sp.issparse(K) else K
    # backward error of round-off size, forward difference within the conditioning's round-off
    back = np.abs(Kd @ x - R).max() / (np.abs(Kd).max() * np.abs(x).max())
    assert back < 1e-14
    cond = np.linalg.cond(Kd)
    assert np.abs(x - ref).max() <= max(1e-10, 10 * cond * EPS) * np.abs(ref).max()


@pytest.mark.parametrize("case", ["rods", "arches"])
def test_band_lu_equals_the_dense_lu_on_real_tangents(case):
    rng = np.random.default_rng(7)
    if case == "rods":
        pairs = [perturbed_tangent(m, s) for s, m in enumerate(
            [clamped_arc_model(n, L_ELASTICA) for n in (4, 10, 40, 80)] + [bathe_model(8)]
            + [cantilever(n) for n in (3, 10, 30, 120)] + [cantilever(200, planar=True)])]
    else:
        pairs = [pk for p in _arch_params() for pk in _tied_arch_tangents(p)]
    for pat, K in pairs:
        Kd = K.toarray() if sp.issparse(K) else K
        _check_against(pat, K, lambda R: np.linalg.solve(Kd, R), rng)
    if case == "arches":
        # the tie between the supports closes a ring: RCM or a BFS numbering narrows the node-major band
        assert any(pat.band_plan.ordering in ("rcm", "bfs") for pat, _ in pairs)


def test_band_lu_on_two_braced_arches_in_3d():
    """The footbridge layout in miniature (two arches, struts, X diagonals; 3D): its tangents, numbered
    by RCM, against the dense solve."""
    import test_staged_3d as s3

    seen = {}
    orig = bordered.assemble_tangent

    def spy(model, x, F, pat=None):
        K = orig(model, x, F, pat)
        seen[id(pat.free_idx)] = (pat, K.copy())
        return K

    bordered.assemble_tangent = spy
    try:
        s3.run()
    finally:
        bordered.assemble_tangent = orig
    rng = np.random.default_rng(8)
    assert len(seen) >= 2
    for pat, K in seen.values():
        Kd = K.toarray() if sp.issparse(K) else K
        _check_against(pat, K, lambda R: np.linalg.solve(Kd, R), rng)


@pytest.mark.parametrize("n", [1000, 10000])
def test_band_lu_equals_superlu_on_long_3d_cantilevers(n):
    pat, K = perturbed_tangent(cantilever(n), 3)
    assert sp.issparse(K) and pat.solver == "banded" and pat.band_plan.kl == 11
    rng = np.random.default_rng(9)
    R = rng.standard_normal((pat.nf, 2))
    x = banded.band_factor(K, pat.band_plan, _Singular).solve(R)
    ref = spla.splu(K.tocsc()).solve(R)
    back = np.abs(K @ x - R).max() / (abs(K).max() * np.abs(x).max())
    assert back < 1e-14
    # (no dense condition number at this size: the two LUs' solutions agree to round-off amplified
    # by the slenderness, cond ~ (n L / r)^2 ~ 1e11 here)
    assert np.abs(x - ref).max() <= 1e-6 * np.abs(ref).max()


# ----------------------------------------------------------------------------- the solvers' entry points
def test_solve_lu_dense_and_det_sign_through_the_pattern(monkeypatch):
    """_solve / lu_dense / lu_solve_dense with a pattern whose solver is the band LU: the dense LU's
    solution and sign det K (the watch's and the factor reuse's paths)."""
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "banded")
    rng = np.random.default_rng(10)
    for m in (cantilever(12), clamped_arc_model(40, L_ELASTICA), cantilever(60)):
        pat, K = perturbed_tangent(m, 1)
        assert pat.solver == "banded"
        Kd = K.toarray() if sp.issparse(K) else K
        r = rng.standard_normal((pat.nf, 2))
        sign = []
        x = _solve(K, r, pat, det_sign=sign)
        assert np.allclose(x, np.linalg.solve(Kd, r), rtol=1e-8, atol=1e-10 * np.abs(x).max())
        assert sign[0] == np.linalg.slogdet(Kd)[0]
        if not sp.issparse(K):
            lu = lu_dense(K, pat)
            assert isinstance(lu[0], banded.BandLU)
            assert np.array_equal(lu_solve_dense(*lu, r), x)
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "lu")
    pat, K = perturbed_tangent(cantilever(12), 1)
    assert pat.solver == "dense" and not isinstance(lu_dense(K, pat)[0], banded.BandLU)


@pytest.mark.parametrize("n", [12, 40])
@pytest.mark.parametrize("no_numba", ["0", "1"])
def test_bordered_band_solve_equals_the_block_system(monkeypatch, no_numba, n):
    """Block elimination on the band LU = np.linalg.solve of [[K, S], [G, 0]] (badly scaled border),
    dense K (n = 12) and CSC K (n = 40)."""
    monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)   # (the compiled block elimination and the NumPy one)
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "banded")
    rng = np.random.default_rng(11)
    pat, K = perturbed_tangent(cantilever(n), 2)
    Kd = K.toarray() if sp.issparse(K) else K
    nf = pat.nf
    for m in (1, 2, 5):
        S = rng.standard_normal((nf, m))
        G = 1e-2 * rng.standard_normal((m, nf))
        r, c = rng.standard_normal(nf), 1e-3 * rng.standard_normal(m)
        J = np.block([[Kd, S], [G, np.zeros((m, m))]])
        ref = np.linalg.solve(J, np.concatenate([r, -c]))
        sol = _solve_bordered(K, S, G, r, c, pat, {})
        cond = np.linalg.cond(J)
        assert np.abs(sol - ref).max() <= max(1e-10, 10 * cond * EPS) * np.abs(ref).max()
        # the same as the dense / SuperLU bordered solve it replaces
        old = _solve_bordered(K, S, G, r, c, not sp.issparse(K), {})
        assert np.abs(sol - old).max() <= max(1e-10, 10 * cond * EPS) * np.abs(ref).max()
    assert np.allclose(_solve_bordered(K, None, None, r, np.zeros(0), pat), np.linalg.solve(Kd, r), rtol=1e-8,
                       atol=1e-10 * np.abs(np.linalg.solve(Kd, r)).max())


def _free_free_chain(nf):
    """(axial DoFs, stiffness (nf, nf)): springs of 1e3 N/m coupling every 6th DoF (a rod's axial DoFs)
    in a free-free chain, every other DoF on its own spring: singular along the uniform axial motion."""
    axial = np.arange(0, nf, 6)
    A = np.eye(nf) * 1e3
    A[axial, axial] = 0.0
    for a, b in zip(axial[:-1], axial[1:]):
        A[np.ix_([a, b], [a, b])] += 1e3 * np.array([[1.0, -1.0], [-1.0, 1.0]])
    return axial, A


@pytest.mark.parametrize("no_numba", ["0", "1"])
def test_bordered_band_solve_with_a_singular_k_and_a_regular_border(monkeypatch, no_numba):
    """K with a zero-stiffness mode v (a free-free spring chain) bordered by an unknown that loads v
    and a target that measures it: the bordered matrix is regular, K is not — the block elimination
    hands over to the whole bordered LU (dense and SuperLU); a border that misses the mode stays
    singular."""
    monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)   # (the compiled block elimination and the NumPy one)
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "banded")
    m = cantilever(40)
    pat = _Pattern(m, m.free_dofs())
    nf = pat.nf
    # the chain's stiffness on the rod's own pattern (the axial DoFs coupled along the rod, every
    # other DoF on its own): singular along the uniform axial translation
    axial, A = _free_free_chain(nf)
    v = np.zeros(nf)
    v[axial] = 1.0
    for K in (A, sp.csc_matrix(A)):
        S = v[:, None].copy()
        G = v[None, :] / nf
        r = np.random.default_rng(12).standard_normal(nf)
        c = np.array([0.01])
        J = np.block([[A, S], [G, np.zeros((1, 1))]])
        ref = np.linalg.solve(J, np.concatenate([r, -c]))
        sol = _solve_bordered(K, S, G, r, c, pat, {})
        assert np.allclose(sol, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
        w = np.zeros(nf)
        w[1] = 1.0
        with pytest.raises(_Singular):
            _solve_bordered(K, w[:, None], w[None, :], r, c, pat, {})


@pytest.mark.parametrize("no_numba", ["0", "1"])
def test_bordered_band_solve_with_a_soft_mode_reached_by_the_border(monkeypatch, no_numba):
    """A regular K with one soft DoF (1e-7 of the stiffest) that the unknown loads and the target
    measures: the Schur complement (~ kmax² / k_soft after the border's equilibration) dwarfs K's
    pivots, yet the bordered system is regular (the prototype's activation stage with slack jacks) —
    solved, not reported singular; the solution = np.linalg.solve of the block system."""
    monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)   # (the compiled block elimination and the NumPy one)
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "banded")
    m = cantilever(40)
    pat = _Pattern(m, m.free_dofs())
    nf = pat.nf
    A = np.diag(np.linspace(1.0, 2.0, nf)) * 1e8
    soft = 6 * 20 + 1
    A[soft, soft] = 10.0
    e = np.zeros(nf)
    e[soft] = 1.0
    S, G = (e + 1e-3)[:, None], e[None, :]
    r = np.random.default_rng(15).standard_normal(nf)
    c = np.array([1e-3])
    ref = np.linalg.solve(np.block([[A, S], [G, np.zeros((1, 1))]]), np.concatenate([r, -c]))
    for K in (A, sp.csc_matrix(A)):
        sol = _solve_bordered(K, S, G, r, c, pat, {})
        assert np.allclose(sol, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("no_numba", ["0", "1"])
def test_bordered_band_solve_keeps_the_targets_on_an_ill_conditioned_k(monkeypatch, no_numba):
    """A spring chain grounded by a weak spring (cond K ~ 1e11: the activation's jack against its
    geometric mode) bordered by an unknown that loads the soft mode and a target that measures it:
    K⁻¹ S is huge and cancels in dq = y - Z dmu. The targets' rows hold to round-off of the bordered
    system (G dq + c ~ 1e-16 of c), as with the whole bordered LU — iterative refinement of the block
    elimination (without it: ~1e-8 here)."""
    monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)   # (the compiled block elimination and the NumPy one)
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "banded")
    m = cantilever(40)
    pat = _Pattern(m, m.free_dofs())
    nf = pat.nf
    axial, A = _free_free_chain(nf)
    A[axial[0], axial[0]] += 1e-5                      # the weak grounding spring
    rng = np.random.default_rng(17)
    S = np.zeros((nf, 1))
    S[axial, 0] = 1.0 + 0.1 * rng.random(axial.size)
    G = np.zeros((1, nf))
    G[0, axial] = 1.0 / axial.size
    r = rng.standard_normal(nf)
    c = np.array([1e-3])
    ref = np.linalg.solve(np.block([[A, S], [G, np.zeros((1, 1))]]), np.concatenate([r, -c]))
    for K in (A, sp.csc_matrix(A)):
        sol = _solve_bordered(K, S, G, r, c, pat, {})
        assert abs(float((G @ sol[:nf])[0]) + c[0]) <= 1e-12 * abs(c[0])
        assert np.allclose(sol, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max())


# ----------------------------------------------------------------------------- the choice
def test_choice_by_operation_count():
    """Short rods stay dense; the 40-element elastica, long rods and the 10 000-element cantilever go
    to the band LU; a structure with no narrow numbering (every DoF tied to one hub) keeps SuperLU;
    LINEAR_SOLVER = "lu" restores the former choice."""
    def solver(m):
        return _Pattern(m, m.free_dofs()).solver
    assert solver(clamped_arc_model(4, L_ELASTICA)) == "dense"
    assert solver(clamped_arc_model(40, L_ELASTICA)) == "banded"
    assert solver(cantilever(5)) == "dense"
    assert solver(cantilever(100)) == "banded"          # CSC K
    assert solver(cantilever(10000)) == "banded"
    nf = 600
    hub = np.concatenate([np.zeros(nf, int), np.arange(nf), np.arange(nf)])
    other = np.concatenate([np.arange(nf), np.zeros(nf, int), np.arange(nf)])
    star = banded.BandPlan(nf, hub, other)
    assert star.kl > 100 and banded.choose(star, dense_assembly=False) == "sparse"
    chain = banded.BandPlan(nf, *random_structure(nf, 11, "shuffled", np.random.default_rng(13)))
    assert banded.choose(chain, dense_assembly=False) == "banded"
    assert banded.choose(chain, dense_assembly=True) == "banded"
    tiny = banded.BandPlan(12, *random_structure(12, 5, "band", np.random.default_rng(14)))
    assert banded.choose(tiny, dense_assembly=True) == "dense"
    # the estimates grow with the work
    e = banded.estimated_cost
    assert e("banded", 1000, 0, 5, 5) < e("banded", 1000, 0, 11, 11) < e("banded", 2000, 0, 11, 11)
    assert e("dense", 100, 0) < e("dense", 150, 0) and e("sparse", 10, 100) < e("sparse", 10, 200)
    old = newton.LINEAR_SOLVER
    try:
        newton.LINEAR_SOLVER = "lu"
        assert solver(clamped_arc_model(40, L_ELASTICA)) == "dense" and solver(cantilever(100)) == "sparse"
    finally:
        newton.LINEAR_SOLVER = old


# ----------------------------------------------------------------------------- Newton on the families
def _both(monkeypatch, run):
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "lu")
    a = run()
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "auto")
    b = run()
    return a, b


@pytest.mark.parametrize("n", [4, 10, 20, 40, 80])
def test_newton_iterations_on_the_elastica_family_match_the_former_solve(monkeypatch, n):
    m = clamped_arc_model(n, L_ELASTICA)
    a, b = _both(monkeypatch, lambda: solve_newton(m, record_energy=False))
    assert a.success and b.success
    assert abs(a.iterations - b.iterations) <= 1
    assert np.abs(a.x - b.x).max() < 1e-9 * m.characteristic_length() * n


@pytest.mark.parametrize("make, kw", [(lambda: bathe_model(8), {"load_steps": (0.5, 0.75, 1.0)}),
                                      (lambda: cantilever(300), {}),
                                      (lambda: cantilever(200, planar=True), {"load_steps": 2})])
def test_newton_iterations_on_rods_match_the_former_solve(monkeypatch, make, kw):
    m = make()
    a, b = _both(monkeypatch, lambda: solve_newton(m, record_energy=False, **kw))
    assert a.success and b.success
    assert abs(a.iterations - b.iterations) <= 1
    assert np.abs(a.x - b.x).max() < 1e-8 * 10.0


def test_mechanism_of_a_long_rod_is_reported_through_the_band_lu():
    """A 60-element pinned rod (360 free DoFs: the band LU) free to spin about its pin: the
    singular start is reported as a mechanism (status 2), as the dense / SuperLU solve does."""
    x, F = straight_rod((0, 0, 0), (6, 0, 0), 60)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, 60, SEC, 0.1))
    b.hold(0, "translations")
    b.add_load(60, force=(0.0, 1.0, 0.0))
    m = b.build()
    assert _Pattern(m, m.free_dofs()).solver == "banded"
    res = solve_newton(m)
    assert res.status == 2 and not res.success and "mechanism" in res.message


def test_watched_start_keeps_the_band_lu(monkeypatch):
    """A load-controlled (watched) solve of a 20-element spatial cantilever (120 free DoFs, dense K,
    band LU): the watch's start factorisation is the band LU, reused for the first iterate, and the
    solve equals the dense-LU one (iterations, state to round-off)."""
    m = cantilever(20)
    assert _Pattern(m, m.free_dofs()).solver == "banded"
    calls = []
    orig = banded.BandLU.solve

    def counted(self, r):
        calls.append(r.shape)
        return orig(self, r)

    monkeypatch.setattr(banded.BandLU, "solve", counted)
    # (the plain Newton steps' compiled loop runs the band LU itself: its band solves counted too)
    pk = bordered._pk
    loop, ia_arg = pk.loop, pk.LOOP_ARGS.index("ia") - 1

    def counted_loop(ns, *args):
        out = loop(ns, *args)
        if args[ia_arg][pk.LOOP_INTS.index("band")]:
            calls.extend([None] * int(out[0][pk.OUT_INTS.index("n_incr")]))   # (the solved iterations)
        return out

    monkeypatch.setattr(bordered._pk, "loop", counted_loop)
    monkeypatch.setattr(bordered, "_WATCH_START", [None])
    b = solve_newton(m, record_energy=False, load_steps=2)
    kept = bordered._WATCH_START[0]
    assert kept is not None and isinstance(kept[4][0], banded.BandLU)
    assert len(calls) >= b.iterations
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "lu")
    monkeypatch.setattr(bordered, "_WATCH_START", [None])
    a = solve_newton(m, record_energy=False, load_steps=2)
    assert a.success and b.success and abs(a.iterations - b.iterations) <= 1
    assert np.abs(a.x - b.x).max() < 1e-10
    assert not isinstance(bordered._WATCH_START[0][4][0], banded.BandLU)


def test_numbering_of_rods_rings_and_disconnected_structures():
    """A rod keeps its node-major numbering (half-bandwidth 11 spatial, 5 planar); the Table 24 tied
    arch (rod + cable polygon: a ring) is numbered by a breadth-first search from inside the ring,
    narrower than reverse Cuthill-McKee from its peripheral start; two separate chains (one
    disconnected structure) are numbered by RCM, which covers every component."""
    p_rod = _Pattern(cantilever(30), cantilever(30).free_dofs()).band_plan
    assert (p_rod.ordering, p_rod.kl, p_rod.ku) == ("natural", 11, 11)
    planar = cantilever(30, planar=True)
    p_pl = _Pattern(planar, planar.free_dofs()).band_plan
    assert (p_pl.ordering, p_pl.kl) == ("natural", 5)
    import test_staged_vs_tied_arch as arches
    pairs = _tied_arch_tangents(arches.table24_params())
    pat = max((pk[0] for pk in pairs), key=lambda p: p.nf)
    plan = pat.band_plan
    _, ind, ptr, _ = pat._csc_layout
    cols = np.repeat(np.arange(pat.nf), np.diff(ptr))
    from scipy.sparse.csgraph import reverse_cuthill_mckee
    g = sp.csr_matrix((np.ones(ind.size), ind, ptr), shape=(pat.nf, pat.nf))
    p = np.asarray(reverse_cuthill_mckee(g, symmetric_mode=True))
    inv = np.empty_like(p)
    inv[p] = np.arange(p.size)
    rcm_band = int(np.abs(inv[ind] - inv[cols]).max())
    assert plan.kl < rcm_band < int(np.abs(ind - cols).max())
    # two chains of 30 DoFs, half-bandwidth 3, interleaved in the natural numbering
    i, j = random_structure(30, 3, "band", np.random.default_rng(16))
    two = banded.BandPlan(60, np.concatenate([2 * i, 2 * i + 1]), np.concatenate([2 * j, 2 * j + 1]))
    assert two.ordering == "rcm" and two.kl <= 7 and np.array_equal(np.sort(two.perm), np.arange(60))


def test_dense_bordered_systems_of_a_band_pattern_take_the_block_elimination(monkeypatch):
    """A dense K of 66-150 free DoFs whose pattern chose the band LU, bordered by unknowns (the Table 24
    and ch. 6 activations: ~100 DoFs, m = 1-2): the compiled block elimination is estimated cheaper than
    the dense LU of the whole bordered matrix (~35 against ~90 µs at 102 DoFs) and is taken — the
    compiled one, or the NumPy one without numba; both give the dense bordered LU's solution to
    round-off. A band as wide as the matrix keeps the dense LU of the bordered matrix."""
    from types import SimpleNamespace

    from bendact_cli.mechanics.solvers import _bordered_kernel as bk

    used = []
    orig = bordered._block_elimination
    monkeypatch.setattr(bordered, "_block_elimination", lambda *a: used.append("numpy") or orig(*a))
    monkeypatch.setenv("BENDACT_NO_NUMBA", "0")
    real = bk.kernels()   # (None: numba missing)
    if real is not None:
        monkeypatch.setattr(bk, "kernels", lambda: None if os.environ.get("BENDACT_NO_NUMBA") == "1" else
                            SimpleNamespace(block_solve=lambda *a: used.append("compiled") or real.block_solve(*a)))
    rng = np.random.default_rng(18)
    for n in (11, 17, 25):
        pat, K = perturbed_tangent(cantilever(n), 5)
        assert pat.dense and pat.solver == "banded"
        assert banded.block_elimination_pays(pat.band_plan, 2)
        S, G = rng.standard_normal((pat.nf, 2)), rng.standard_normal((2, pat.nf))
        r, c = rng.standard_normal(pat.nf), rng.standard_normal(2)
        old = _solve_bordered(K, S, G, r, c, True, {})
        for no_numba in ("0", "1"):
            monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)
            used.clear()
            sol = _solve_bordered(K, S, G, r, c, pat, {})
            assert used == (["compiled"] if real is not None and no_numba == "0" else ["numpy"])
            assert np.allclose(sol, old, rtol=1e-8, atol=1e-10 * np.abs(old).max())
    wide = banded.BandPlan(60, *random_structure(60, 59, "band", np.random.default_rng(19)))
    assert not banded.block_elimination_pays(wide, 2)
