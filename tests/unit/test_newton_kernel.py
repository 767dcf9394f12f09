"""The Newton loop's compiled bookkeeping (mechanics/solvers/_newton_kernel.py) against its NumPy
fallback, bitwise, and the shortcuts of solve_path / solve_newton against what they replace.

* ``residual``: r = λ p - f_int with the held DoFs zeroed, r on the free DoFs and the measure
  max(|r_f|, |r_m| / Lc), for random states (NaN and inf entries, λ ≠ 1, no free DoF, no node);
* ``increment``: the nodal increment, the step factor of the spin / translation caps (each cap
  active, both, neither) and the trial positions, and the non-finite case;
* the divergence test's bound: the max norm num and the merit (2-norm, moments / Lc) satisfy
  0.5 num <= merit <= 2 sqrt(6 n) num over residuals of very different force / moment scales, so
  the test settled by num decides as the merits do;
* solve_newton's reactions (from solve_path's internal forces) are Model.reactions' numbers, and its
  history columns keep their types and lengths, on models with and without prescribed motion.
"""

import importlib.util
import math

import numpy as np
import pytest

from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers import _newton_kernel as nk
from bendact_cli.mechanics.solvers.newton import _merit, solve_newton

#: the compiled-vs-NumPy comparisons need numba (extra ``fast``); the other tests run without it
needs_numba = pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba not installed")


def _both(monkeypatch, fn):
    """fn() with the compiled loops, then with the NumPy fallback."""
    monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
    assert nk.kernels() is not None, "numba imports but the Newton loops did not build"
    a = fn()
    monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    assert nk.kernels() is None
    b = fn()
    monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
    return a, b


def _same(a, b):
    """Bitwise equality of floats / arrays (NaN equal to NaN, -0.0 distinct from 0.0)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        return a.shape == b.shape and a.dtype == b.dtype and a.tobytes() == b.tobytes()
    return np.float64(a).tobytes() == np.float64(b).tobytes()


@needs_numba
@pytest.mark.parametrize("n", [0, 1, 2, 7, 40, 513])
@pytest.mark.parametrize("special", ["plain", "nan", "inf", "all held"])
def test_residual_compiled_equals_numpy(monkeypatch, n, special):
    rng = np.random.default_rng(n + len(special))
    loads = rng.normal(size=(6, n)) * 10.0 ** rng.uniform(-3, 4, size=(6, n))
    f_int = rng.normal(size=(6, n)) * 10.0 ** rng.uniform(-3, 4, size=(6, n))
    held = rng.random((6, n)) < (1.0 if special == "all held" else 0.3)
    if n and special in ("nan", "inf"):
        held[2, n // 2] = False                    # (a free entry: held ones are zeroed)
        (f_int if special == "nan" else loads)[2, n // 2] = np.nan if special == "nan" else -np.inf
    free_flat = np.flatnonzero((~held).T.ravel())
    idx6 = (free_flat % 6) * n + free_flat // 6
    for lam in (1.0, 0.37, -2.0):
        (na, ra, fa), (nb, rb, fb) = _both(monkeypatch, lambda: nk.residual(loads, lam, f_int, held, idx6, 0.7))
        assert _same(na, nb) and _same(ra, rb) and _same(fa, fb)
        # and the definition: the free entries, the measure
        assert np.array_equal(fa, ra.ravel()[idx6], equal_nan=True)
        if n and special in ("plain", "all held"):
            expect = max(np.abs(ra[:3]).max(), np.abs(ra[3:]).max() / 0.7)
            assert na == expect
        if n and special == "nan":
            assert math.isnan(na)


@needs_numba
@pytest.mark.parametrize("n", [1, 2, 9, 41, 300])
@pytest.mark.parametrize("caps", [(np.inf, np.inf), (0.05, np.inf), (np.inf, 0.02), (0.05, 0.02), (1e9, 1e9)])
def test_increment_compiled_equals_numpy(monkeypatch, n, caps):
    rng = np.random.default_rng(3 * n)
    held = rng.random((6, n)) < 0.4
    free_flat = np.flatnonzero((~held).T.ravel())
    idx6 = (free_flat % 6) * n + free_flat // 6
    m = 2
    sol = rng.normal(size=idx6.size + m) * 10.0 ** rng.uniform(-4, 0, size=idx6.size + m)
    x = rng.normal(size=(3, n))
    cap, tcap = caps
    a, b = _both(monkeypatch, lambda: nk.increment(sol, idx6, x, cap, tcap))
    assert a[0] and b[0]
    for u, v in zip(a[1:], b[1:]):
        assert _same(u, v)
    ok, D, alpha, dqmax, xn = a
    assert np.array_equal(D.ravel()[idx6], sol[:idx6.size]) and not D.ravel()[np.setdiff1d(np.arange(6 * n), idx6)].any()
    wmax = np.sqrt((D[3:] ** 2).sum(axis=0)).max(initial=0.0)
    umax = np.abs(D[:3]).max(initial=0.0)
    assert alpha == pytest.approx(min(1.0, cap / wmax if wmax > cap else 1.0, tcap / umax if umax > tcap else 1.0),
                                  rel=1e-14)
    assert dqmax == np.abs(sol[:idx6.size]).max(initial=0.0)
    # a non-finite solution (also only in the unknowns' part) is refused on both paths
    for k in (0, idx6.size + 1):
        bad = sol.copy()
        bad[k] = np.nan
        a, b = _both(monkeypatch, lambda: nk.increment(bad, idx6, x, cap, tcap))
        assert a[0] is False and b[0] is False


def test_divergence_bound_brackets_the_merit():
    """0.5 num <= merit <= 2 sqrt(6 n) num (the bound solve_path decides the divergence test with)."""
    rng = np.random.default_rng(7)
    for trial in range(300):
        n = int(rng.integers(1, 400))
        Lc = 10.0 ** rng.uniform(-3, 3)
        r = rng.normal(size=(6, n)) * 10.0 ** rng.uniform(-40, 40)
        r[3:] *= 10.0 ** rng.uniform(-6, 6)
        r[rng.random((6, n)) < 0.5] = 0.0
        num = max(np.abs(r[:3]).max(), np.abs(r[3:]).max() / Lc)
        merit = _merit(r, Lc)
        assert 0.5 * num <= merit <= 2.0 * math.sqrt(6.0 * n) * num, (trial, n, Lc)


def _cantilever(n, planar=False, moment=False):
    sec = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=2e4, EI2=1e4, EI3=1e4)
    x, F = straight_rod((0, 0, 0), (10.0, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, sec, 10.0 / n))
    b.hold(0, "all")
    if moment:
        b.add_load(n, moment=(0.0, 0.0, 0.5 * np.pi * 1e4 / 10.0))
    else:
        b.add_load(n, force=(0.0, 30.0, -0.0 if planar else 20.0))
    m = b.build()
    return m.planar() if planar else m


@pytest.mark.parametrize("case", ["3d", "planar", "moment", "prescribed"])
def test_solve_newton_reactions_and_history(case):
    if case == "prescribed":
        m = _cantilever(8)
        m = m.with_prescribed(positions={8: m.positions[:, 8] + np.array([-0.5, 1.0, 0.0])})
        m = m.with_fixed(m.fixed | (np.arange(m.n_nodes) == 8)[None, :] & (np.arange(6) < 3)[:, None])
    else:
        m = _cantilever(12, planar=case == "planar", moment=case == "moment")
    for kw in ({"record_energy": False}, {"record_energy": True, "load_steps": 3}, {"stability": "off"}):
        res = solve_newton(m, **kw)
        assert res.success, res.message
        assert _same(res.reactions, m.reactions(res.x, res.frames, res.load_factor))
        h = res.history
        k = len(h["step"])
        # (one row per iterate, failed attempts of halved steps included; the last one is the converged state)
        assert k > res.iterations and h["step"][-1] == res.iterations and h["step"].dtype.kind == "i"
        for col in ("load_factor", "residual_norm", "curve_length", "strain_energy", "line_search_alpha"):
            assert h[col].dtype == np.float64 and h[col].shape == (k,)
        assert ("negative_eigenvalues" in h) == (kw.get("stability", "auto") != "off")
        if kw.get("record_energy", True):
            assert np.all(np.isfinite(h["strain_energy"]))
            assert h["strain_energy"][-1] == pytest.approx(m.strain_energy(res.x, res.frames), rel=1e-12)
        else:
            assert np.all(np.isnan(h["strain_energy"]))
        assert h["curve_length"][-1] == pytest.approx(m.curve_length(res.x), rel=1e-12)


def _lu_outcome(J):
    """lu_dense's (lu, piv) or the text of its _Singular."""
    from bendact_cli.mechanics.solvers.newton import _Singular, lu_dense
    try:
        return lu_dense(J)
    except _Singular as exc:
        return str(exc)


@needs_numba
@pytest.mark.parametrize("n", [1, 2, 7, 27, 60, 117])
@pytest.mark.parametrize("special", ["regular", "nan", "inf", "zero_pivot", "zero", "rank1"])
def test_lu_factor_compiled_equals_lapack_wrapper(monkeypatch, n, special):
    """lu_dense with the compiled dgetrf call: the f2py wrapper's factors and pivots bitwise, the same
    finiteness and zero-pivot verdicts (messages included), and the same solution through lu_solve_dense."""
    from bendact_cli.mechanics.solvers.newton import lu_solve_dense
    rng = np.random.default_rng(100 * n + len(special))
    J = rng.standard_normal((n, n)) + 3.0 * np.eye(n)
    if special == "nan":
        J[n // 2, n - 1] = np.nan
    elif special == "inf":
        J[0, n // 2] = -np.inf
    elif special == "zero_pivot":
        J[:, -1] = 1e-18 * J[:, 0]   # a last column nearly parallel to the first
    elif special == "zero":
        J[:] = 0.0
    elif special == "rank1":
        J = np.outer(rng.standard_normal(n), rng.standard_normal(n))
    a, b = _both(monkeypatch, lambda: _lu_outcome(J))
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
        return
    assert a[0].flags.f_contiguous and a[1].dtype == b[1].dtype
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    r = rng.standard_normal(n)
    assert np.array_equal(lu_solve_dense(*a, r), lu_solve_dense(*b, r))


@needs_numba
@pytest.mark.parametrize("n", [1, 2, 7, 40, 513])
@pytest.mark.parametrize("special", ["plain", "nan force", "nan moment", "inf", "zero", "negative zero", "view"])
def test_load_maxima_compiled_equals_numpy(monkeypatch, n, special):
    """newton.load_maxima through the compiled pass = its NumPy lines, bitwise (NaN anywhere: NaN both)."""
    from bendact_cli.mechanics.solvers.newton import load_maxima

    rng = np.random.default_rng(7 * n + len(special))
    loads = rng.normal(size=(6, n)) * 10.0 ** rng.uniform(-3, 4, size=(6, n))
    if special == "nan force":
        loads[1, n // 2] = np.nan
    elif special == "nan moment":
        loads[5, n - 1] = np.nan
    elif special == "inf":
        loads[4, 0] = -np.inf
    elif special == "zero":
        loads[:] = 0.0
    elif special == "negative zero":
        loads[:] = -0.0
    elif special == "view":
        loads = np.asfortranarray(rng.normal(size=(6, 2 * n)))[:, ::2]
    a, b = _both(monkeypatch, lambda: load_maxima(loads))
    assert len(a) == len(b) == 2 and all(_same(u, v) for u, v in zip(a, b))
    if special in ("nan force", "nan moment"):
        assert math.isnan(a[0]) and math.isnan(a[1])
    elif special != "inf":
        assert a == (float(np.abs(loads[:3]).max()), float(np.abs(loads[3:]).max()))
    assert nk.load_maxima(loads.astype(np.float32)) is None   # (another dtype: the NumPy lines)
