"""Compiled (numba) loops of the Newton iteration's own bookkeeping (:mod:`.bordered`, :mod:`.newton`).

On the models of a Newton iteration (tens of nodes) the residual measure and the update of the state
from a solved increment are each a dozen small NumPy operations whose per-call overhead (~1 µs each)
outweighs their arithmetic many times over; one compiled pass does each in about a microsecond:

* :func:`residual` — ``r = λ p - f_int`` (6, n) with the held DoFs zeroed, its free entries ``r_f``
  (nf,) and the measure ``max(|r_f|∞, |r_m|∞ / Lc)`` (NaN when any entry is NaN), the numbers of
  ``newton._measure``'s NumPy lines;
* :func:`increment` — the nodal increment D (6, n) of a solved free-DoF increment (zero at the held
  DoFs), whether the solution is finite, the step factor α of the spin / translation caps and the
  trial positions ``x + α D[:3]`` (3, n), the numbers of ``bordered.solve_path``'s NumPy lines;
* :func:`load_maxima` — ``newton.load_maxima``'s (max |p_f|, max |p_m|) of the loads (6, n) in one pass
  (maxima are exact in any order; any NaN gives NaN for both, as there);
* ``lu_factor`` — ``newton.lu_dense``'s finiteness test, LAPACK dgetrf (scipy's own, called from the
  compiled loop) and the zero-pivot test in one call: at the 27-60 DoFs of a small rod the f2py
  wrapper and the three NumPy tests around it cost as much as the factorisation (the solve, dgetrs,
  stays with f2py: its wrapper is cheaper than a compiled call's dispatch).

Each loop does the NumPy lines' operations in their order (``np.einsum("in,in->n", w, w)`` sums the
three squares from the first row on, as the loop does; maxima are exact in any order; numba compiles
without fast-math, so no fused multiply-adds): the results are bitwise those of the NumPy fallback,
which is used when numba is missing or ``BENDACT_NO_NUMBA=1`` (tests/unit/test_newton_kernel.py runs
both). numba is imported on first use; ``cache=True`` keeps the machine code in ``__pycache__``.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from bendact_cli.mechanics._compiled import LazyKernel, njit

__all__ = ["residual", "increment", "load_maxima"]


# ----------------------------------------------------------------------------- loops (compiled)
def _residual_loop(loads, lam, f_int, held, idx6, Lc, r, rf):  # pragma: no cover - compiled
    """r (6, n) = lam loads - f_int, 0 where ``held``; rf (nf,) = r.flat[idx6]; returns
    max(max |r[0:3]|, max |r[3:6]| / Lc), NaN if any entry of r is NaN (0.0 for n = 0)."""
    n = loads.shape[1]
    nan = False
    mf = 0.0
    mm = 0.0
    for i in range(6):
        mx = 0.0
        for j in range(n):
            v = lam * loads[i, j] - f_int[i, j]
            if held[i, j]:
                v = 0.0
            r[i, j] = v
            a = abs(v)
            if a != a:
                nan = True
            elif a > mx:
                mx = a
        if i < 3:
            if mx > mf:
                mf = mx
        elif mx > mm:
            mm = mx
    for k in range(idx6.shape[0]):
        q = idx6[k]
        rf[k] = r[q // n, q % n]
    if n == 0:
        return 0.0
    if nan:
        return math.nan
    mm = mm / Lc
    return mm if mm > mf else mf


def _increment_loop(sol, idx6, x, cap, tcap, D, xn):  # pragma: no cover - compiled
    """D (6, n) = 0 with D.flat[idx6] = sol[:nf]; returns (finite, α, max |sol[:nf]|) with α the
    factor of the caps (1, cap / max |w_node| when that exceeds cap, then tcap / max |u| when
    smaller); xn (3, n) = x + α D[:3] (only when finite)."""
    for k in range(sol.shape[0]):
        if not math.isfinite(sol[k]):
            return False, 1.0, 0.0
    n = x.shape[1]
    for i in range(6):
        for j in range(n):
            D[i, j] = 0.0
    dqmax = 0.0
    for k in range(idx6.shape[0]):
        q = idx6[k]
        v = sol[k]
        D[q // n, q % n] = v
        a = abs(v)
        if a > dqmax:
            dqmax = a
    wmax = 0.0
    umax = 0.0
    for j in range(n):
        w = math.sqrt(D[3, j] * D[3, j] + D[4, j] * D[4, j] + D[5, j] * D[5, j])
        if w > wmax:
            wmax = w
        for i in range(3):
            a = abs(D[i, j])
            if a > umax:
                umax = a
    alpha = 1.0
    if wmax > cap:
        alpha = cap / wmax
    if umax > tcap:
        b = tcap / umax
        if b < alpha:
            alpha = b
    for i in range(3):
        for j in range(n):
            xn[i, j] = x[i, j] + alpha * D[i, j]
    return True, alpha, dqmax


def _lu_factor_loop(J):  # pragma: no cover - compiled
    """LAPACK dgetrf on a Fortran-ordered copy of J (n, n): (finite, lu (n, n) F-ordered, piv (n,) int32
    0-based, info, singular, lo, hi) — ``finite``: every entry of J finite (else nothing is factorised);
    lo / hi the least / largest |U_ii| and ``singular`` = lo <= 1e-13 hi (False when a pivot is NaN:
    the comparisons of lu_dense's NumPy lines)."""
    n = J.shape[0]
    lu = np.empty((n, n)).T
    piv = np.zeros(n, np.int32)
    for i in range(n):
        for j in range(n):
            if not math.isfinite(J[i, j]):
                return False, lu, piv, 0, False, 0.0, 0.0
    for j in range(n):
        for i in range(n):
            lu[i, j] = J[i, j]
    dims = np.empty(3, np.int32)   # m, n, lda ... info
    dims[0] = n
    dims[1] = 0
    if n == 0:
        return True, lu, piv, 0, False, 0.0, 0.0
    _getrf(dims.ctypes, dims.ctypes, lu.ctypes, dims.ctypes, piv.ctypes, dims[1:].ctypes)
    info = int(dims[1])
    for i in range(n):
        piv[i] -= 1
    lo = abs(lu[0, 0])
    hi = lo
    nan = lo != lo
    for i in range(1, n):
        a = abs(lu[i, i])
        if a != a:
            nan = True
        elif a < lo:
            lo = a
        elif a > hi:
            hi = a
    return True, lu, piv, info, (not nan) and lo <= 1e-13 * hi, lo, hi


def _load_maxima_loop(loads):  # pragma: no cover - compiled
    """(max |p_f|, max |p_m|) of loads (6, n), NaN for both when any entry is NaN (0.0 for n = 0)."""
    n = loads.shape[1]
    pf = 0.0
    pm = 0.0
    nan = False
    for d in range(6):
        for k in range(n):
            a = abs(loads[d, k])
            if a != a:
                nan = True
            elif d < 3:
                if a > pf:
                    pf = a
            elif a > pm:
                pm = a
    if nan:
        return math.nan, math.nan
    return pf, pm


def _build():
    """The compiled loops; the LU factorisation calls the LAPACK routine of scipy's own LAPACK (the library
    behind ``scipy.linalg.get_lapack_funcs``, through ``scipy.linalg.cython_lapack``: the same code,
    the same bits) by a symbol name bound in this process, so the machine code stays cacheable."""
    import llvmlite.binding as llvm
    from numba import types
    from numba.extending import get_cython_function_address

    ip = types.CPointer(types.intc)
    dp = types.CPointer(types.float64)
    for name in ("dgetrf",):
        llvm.add_symbol("bendact_" + name, get_cython_function_address("scipy.linalg.cython_lapack", name))
    global _getrf   # (the compiled loop reads it as a global when it is compiled)
    _getrf = types.ExternalFunction("bendact_dgetrf", types.void(ip, ip, dp, ip, ip, ip))
    return SimpleNamespace(residual=njit(_residual_loop), increment=njit(_increment_loop),
                           lu_factor=njit(_lu_factor_loop), load_maxima=njit(_load_maxima_loop))


#: LAPACK's dgetrf as a numba external function (set by :func:`_build`)
_getrf = None


# ----------------------------------------------------------------------------- build
#: the namespace of compiled loops, or None (numba missing, ``BENDACT_NO_NUMBA=1``, or the build failed)
kernels = LazyKernel(_build)


# ----------------------------------------------------------------------------- entry points
def residual(loads, lam, f_int, held, idx6, Lc):
    """(num, r (6, n), r_f (nf,)): the out-of-balance forces r = λ p - f_int with the held DoFs
    (``held`` (6, n) bool) zeroed, their free entries r.flat[idx6] (node-major free-DoF order) and
    num = max(max |r_f|, max |r_m| / Lc) [N] (NaN when any entry is NaN; 0 without nodes).

    loads, f_int (6, n) [N, N m]; lam [-]; idx6 (nf,) int: flat indices of the free DoFs in (6, n)."""
    n = loads.shape[1]
    k = kernels()
    if k is not None:
        r = np.empty((6, n))
        rf = np.empty(idx6.shape[0])
        num = k.residual(np.ascontiguousarray(loads, dtype=float), float(lam),
                         np.ascontiguousarray(f_int, dtype=float), np.ascontiguousarray(held), idx6, float(Lc), r, rf)
        return num, r, rf
    r = lam * loads - f_int
    r[held] = 0.0
    if n:
        rl = np.abs(r).max(axis=1).tolist()
        num = max(rl[0], rl[1], rl[2], max(rl[3], rl[4], rl[5]) / Lc)
        if math.isnan(sum(rl)):   # (Python's max may skip a NaN: a non-finite residual stays NaN)
            num = math.nan
    else:
        num = 0.0
    return num, r, np.take(r, idx6)


def increment(sol, idx6, x, cap, tcap):
    """(finite, D (6, n), α, max |Δq|, x + α D[:3] (3, n)) of a solved increment ``sol`` (nf + m,)
    whose first nf entries are the free DoFs (flat indices ``idx6`` into (6, n)): D zero at the held
    DoFs, α = 1 reduced to cap / max |w_node| when that is exceeded (spins [rad]), then to
    tcap / max |u| [m] when smaller. Not finite: (False, None, 1.0, 0.0, None)."""
    n = x.shape[1]
    k = kernels() if n > 1 else None   # (one node: einsum sums a single column in another order)
    if k is not None:
        D = np.empty((6, n))
        xn = np.empty((3, n))
        ok, alpha, dqmax = k.increment(np.ascontiguousarray(sol, dtype=float), idx6,
                                       np.ascontiguousarray(x, dtype=float), float(cap), float(tcap), D, xn)
        return (True, D, alpha, dqmax, xn) if ok else (False, None, 1.0, 0.0, None)
    if not np.isfinite(sol).all():
        return False, None, 1.0, 0.0, None
    nf = idx6.shape[0]
    dq = sol[:nf]
    D = np.zeros((6, n))
    D.ravel()[idx6] = dq
    wmax = np.sqrt(np.einsum("in,in->n", D[3:], D[3:])).max(initial=0.0)
    umax = np.abs(D[:3]).max(initial=0.0)
    alpha = 1.0
    if wmax > cap:
        alpha = cap / wmax
    if umax > tcap:
        alpha = min(alpha, tcap / umax)
    return True, D, alpha, float(np.abs(dq).max(initial=0.0)), x + alpha * D[:3]


def load_maxima(loads):
    """(max |p_f|, max |p_m|) [N, N m] of nodal loads (6, n) float64 in one compiled pass, or None
    (numba missing or off, another dtype or shape: the caller's NumPy lines, :func:`.newton.load_maxima`)."""
    k = kernels()
    if k is None or type(loads) is not np.ndarray or loads.dtype != np.float64 or loads.ndim != 2 \
            or loads.shape[0] != 6:
        return None
    return k.load_maxima(loads)
