"""The watch's dense inertia count (stability.critical_count / tangent_inertia, session 6: unblocked
Bunch-Kaufman for band-filled tangents, the stable case read off min/max of D) against the session-5
count (blocked dsytrf of K + Kᵀ with its queried workspace, the full sign count of D: the reference
kept here) and against eigenvalues (numpy's eigvalsh / eigvals, an independent method), on random
symmetric and nearly symmetric matrices of orders 1-600 (full and banded, singular and nearly singular,
2x2 pivots) and on the tangents of watched rod solves (elastica, Bathe-Bolourchi bend, 3-D cantilever,
clamped arch to its limit point, the ch. 6 tied arch). Every count runs on both paths: the compiled
one (module _stability_kernel: K + Kᵀ formed and factorised by scipy's dsytrf in one numba call) and the
NumPy / f2py fallback (BENDACT_NO_NUMBA=1); the compiled factorisation equals f2py's pivot for pivot."""

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.linalg import lapack

from bendact_cli.mechanics.solvers import _stability_kernel as sk
from bendact_cli.mechanics.solvers import stability as stab


@pytest.fixture(params=["compiled", "numpy"])
def count_path(request, monkeypatch):
    """Each test on the compiled count and on the NumPy / f2py fallback (BENDACT_NO_NUMBA=1)."""
    if request.param == "numpy":
        monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    else:
        monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
        if sk.kernels() is None:
            pytest.skip("numba not available")
    return request.param


def session5_count(K, zero_tol=stab.ZERO_PIVOT, skew_tol=stab.SKEW_TOL):
    """critical_count as it was before session 6 (dense K): n₋ + n₀ of K_s from the blocked dsytrf with
    the queried workspace and the full sign count of D (2x2 blocks by their closed-form eigenvalues);
    when that is > 0 for a materially non-symmetric K, the eigenvalues of K with Re <= 0 or |λ| small."""
    K = np.asarray(K, float)
    n = K.shape[0]
    if n == 0:
        return 0
    lwork = int(lapack.dsytrf_lwork(n, lower=1)[0])
    ldu, ipiv, _ = lapack.dsytrf(K + K.T, lower=1, lwork=max(lwork, 1))
    diag = np.diag(ldu).copy()
    if not np.all(np.isfinite(diag)):
        c = n
    else:
        eig = diag.copy()
        neg = ipiv < 0
        if np.any(neg):
            idx = np.arange(n)
            run_start = np.maximum.accumulate(np.where(neg, 0, idx + 1))
            k = np.flatnonzero(neg & ((idx - run_start) % 2 == 0) & (idx + 1 < n))
            a, b, cc = diag[k], ldu[k + 1, k], diag[k + 1]
            mean, rad = 0.5 * (a + cc), np.hypot(0.5 * (a - cc), b)
            eig[k], eig[k + 1] = mean - rad, mean + rad
        big = np.max(np.abs(eig))
        small = np.abs(eig) <= zero_tol * big if big > 0 else np.ones(n, bool)
        c = int(np.sum((eig < 0) & ~small) + np.sum(small))
    big = np.abs(K).max()
    if c == 0 or (np.abs(K - K.T).max() / big if big > 0 else 0.0) <= skew_tol:
        return c
    ev = np.linalg.eigvals(K)
    return int(np.sum((ev.real <= 0.0) | (np.abs(ev) <= zero_tol * np.abs(ev).max())))


def eigen_count(K):
    """Independent: eigenvalues of K_s <= 0 (symmetric K) or of K with Re <= 0 (materially skew K)."""
    K = np.asarray(K, float)
    if stab.skew_ratio(K) <= stab.SKEW_TOL or np.linalg.eigvalsh(K + K.T)[0] > 0:
        return int(np.sum(np.linalg.eigvalsh(K + K.T) <= 0))
    return int(np.sum(np.linalg.eigvals(K).real <= 0))


def _banded(rng, n, bw):
    A = rng.standard_normal((n, n))
    return np.triu(np.tril(A, bw), -bw)


def random_family(rng):
    """(kind, K (n, n)) for orders 1-600."""
    for n in list(range(1, 10)) + [17, 40, 65, 100, 150, 300, 600]:
        for rep in range(3 if n <= 100 else 1):
            A = rng.standard_normal((n, n))
            yield "positive definite", A @ A.T + 0.1 * np.eye(n)
            yield "indefinite", A + A.T
            q = np.linalg.qr(rng.standard_normal((n, n)))[0]
            for rel in (0.0, 1e-16, 1e-14, 1e-13, 3e-13, 1e-12, 1e-9, -1e-14, -1e-9):
                lam = np.exp(rng.uniform(-3.0, 0.0, n))
                lam[rng.integers(n)] = rel
                yield f"eigenvalue {rel:g}", (q * lam) @ q.T
            if n >= 30:   # band-filled, the unblocked path above n = 64
                bw = int(rng.integers(2, 13))
                Ab = _banded(rng, n, bw)
                Bb = Ab + Ab.T
                yield "banded indefinite", Bb
                yield "banded positive definite", Ab @ Ab.T + 1e-3 * np.eye(n)
                w = np.linalg.eigvalsh(Bb)
                for rel in (0.0, 1e-14, 1e-13, 1e-12, 1e-10, -1e-12):
                    yield f"banded eigenvalue {rel:g}", Bb - (w[n // 3] - rel * np.abs(w).max()) * np.eye(n)
                Z = Bb.copy()
                np.fill_diagonal(Z, 1e-9 * rng.standard_normal(n))
                yield "banded zero diagonal", Z
                Wb = _banded(rng, n, bw)
                for eps in (1e-9, 1e-3):
                    yield f"banded skew {eps:g}", Ab @ Ab.T / n + (0.05 - 0.3 * (rep % 2)) * np.eye(n) + eps * (Wb - Wb.T)
            B = A + A.T
            np.fill_diagonal(B, 1e-8 * rng.standard_normal(n))   # Bunch-Kaufman's 2x2 pivots
            yield "zero diagonal", B
            k = max(1, n // 2)
            Bk = rng.standard_normal((n, k))
            yield "rank deficient", Bk @ Bk.T
            g = np.exp(rng.uniform(-10.0, 10.0, n))
            yield "graded", g[:, None] * (A @ A.T + np.eye(n)) * g[None, :]
            if n > 300:
                continue
            W = rng.standard_normal((n, n))
            for eps in (1e-9, 1e-6, 1e-2):
                yield f"skew {eps:g}", A @ A.T / n + (0.05 - 0.3 * (rep % 2)) * np.eye(n) + eps * (W - W.T)


def test_counts_equal_the_session5_count_and_the_eigenvalues_on_random_matrices(count_path):
    rng = np.random.default_rng(20261217)
    n_cases = n_eigen = 0
    for kind, K in random_family(rng):
        c = stab.critical_count(K)
        assert c == session5_count(K), (kind, K.shape)
        inertia = stab.tangent_inertia(K)
        assert inertia.n == K.shape[0]
        n_cases += 1
        ws = np.linalg.eigvalsh(K + K.T)
        if np.min(np.abs(ws)) > 1e-8 * np.max(np.abs(ws)):   # spectrum clear of the zero test
            assert inertia.negative + inertia.zero == int(np.sum(ws < 0)), kind
            assert c == eigen_count(K), kind
            n_eigen += 1
    assert n_cases > 700 and n_eigen > 300


def test_singular_and_non_finite_tangents(count_path):
    for n in (1, 5, 70, 130):
        assert stab.critical_count(np.zeros((n, n))) == n
        K = np.eye(n)
        K[-1, -1] = 0.0
        assert stab.critical_count(K) == 1 == session5_count(K)
        K = np.eye(n)
        K[0, 0] = np.nan
        assert stab.critical_count(K) == n == session5_count(K)
        K = np.eye(n)
        K[-1, -1] = np.inf   # a skew ratio of NaN: counted singular, no LinAlgError from eigvals
        with np.errstate(invalid="ignore"):   # inf - inf in the skew part
            assert stab.critical_count(K) == n
    assert stab.critical_count(np.zeros((0, 0))) == 0
    assert stab.tangent_inertia(np.zeros((0, 0))).n == 0


@pytest.mark.parametrize("order", ["C", "F"])
def test_the_count_leaves_its_tangent_alone(order, count_path):
    rng = np.random.default_rng(3)
    for n in (20, 120):
        Ab = _banded(rng, n, 6)
        K = np.array(Ab @ Ab.T + 0.3 * (Ab - Ab.T), order=order)
        before = K.copy()
        stab.critical_count(K)
        stab.tangent_inertia(K)
        stab.tangent_inertia(K, symmetrize=False)
        assert np.array_equal(K, before)


def test_band_filled_tangents_take_the_unblocked_factorisation(monkeypatch, count_path):
    """The speed path (module docstring): rod-like band fill above LAPACK's block size -> lwork = n (the
    unblocked dsytf2); full matrices keep the blocked workspace; the count is the same either way."""
    seen = []
    if count_path == "numpy":
        real = stab._dsytrf

        def spy(a, **kw):
            seen.append((a.shape[0], kw["lwork"]))
            return real(a, **kw)

        monkeypatch.setattr(stab, "_dsytrf", spy)
    else:
        real = sk.kernels()

        class Spy:
            leaps = real.leaps

            @staticmethod
            def ldlt(K, *args):
                out = real.ldlt(K, *args)
                seen.append((K.shape[0], out[-1]))
                return out

        monkeypatch.setattr(sk, "kernels", lambda: Spy)
    rng = np.random.default_rng(5)
    n = 150
    Ab = _banded(rng, n, 8)
    A = rng.standard_normal((n, n))
    for K, blocked in ((Ab @ Ab.T + np.eye(n), False), (Ab + Ab.T, False), (A + A.T, True)):
        seen.clear()
        assert stab.critical_count(K) == session5_count(K)
        assert seen == [(n, int(lapack.dsytrf_lwork(n, lower=1)[0]) if blocked else n)]


def _watched_tangents(solves):
    """Every tangent the watch counted in ``solves`` (callables), with the count it returned."""
    seen = []
    real = stab.critical_count

    def spy(K, **kw):
        c = real(K, **kw)
        seen.append((K.toarray() if sp.issparse(K) else np.array(K), c))
        return c

    mp = pytest.MonkeyPatch()
    mp.setattr(stab, "critical_count", spy)
    try:
        for solve in solves:
            solve()
    finally:
        mp.undo()
    return seen


def test_counts_on_the_tangents_of_watched_rod_solves(count_path):
    """Tangents of real watched paths: dense and sparse, planar and 3-D, stable and through the bisection
    to a limit point (indefinite, near-singular states): the count equals the session-5 count; where the
    symmetric part's spectrum is clear of zero also the eigenvalues' count."""
    from bendact_cli.mechanics.solvers.newton import solve_newton
    from tests.verification import test_ch3_formfinding as ch3
    from tests.verification import test_limit_points as lp
    from tests.verification.test_watch_rod_tangent import cantilever

    p_max = 209.55   # lp.crown_load_maximum(16, 10, "clamped"): the limit load, here only an input
    solves = [lambda: solve_newton(ch3.clamped_arc_model(40, ch3.L_ELASTICA), record_energy=False),
              lambda: solve_newton(ch3.bathe_model(8), load_steps=(0.5, 0.75, 1.0)),
              lambda: solve_newton(ch3.bathe_model(4), load_steps=(0.5, 0.75, 1.0)),
              lambda: solve_newton(cantilever(20), load_steps=3),
              lambda: solve_newton(lp.shallow_arch(16, 10, "clamped", P=1.5 * p_max)[0], load_steps=8)]
    tangents = _watched_tangents(solves)
    sizes = {K.shape[0] for K, _ in tangents}
    assert max(sizes) > 64 and min(sizes) < 64          # both sides of the block size
    assert any(c > 0 for _, c in tangents)              # the bisection's rejected states
    n_eigen = 0
    for K, c in tangents:
        assert c == session5_count(K)
        if count_path == "compiled":   # the rod tangents' factorisation: f2py's, bit for bit
            _same_factorisation(K, True)
        ws = np.linalg.eigvalsh(K + K.T)
        if np.min(np.abs(ws)) > 1e-9 * np.max(np.abs(ws)):
            assert c == eigen_count(K)
            n_eigen += 1
    assert n_eigen > len(tangents) // 2


def test_counts_on_the_ch6_tied_arch(count_path):
    """The ch. 6 analysis of the Table 28 d design (activation, three load cases): 102 free DoFs, band
    fill ~9 % (the unblocked path)."""
    from tests.verification.test_ch6_optimize import _ch6_problem, _table28d_genome
    from bendact_cli.design.tied_arch import analyse_tied_arch

    problem, _, _ = _ch6_problem()
    pr = problem.build_problem(problem.spec_data(_table28d_genome()))
    tangents = _watched_tangents([lambda: analyse_tied_arch(pr.params, pr.load_cases, options=pr.options)])
    assert len(tangents) >= 3 and all(K.shape[0] > 64 for K, _ in tangents)
    for K, c in tangents:
        assert c == session5_count(K) == eigen_count(K) == 0


# ------------------------------------------------------------ the compiled count against the f2py one
def _f2py_factor(K, symmetrize):
    """stability._dense_inertia's dsytrf call (the fallback): (ldu, ipiv, lwork)."""
    Ks = K + K.T if symmetrize else np.asarray(K, float)
    A = Ks.T if symmetrize and Ks.flags.c_contiguous else Ks
    lw = stab._sytrf_lwork(A, K.shape[0])
    ldu, ipiv, info = stab._dsytrf(A, lower=1, lwork=lw)
    assert info >= 0
    return ldu, ipiv, lw


def _compiled_factor(K, symmetrize):
    n = K.shape[0]
    a = np.empty((n, n))
    ipiv = np.empty(n, np.int32)
    lw = max(int(lapack.dsytrf_lwork(n, lower=1)[0]), 1)
    out = sk.kernels().ldlt(K, symmetrize, lw, stab.UNBLOCKED_FILL, a, ipiv)
    return a.T, ipiv, out


def _same_factorisation(K, symmetrize):
    ldu, ipiv, lw = _f2py_factor(K, symmetrize)
    cldu, cipiv, (info, one_by_one, finite, lo, hi, clw) = _compiled_factor(K, symmetrize)
    d = np.diag(ldu)
    assert clw == lw
    assert np.array_equal(cipiv, ipiv)
    assert np.array_equal(np.tril(cldu), np.tril(ldu), equal_nan=True)   # L and D, bit for bit
    assert one_by_one == (ipiv.min() > 0)
    assert finite == (not np.isnan(d).any())
    if finite:
        assert lo == d.min() and hi == d.max()


def test_compiled_factorisation_is_f2pys_bit_for_bit():
    """The compiled pass (K + Kᵀ into LAPACK's layout, fill estimate, dsytrf through cython_lapack) gives
    the f2py call's L, D, pivots and workspace choice exactly, symmetrised or not, on the random family
    (orders 1-600, full and band-filled, singular, 2x2 pivots), C- and F-ordered, and on non-finite K."""
    if sk.kernels() is None:
        pytest.skip("numba not available")
    rng = np.random.default_rng(20261218)
    n_cases = n_2x2 = 0
    for kind, K in random_family(rng):
        for sym in (True, False):
            _same_factorisation(K, sym)
            n_cases += 1
        if K.shape[0] in (65, 150):
            _same_factorisation(np.asfortranarray(K), True)
        n_2x2 += int(lapack.dsytrf(K + K.T, lower=1)[1].min() < 0)
    for n in (3, 70):
        K = np.eye(n)
        K[1, 0] = np.nan
        _same_factorisation(K, True)
        K[1, 0] = np.inf
        with np.errstate(invalid="ignore"):
            _same_factorisation(K, True)
    assert n_cases > 1500 and n_2x2 > 100


def test_compiled_and_fallback_counts_agree_on_near_singular_matrices(monkeypatch):
    """Matrices whose lowest eigenvalue sits at the zero test (|d| <= 1e-13 max |d|) from both sides: the
    counts (n₋, n₀, n₊) and min_pivot of the two paths are identical."""
    if sk.kernels() is None:
        pytest.skip("numba not available")
    rng = np.random.default_rng(7)
    for n in (4, 30, 90, 140):
        q = np.linalg.qr(rng.standard_normal((n, n)))[0]
        for rel in np.concatenate([[0.0], np.geomspace(1e-15, 1e-11, 13), -np.geomspace(1e-15, 1e-11, 5)]):
            lam = np.exp(rng.uniform(-2.0, 0.0, n))
            lam[: 1 + n // 20] = rel
            K = (q * lam) @ q.T
            K = K + 1e-3 * rel * (K - K.T)
            monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
            a = stab.tangent_inertia(K)
            monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
            b = stab.tangent_inertia(K)
            assert a == b, (n, rel)


def test_leap_test_compiled_equals_numpy(monkeypatch):
    """stability.leaps: the compiled norms are NumPy's einsum norms bit for bit (two nodes and more; one
    node stays on NumPy), so the decision is the same, at the thresholds too."""
    k = sk.kernels()
    if k is None:
        pytest.skip("numba not available")
    rng = np.random.default_rng(11)
    decided = set()
    for trial in range(3000):
        n = int(rng.integers(2, 60))
        D = rng.standard_normal((6, n)) * 10.0 ** rng.uniform(-3, 0)
        if trial % 3 == 0:   # a node exactly at a threshold (or 1 ulp either side)
            j = int(rng.integers(n))
            rows = slice(3, 6) if trial % 2 else slice(0, 3)
            cap = stab.LEAP_ROTATION if trial % 2 else stab.LEAP_TRANSLATION * 2.0
            v = D[rows, j] / np.linalg.norm(D[rows, j]) * cap
            D[rows, j] = v * (1.0 + (trial % 5 - 2) * 1e-16)
        w, u, leap = k.leaps(D, stab.LEAP_ROTATION, stab.LEAP_TRANSLATION * 2.0)
        assert w == np.sqrt(np.einsum("in,in->n", D[3:], D[3:])).max(initial=0.0)
        assert u == np.sqrt(np.einsum("in,in->n", D[:3], D[:3])).max(initial=0.0)
        monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
        ref = stab.leaps(D, 2.0)
        monkeypatch.delenv("BENDACT_NO_NUMBA")
        assert stab.leaps(D, 2.0) == ref == leap
        decided.add(ref)
    assert decided == {True, False}
    D = np.zeros((6, 3))
    D[4, 1] = np.nan
    assert stab.leaps(D, 1.0) is False and k.leaps(D, 0.2, 0.05)[0] != k.leaps(D, 0.2, 0.05)[0]
