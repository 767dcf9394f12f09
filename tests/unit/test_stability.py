"""Unit tests of the stability monitor (bendact_cli/mechanics/solvers/stability.py): inertia from the
LDLᵀ pivots against eigenvalues, classification of critical points, the branch-jump ratio and the
bracketing / bisection of a critical load factor."""

import numpy as np
import pytest
import scipy.sparse as sp

from bendact_cli.mechanics.solvers import stability as stab


def _random_symmetric(rng, n, shift):
    A = rng.normal(size=(n, n))
    return A + A.T + shift * np.eye(n)


@pytest.mark.parametrize("seed", range(6))
def test_inertia_counts_negative_eigenvalues_dense_and_sparse(seed):
    """Sylvester: the pivot signs of LDLᵀ (dense Bunch-Kaufman with 2x2 blocks, SuperLU symmetric mode)
    equal the eigenvalue signs, over random indefinite matrices of several sizes and shifts."""
    rng = np.random.default_rng(seed)
    for n in (1, 2, 5, 17, 60):
        for shift in (-4.0, 0.0, 3.0, 12.0):
            A = _random_symmetric(rng, n, shift)
            ref = int(np.sum(np.linalg.eigvalsh(A) < 0))
            dense = stab.tangent_inertia(A)
            sparse = stab.tangent_inertia(sp.csc_matrix(A))
            assert dense.negative == ref and sparse.negative == ref
            assert dense.n == n and sparse.n == n


def test_inertia_of_a_banded_sparse_tangent_matches_eigenvalues():
    """A 1-D chain (tridiagonal, the pattern of a rod) with a shift that makes it indefinite: the
    sparse path (SuperLU with a symmetric ordering) counts exactly the eigenvalues below zero."""
    n = 400
    main = 2.0 * np.ones(n)
    K = sp.diags([-np.ones(n - 1), main, -np.ones(n - 1)], [-1, 0, 1]).tocsc()
    ev = np.linalg.eigvalsh(K.toarray())
    for shift in (0.001, 0.05, 0.7, 2.5):
        A = (K - shift * sp.identity(n)).tocsc()
        assert stab.tangent_inertia(A).negative == int(np.sum(ev < shift))


def test_inertia_uses_the_symmetric_part():
    """A skew part (non-symmetric spatial-spin tangent away from equilibrium) does not change the count."""
    rng = np.random.default_rng(3)
    A = _random_symmetric(rng, 20, 1.0)
    S = rng.normal(size=(20, 20))
    ref = int(np.sum(np.linalg.eigvalsh(A) < 0))
    assert stab.tangent_inertia(A + (S - S.T)).negative == ref


def test_singular_tangent_reports_a_zero_pivot():
    A = np.diag([3.0, 1.0, 0.0, 2.0])
    inertia = stab.tangent_inertia(A)
    assert inertia.zero == 1 and inertia.negative == 0 and not inertia.stable


def test_classification_limit_point_versus_bifurcation():
    """Two-DoF model: K = diag(mu_c, 1) near critical. Load along the critical mode -> limit point;
    load orthogonal to it -> bifurcation; under DoF scalings that keep the critical mode the softest."""
    for mu in (1e-2, 1e-4):
        K = np.diag([mu, 1.0])
        for scale in (None, np.array([1.0, 0.3]), np.array([3.0, 1.0])):
            kind, share, m = stab.classify_critical_point(K, np.array([1.0, 0.3]), scale)
            assert kind == "limit point" and share > 0.9
            # a bifurcation: the mode (e1) does not couple with the load (e2), up to an imperfection ~ mu
            kind, share, m = stab.classify_critical_point(K, np.array([mu, 1.0]), scale)
            assert kind == "bifurcation" and share < 0.1


def test_jump_ratio_on_a_quadratic_fold():
    """lambda(v) = 1 - (1 - v)^2 (limit point at v = 1, lambda = 1): steps from v_a on the branch have
    ratio <= 2 (= 2 exactly when the step ends at the fold); a 'step' to the far side of the fold
    (v = 2.5 at lambda < 1, i.e. the descending branch continued) is a jump."""
    def v_of(lam):
        return 1.0 - np.sqrt(1.0 - lam)

    def compliance(lam):     # dv/dlambda on the stable branch
        return 0.5 / np.sqrt(1.0 - lam)

    for la in (0.0, 0.5, 0.9):
        c0 = compliance(0.0)
        for lb in np.linspace(la, 1.0, 7)[1:]:
            dl = lb - la
            lin_b = compliance(lb) * dl if lb < 1.0 else 1e30 * dl
            r = stab.jump_ratio(np.array([dl]), np.array([v_of(lb) - v_of(la)]), np.array([compliance(la) * dl]),
                                np.array([lin_b]), np.array([c0 * dl]))
            assert 0.0 < r <= 2.0 + 1e-12
    # far branch: the state at v = 2.5 (stiffness |d lambda / dv| = 3 there) reached from v_a = 0.5
    la, vb = 0.75, 2.5
    dl = 0.2
    r = stab.jump_ratio(np.array([dl]), np.array([vb - v_of(la)]), np.array([compliance(la) * dl]),
                        np.array([dl / 3.0]), np.array([compliance(0.0) * dl]))
    assert r > stab.JUMP_RATIO


def test_jump_ratio_from_a_base_on_the_fold_uses_the_smaller_compliance():
    """A base at the fold predicts any displacement (infinite compliance); the near-critical rule takes the
    end compliance, so the jump to the stiff far branch is still caught."""
    dl = 0.3
    r = stab.jump_ratio(np.array([dl]), np.array([2.0]), np.array([1e9 * dl]), np.array([0.3 * dl]),
                        np.array([0.5 * dl]))
    assert r > stab.JUMP_RATIO


def test_locate_critical_point_brackets_a_scalar_fold_to_the_tolerance():
    """advance() accepts a step iff the target is below lambda_c = 0.7316 (a fold): the bracket contains it
    and is narrower than rtol; a false alarm (a rejection above a point that is reachable) is handed back."""
    lam_c = 0.7316

    def advance(lam_from, state, lam_to):
        return (lam_to <= lam_c), ("state", lam_to)

    cp, lo, st = stab.locate_critical_point(advance, 0.5, ("state", 0.5), 1.0, rtol=1e-4)
    assert cp is not None and cp.lower <= lam_c < cp.upper
    assert cp.upper - cp.lower <= 1e-4 * cp.upper
    assert st == ("state", cp.lower) and abs(cp.load_factor - lam_c) <= cp.tolerance
    assert "load factor" in cp.describe()

    calls = []

    def flaky(lam_from, state, lam_to):     # big steps fail, small ones pass: no critical point
        calls.append(lam_to)
        return (lam_to - lam_from <= 0.1), ("state", lam_to)

    cp, lam, st = stab.locate_critical_point(flaky, 0.0, ("state", 0.0), 1.0, rtol=1e-3)
    assert cp is None and lam > 0.0 and st == ("state", lam)   # the caller goes on from lam
