"""The compiled block elimination of bordered Newton systems (solvers/_bordered_kernel.py) against its
NumPy twin (bordered._block_elimination with the border's equilibration of _solve_bordered) and the
dense LU of the whole bordered matrix: random band systems (natural and shuffled numberings, rings:
a tied arch's rod and cable), dense and CSC K, m = 1-4; the outcomes (non-finite K, a singular K handed
to the whole bordered LU, a non-finite Schur complement, a border that misses K's range); and whole
activation paths (the Table 24 arch, a ch. 6 genome) solved with numba and with BENDACT_NO_NUMBA=1:
the same iterations and steps, states equal to round-off."""

import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp

from bendact_cli.mechanics.solvers import _bordered_kernel as bk
from bendact_cli.mechanics.solvers import banded, bordered
from bendact_cli.mechanics.solvers.newton import _Singular

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_banded import random_structure  # noqa: E402

compiled = bk.kernels()
needs_numba = pytest.mark.skipif(compiled is None, reason="numba not installed (or BENDACT_NO_NUMBA=1)")


def band_system(nf, b, kind, m, seed):
    """(plan, K dense (nf, nf), K CSC in the plan's layout, S (nf, m), G (m, nf), r, c): a regular
    nonsymmetric K on a random structure, a border of other scales (unit forces, cosine gradients)."""
    rng = np.random.default_rng(seed)
    rows, cols = random_structure(nf, b, kind, rng)
    plan = banded.BandPlan(nf, rows, cols)
    ind, ptr = plan.layout
    csc_cols = np.repeat(np.arange(nf), np.diff(ptr))
    vals = rng.standard_normal(ind.size) * 1e6
    vals[ind == csc_cols] += 4e6 * b
    Kc = sp.csc_matrix((vals, ind, ptr), shape=(nf, nf))
    S = rng.standard_normal((nf, m))
    G = 1e-2 * rng.standard_normal((m, nf))
    return plan, Kc.toarray(), Kc, S, G, rng.standard_normal(nf), 1e-3 * rng.standard_normal(m)


def numpy_twin(K, plan, S, G, r, c):
    """_solve_bordered's equilibration + _block_elimination (the NumPy version)."""
    kmax = float(np.abs(K).max()) if not sp.issparse(K) else float(abs(K).max())
    alpha = kmax / np.maximum(np.abs(S).max(axis=0), 1e-300)
    beta = kmax / np.maximum(np.abs(G).max(axis=1), 1e-300)
    sol = bordered._block_elimination(K, plan, S * alpha[None, :], G * beta[:, None], r, c * beta)
    if sol is not None:
        sol[r.size:] *= alpha
    return sol


def run_kernel(K, plan, S, G, r, c):
    dense = not sp.issparse(K)
    return compiled.block_solve(K.reshape(-1) if dense else K.data, dense, plan.src, plan.dst, plan.perm,
                                plan.identity, plan.kl, plan.ku, plan.ldab, np.ascontiguousarray(S),
                                np.ascontiguousarray(G), r, c, bordered.BLOCK_PIVOT_RATIO)


@needs_numba
@pytest.mark.parametrize("kind", ["band", "shuffled", "ring"])
@pytest.mark.parametrize("nf,b,m", [(40, 3, 1), (102, 8, 2), (300, 11, 4)])
def test_compiled_block_elimination_equals_the_numpy_twin(kind, nf, b, m):
    plan, Kd, Kc, S, G, r, c = band_system(nf, b, kind, m, seed=nf + m)
    J = np.block([[Kd, S], [G, np.zeros((m, m))]])
    ref = np.linalg.solve(J, np.concatenate([r, -c]))
    for K in (Kd, Kc):
        outcome, _, _, sol, Ss, Gs, cs, alpha = run_kernel(K, plan, S, G, r, c)
        assert outcome == bk.SOLVED
        twin = numpy_twin(K, plan, S, G, r, c)
        scale = np.abs(ref).max()
        assert np.abs(sol - twin).max() <= 1e-12 * scale
        assert np.abs(sol - ref).max() <= 1e-10 * scale
        # the equilibrated border: the NumPy lines' numbers exactly
        kmax = np.abs(Kd).max()
        a = kmax / np.maximum(np.abs(S).max(axis=0), 1e-300)
        be = kmax / np.maximum(np.abs(G).max(axis=1), 1e-300)
        assert np.array_equal(alpha, a) and np.array_equal(Ss, S * a) and np.array_equal(Gs, G * be[:, None])
        assert np.array_equal(cs, c * be)


@needs_numba
def test_compiled_outcomes_match_the_numpy_twin():
    """Non-finite K -> NONFINITE ("non-finite tangent"); K with a zero pivot -> K_SINGULAR (the caller's
    whole bordered LU: the NumPy twin returns None); a NaN sensitivity -> a non-finite Schur complement
    (NONFINITE); a border whose target misses what the unknown moves (G K⁻¹ S = 0) -> SCHUR_SINGULAR,
    the NumPy twin's _Singular "zero pivot"."""
    nf = 60
    plan, Kd, Kc, S, G, r, c = band_system(nf, 3, "band", 1, seed=3)
    bad = Kd.copy()
    bad[5, 5] = np.nan
    assert run_kernel(bad, plan, S, G, r, c)[0] == bk.NONFINITE
    with pytest.raises(_Singular, match="non-finite"):
        numpy_twin(bad, plan, S, G, r, c)
    sing = Kd.copy()
    sing[:, 7] = 0.0
    sing[7, :] = 0.0                      # (row and column of DoF 7 zero: a zero pivot)
    assert run_kernel(sing, plan, S, G, r, c)[0] == bk.K_SINGULAR
    assert numpy_twin(sing, plan, S, G, r, c) is None
    Sn = S.copy()
    Sn[3, 0] = np.nan
    assert run_kernel(Kd, plan, Sn, G, r, c)[0] == bk.NONFINITE
    with pytest.raises(_Singular, match="non-finite"):
        numpy_twin(Kd, plan, Sn, G, r, c)
    # a diagonal K: the unknown loads DoF 2, the target measures DoF 40 — G K⁻¹ S = 0 exactly
    D = np.diag(np.linspace(1.0, 2.0, nf)) * 1e6
    Kdiag = D
    e2, e40 = np.zeros((nf, 1)), np.zeros((1, nf))
    e2[2, 0] = 1.0
    e40[0, 40] = 1.0
    outcome, lo, hi = run_kernel(Kdiag, plan, e2, e40, r, c)[:3]
    assert outcome == bk.SCHUR_SINGULAR and lo == 0.0
    with pytest.raises(_Singular, match="zero pivot"):
        numpy_twin(Kdiag, plan, e2, e40, r, c)


@pytest.mark.parametrize("no_numba", ["0", "1"])
def test_solve_bordered_reports_a_border_that_misses_k(monkeypatch, no_numba):
    """Through _solve_bordered (compiled and NumPy): the bordered system of a regular K whose target
    does not see what its unknown moves is singular, reported as a zero pivot (a mechanism of the
    bordered system), for a dense and a CSC K."""
    monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)
    from test_banded import cantilever

    from bendact_cli.mechanics.solvers import newton
    from bendact_cli.mechanics.solvers.newton import _Pattern
    monkeypatch.setattr(newton, "LINEAR_SOLVER", "banded")
    for n in (12, 40):
        model = cantilever(n)
        pat = _Pattern(model, model.free_dofs())
        nf = pat.nf
        A = np.diag(np.linspace(1.0, 2.0, nf)) * 1e6
        ind, ptr = pat.band_plan.layout    # (a CSC K in the pattern's own layout: the compiled gather)
        K = A if pat.dense else sp.csc_matrix((A[ind, np.repeat(np.arange(nf), np.diff(ptr))], ind, ptr),
                                              shape=(nf, nf))
        e2, e9 = np.zeros((nf, 1)), np.zeros((1, nf))
        e2[2, 0] = 1.0
        e9[0, 9] = 1.0
        with pytest.raises(_Singular, match="zero pivot"):
            bordered._solve_bordered(K, e2, e9, np.ones(nf), np.array([1e-3]), pat, {})
        # a border that reaches: solved
        sol = bordered._solve_bordered(K, e2, e2.T, np.ones(nf), np.array([1e-3]), pat, {})
        assert abs(sol[2] + 1e-3) <= 1e-15


def _activation_runs(monkeypatch, run):
    out = {}
    for no_numba in ("0", "1"):
        monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)
        out[no_numba] = run()
    return out["0"], out["1"]


@pytest.mark.parametrize("mesh", [8, 16])
def test_activation_paths_with_and_without_numba(monkeypatch, mesh):
    """The Table 24 activation (T1 search, perpendicular deviators: m = 1) at 8 and 16 elements per
    segment (a dense and a CSC K on the band LU) and a load case after it: the same Newton iterations
    and steps with the compiled and the NumPy kernels, the states equal to round-off."""
    from bendact_cli.design.loads import eurocode_cases
    from bendact_cli.design.tied_arch import analyse_tied_arch
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
    import test_staged_vs_tied_arch as arches

    p = arches.table24_params()
    import dataclasses
    p = dataclasses.replace(p, elements_per_segment=mesh)
    cases = eurocode_cases(p.rod_length)[:1]
    a, b = _activation_runs(monkeypatch, lambda: analyse_tied_arch(p, cases))
    assert a.newton_iterations == b.newton_iterations and a.newton_steps == b.newton_steps
    span = a.span
    assert abs(a.span - b.span) <= 1e-10 * span
    for name, st in a.cases.items():
        assert np.abs(st.x - b.cases[name].x).max() <= 1e-9 * span
    assert np.abs(a.activation.x - b.activation.x).max() <= 1e-9 * span
    assert np.allclose(a.activation.cable_forces, b.activation.cable_forces, rtol=1e-9, atol=0.0)


@needs_numba
def test_force_sensitivity_pass_is_bitwise_the_numpy_lines(monkeypatch):
    """stages._unknown_sensitivity of jack force unknowns (the Table 24 activation's T1, a ch. 6-like
    rise-to-span activation with T0 and T1): the compiled pass gives the NumPy lines' S bit for bit
    (signs of zeros included) at the start, the converged and perturbed states."""
    import dataclasses

    from bendact_cli.design.loads import eurocode_cases
    from bendact_cli.design.tied_arch import analyse_tied_arch
    from bendact_cli.mechanics import stages
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
    import test_staged_vs_tied_arch as arches

    seen = []
    orig = stages.solve_path

    def spy(path, x0, F0, **kw):
        res = orig(path, x0, F0, **kw)
        if path.m:
            seen.append((path, np.array(x0), res))
        return res

    monkeypatch.setattr(stages, "solve_path", __import__("functools").wraps(orig)(spy))
    p = arches.table24_params()
    for q in (dataclasses.replace(p, elements_per_segment=4),
              dataclasses.replace(p, elements_per_segment=6, rise_to_span=0.07, cable_forces=(4000.0, 4000.0))):
        analyse_tied_arch(q, eurocode_cases(q.rod_length)[:1])
    assert len(seen) >= 2 and any(s[0].m == 2 for s in seen)
    rng = np.random.default_rng(21)
    for path, x0, res in seen:
        for x in (x0, res.x, res.x + 1e-3 * rng.standard_normal(res.x.shape)):
            monkeypatch.setenv("BENDACT_NO_NUMBA", "0")
            a = path.sensitivity(1.0, res.unknowns, x, res.frames)
            monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
            b = path.sensitivity(1.0, res.unknowns, x, res.frames)
            assert np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b))
            assert np.abs(a).max() > 0.5


@pytest.mark.parametrize("kind", ["band", "shuffled", "ring"])
def test_compiled_band_factor_is_bitwise_the_numpy_one(monkeypatch, kind):
    """banded.band_factor with numba (gather + gbtrf in one compiled call) and without: the same factors,
    pivots, det sign and solutions bit for bit, for a dense K, a CSC K in the plan's layout and one in
    another layout (gathered by the NumPy lines either way); the same zero-pivot verdict."""
    plan, Kd, Kc, _, _, r, _ = band_system(90, 6, kind, 1, seed=31)
    other = sp.csc_matrix(Kd)                       # (no explicit zeros: another layout)
    rhs = np.random.default_rng(32).standard_normal((90, 2)).copy(order="F")
    for K in (Kd, Kc, other):
        out = {}
        for no_numba in ("0", "1"):
            monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)
            ds = []
            lu = banded.band_factor(K, plan, _Singular, ds)
            out[no_numba] = (lu.lub, lu.piv, ds, lu.solve(r), lu.solve(rhs))
        a, b = out["0"], out["1"]
        assert a[2] == b[2] and a[1].dtype == b[1].dtype and a[0].flags.f_contiguous == b[0].flags.f_contiguous
        for u, v in zip(a[:2] + a[3:], b[:2] + b[3:]):
            assert np.array_equal(u, v)
    sing = Kd.copy()
    sing[:, 11] = 0.0
    for no_numba in ("0", "1"):
        monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)
        ds = []
        with pytest.raises(_Singular, match="zero pivot"):
            banded.band_factor(sing, plan, _Singular, ds)
        assert len(ds) == 1
