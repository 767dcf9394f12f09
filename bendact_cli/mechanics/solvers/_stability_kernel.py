"""Compiled (numba) passes of the stability watch (:mod:`.stability`, ``bordered.solve_path``).

* ``ldlt`` — the dense inertia count's factorisation in one call: the lower triangle of the symmetric
  part K + Kᵀ (or of K itself) written straight into a Fortran-ordered workspace, the fill estimate
  that picks the unblocked or blocked Bunch-Kaufman (``stability._sytrf_lwork``'s rows and threshold),
  LAPACK ``dsytrf`` of scipy's own LAPACK (the library behind ``scipy.linalg.lapack.dsytrf``, reached
  through ``scipy.linalg.cython_lapack``: the same code on the same numbers with the same workspace
  size, so the same pivots to the bit) and the stable-case test on D (1x1 pivots only, least and
  largest diagonal pivot). At the 50-120 DoFs of a rod the f2py wrapper, the K + Kᵀ temporary, the
  fill estimate's slicing and the NumPy tests around the factorisation cost as much as it does.
* ``leaps`` — the trust-region test of a watched step's first correction (``stability.leaps``): the
  largest nodal spin and translation norms, each summed from the first row on as
  ``np.einsum("in,in->n", D, D)`` sums them (numba compiles without fast-math: no fused multiply-adds),
  so the same two numbers and the same decision.

Used only when numba is installed and ``BENDACT_NO_NUMBA`` is not 1; :mod:`.stability` keeps the
NumPy / f2py twins as the reference and the fallback (tests/unit/test_stability_count.py compares
both, pivot for pivot). ``cache=True`` keeps the machine code in ``__pycache__`` (nothing here calls
a compiled function of another file).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from bendact_cli.mechanics._compiled import LazyKernel, njit


# ----------------------------------------------------------------------------- loops (compiled)
def _ldlt_loop(K, symmetrize, lw, fill, a, ipiv):  # pragma: no cover - compiled
    """Bunch-Kaufman LDLᵀ of the lower triangle of Ks = K + Kᵀ (``symmetrize``) or K, (n, n) any
    layout, into ``a`` (n, n) C-ordered, read by LAPACK as the Fortran array aᵀ (A(i, j) = a[j, i]:
    the strict upper triangle of A is left as it was, LAPACK's lower-storage code never reads it) and
    ``ipiv`` (n,) int32 (LAPACK's 1-based pivot indices). The workspace: n (the unblocked dsytf2) when
    ``lw`` >= n² or when the rows 0, s, 2s, ... (s = max(n // 16, 1)) of Ks hold at most ``fill`` x
    their size of nonzeros, else ``lw`` (the blocked code). Returns (info, one_by_one, finite, lo, hi,
    lwork): every pivot 1x1, no diagonal pivot NaN, the least and the largest diagonal pivot, the
    workspace size given to dsytrf."""
    n = K.shape[0]
    for j in range(n):
        for i in range(j, n):
            if symmetrize:
                a[j, i] = K[i, j] + K[j, i]
            else:
                a[j, i] = K[i, j]
    lwork = lw
    if lw >= n * n:
        lwork = n
    else:
        step = max(n // 16, 1)
        nnz = 0
        rows = 0
        for r in range(0, n, step):
            rows += 1
            for j in range(n):
                v = K[r, j] + K[j, r] if symmetrize else K[r, j]
                if v != 0.0:   # (NaN counts as nonzero, as np.count_nonzero counts it)
                    nnz += 1
        if nnz <= fill * (rows * n):
            lwork = n
    work = np.empty(max(lwork, 1))
    dims = np.empty(4, np.int32)   # n = lda, lwork, info
    dims[0] = n
    dims[1] = lwork
    dims[2] = 0
    uplo = np.empty(1, np.int8)
    uplo[0] = 76   # "L"
    _sytrf(uplo.ctypes, dims.ctypes, a.ctypes, dims.ctypes, ipiv.ctypes, work.ctypes, dims[1:].ctypes,
           dims[2:].ctypes)
    info = int(dims[2])
    one_by_one = True
    for k in range(n):
        if ipiv[k] <= 0:
            one_by_one = False
            break
    lo = a[0, 0]
    hi = lo
    finite = lo == lo
    for k in range(1, n):
        d = a[k, k]
        if d != d:
            finite = False
        elif d < lo:
            lo = d
        elif d > hi:
            hi = d
    return info, one_by_one, finite, lo, hi, lwork


def _leaps_loop(D, rot_cap, trans_cap):  # pragma: no cover - compiled
    """(largest spin norm, largest translation norm, spin > rot_cap or translation > trans_cap) of the
    nodal increment D (6, n) (0.0 each without nodes, NaN when a norm is NaN)."""
    n = D.shape[1]
    wmax = 0.0
    umax = 0.0
    nan_w = False
    nan_u = False
    for j in range(n):
        w = math.sqrt(D[3, j] * D[3, j] + D[4, j] * D[4, j] + D[5, j] * D[5, j])
        u = math.sqrt(D[0, j] * D[0, j] + D[1, j] * D[1, j] + D[2, j] * D[2, j])
        if w != w:
            nan_w = True
        elif w > wmax:
            wmax = w
        if u != u:
            nan_u = True
        elif u > umax:
            umax = u
    if nan_w:   # (NumPy's max propagates a NaN: the comparisons below are then False)
        wmax = math.nan
    if nan_u:
        umax = math.nan
    return wmax, umax, (wmax > rot_cap) or (umax > trans_cap)


def _build():
    """The compiled passes; dsytrf bound by a symbol name in this process (the machine code stays
    cacheable), from scipy's cython_lapack."""
    import llvmlite.binding as llvm
    from numba import types
    from numba.extending import get_cython_function_address

    ip = types.CPointer(types.intc)
    dp = types.CPointer(types.float64)
    cp = types.CPointer(types.int8)
    llvm.add_symbol("bendact_dsytrf", get_cython_function_address("scipy.linalg.cython_lapack", "dsytrf"))
    global _sytrf   # (the compiled loop reads it as a global when it is compiled)
    _sytrf = types.ExternalFunction("bendact_dsytrf", types.void(cp, ip, dp, ip, ip, dp, ip, ip))
    return SimpleNamespace(ldlt=njit(_ldlt_loop), leaps=njit(_leaps_loop))


#: LAPACK's dsytrf as a numba external function (set by :func:`_build`)
_sytrf = None

#: the namespace of compiled passes, or None (numba missing, ``BENDACT_NO_NUMBA=1``, or the build failed)
kernels = LazyKernel(_build)
