"""The watch's count on non-symmetric tangents (stability.critical_count, classify_critical_point):
the rod element's tangent keeps a skew part at equilibrium, so the inertia of the symmetric part is no
stability criterion there; the count follows the eigenvalues of K itself (a critical point of a
load-controlled path is where K turns singular)."""

import numpy as np
import pytest
import scipy.sparse as sp

from bendact_cli.mechanics.solvers import stability as stab


def _with_eigenvalues(rng, lam, coupling):
    """K = V diag(lam) V⁻¹ with V = I + coupling x random: real eigenvalues lam, non-symmetric."""
    n = lam.size
    V = np.eye(n) + coupling * rng.normal(size=(n, n))
    return V @ np.diag(lam) @ np.linalg.inv(V)


@pytest.mark.parametrize("seed", range(4))
def test_symmetric_tangents_count_as_their_inertia(seed):
    rng = np.random.default_rng(seed)
    for n in (3, 12, 40):
        for shift in (-3.0, 0.5, 10.0):
            A = rng.normal(size=(n, n))
            A = A + A.T + shift * np.eye(n)
            inertia = stab.tangent_inertia(A)
            ref = inertia.negative + inertia.zero
            assert stab.critical_count(A) == ref == int(np.sum(np.linalg.eigvalsh(A) <= 0))
            assert stab.critical_count(sp.csc_matrix(A)) == ref


@pytest.mark.parametrize("seed", range(4))
def test_nonsymmetric_tangent_counts_its_eigenvalues_not_its_symmetric_part(seed):
    """Real spectra with 0, 1, 2 negative eigenvalues, strongly coupled eigenvectors: the symmetric part's
    inertia is wrong in many of the cases, the count never."""
    rng = np.random.default_rng(seed)
    wrong_symmetric = 0
    for n in (4, 10, 30):
        for n_neg in (0, 1, 2):
            for coupling in (0.3, 1.0):
                lam = np.concatenate([-rng.uniform(0.5, 2.0, n_neg), rng.uniform(0.2, 5.0, n - n_neg)])
                K = _with_eigenvalues(rng, lam, coupling)
                assert stab.skew_ratio(K) > stab.SKEW_TOL
                assert stab.critical_count(K) == n_neg
                assert stab.critical_count(sp.csc_matrix(K)) == n_neg
                inertia = stab.tangent_inertia(K)
                wrong_symmetric += inertia.negative + inertia.zero != n_neg
    assert wrong_symmetric > 0   # the cases do exercise the difference


def test_positive_definite_symmetric_part_needs_no_eigenvalues(monkeypatch):
    """K_s positive definite => Re λ(K) > 0 (Re v*Kv = v*K_s v): count 0 from the LDLᵀ alone."""
    def no_eig(*a, **k):
        raise AssertionError("eigenvalues computed")
    monkeypatch.setattr(stab, "_eigenvalues_near_zero", no_eig)
    K = np.array([[2.0, 1.5], [-1.5, 1.0]])
    assert stab.critical_count(K) == 0
    # the textbook case: symmetric part indefinite, K not (eigenvalues 1, 1)
    monkeypatch.undo()
    K = np.array([[1.0, 10.0], [0.0, 1.0]])
    assert stab.tangent_inertia(K).negative == 1 and stab.critical_count(K) == 0


def test_complex_pair_left_of_zero_counts_twice_and_singular_counts_once():
    K = np.array([[-1.0, 2.0, 0.0], [-2.0, -1.0, 0.0], [0.0, 0.0, 3.0]]) + np.triu(np.ones((3, 3)), 1) * 0.1
    assert stab.critical_count(K) == 2
    K = np.array([[0.0, 5.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]])   # eigenvalues 0, 1, 2
    assert stab.critical_count(K) == 1


def test_large_sparse_nonsymmetric_tangent_uses_shift_invert(monkeypatch):
    """Above NONSYMMETRIC_DENSE the eigenvalues nearest zero (ARPACK shift-invert) give the same count as
    the dense spectrum: a block-diagonal tangent of non-symmetric 2x2 blocks, a few of them unstable."""
    rng = np.random.default_rng(7)
    blocks, n_neg = [], 0
    for k in range(60):
        a = rng.uniform(1.0, 4.0)
        if k in (5, 40):
            a, n_neg = -0.3, n_neg + 1
        blocks.append(np.array([[a, 8.0], [0.0, rng.uniform(1.0, 4.0)]]))
    K = sp.block_diag(blocks).tocsc()
    monkeypatch.setattr(stab, "NONSYMMETRIC_DENSE", 20)
    assert stab.critical_count(K) == n_neg == 2


def test_classification_on_a_nonsymmetric_tangent():
    """K = V diag(mu, 1, 3) V⁻¹ near critical (mu -> 0): a load with a component along the left null
    vector ψ is a limit point; one orthogonal to ψ (it does not excite the mode) a bifurcation — which
    the symmetric part, indefinite here, cannot tell."""
    rng = np.random.default_rng(2)
    V = np.eye(3) + 0.8 * rng.normal(size=(3, 3))
    Vi = np.linalg.inv(V)
    for mu in (1e-2, 1e-4):
        K = V @ np.diag([mu, 1.0, 3.0]) @ Vi
        assert stab.critical_count(K) == 0
        psi = Vi[0]                       # left eigenvector of mu
        f_limit = psi + 0.3 * Vi[1]
        kind, share, m = stab.classify_critical_point(K, f_limit)
        assert kind == "limit point" and share > 0.9 and m == pytest.approx(mu, rel=1e-6)
        f_bif = V[:, 1] + 0.5 * V[:, 2]   # in the range of the stable modes: ψ·f = 0
        kind, share, m = stab.classify_critical_point(K, f_bif)
        assert kind == "bifurcation" and share < 0.1
