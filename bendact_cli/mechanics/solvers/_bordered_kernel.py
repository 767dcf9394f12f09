"""Compiled (numba) block elimination of a bordered Newton system on K's band LU (:mod:`.bordered`).

The bordered step ``[[K, S], [G, 0]] [dq; dmu] = [r; -c]`` of a path with m unknowns (a tied arch's
activation by jacks: nf ~ 100-400 free DoFs, m = 1-4) solved as ``bordered._block_elimination`` does
— the border equilibrated to K's size, K's band LU (LAPACK dgbtrf), K [y Z] = [r S] (dgbtrs), the
Schur complement H = G Z (m, m) by dgetrf, dmu = H⁻¹ (G y + c), dq = y - Z dmu, then one step of
iterative refinement on the whole bordered system with the same factors — in one compiled call: at
these sizes the NumPy version's ~40 small array operations and five LAPACK wrappers cost 3-5 times
the factorisation itself (a 102-DoF arch: ~140 µs against ~35 µs compiled, where the dense LU of the
whole bordered matrix costs ~100 µs).

The same tests as the NumPy version, in the same order, with the same outcomes: non-finite entries of
K (``NONFINITE``), K singular or nearly so — a band-LU pivot at most 1e-13 (the zero-pivot test) or
``ratio`` (``bordered.BLOCK_PIVOT_RATIO``) of the largest (``K_SINGULAR``: the caller factorises the
whole bordered matrix), a non-finite Schur complement (``NONFINITE``) and a zero pivot of the Schur
complement against the size of the products it is summed from, |G| |Z| (``SCHUR_SINGULAR``). The
LAPACK routines are scipy's own (``scipy.linalg.cython_lapack``: the library behind the NumPy
version's ``get_lapack_funcs`` wrappers, the same factors bit for bit); the small products (G Z, G y,
Z dmu, K dq, ...) are sequential loops where NumPy calls BLAS, so the two versions agree to round-off,
not bitwise (tests/unit/test_bordered_kernel.py). numba missing or ``BENDACT_NO_NUMBA=1``: the NumPy
version runs.

Also :func:`_band_factor_loop` (``banded.band_factor``'s gather, tests and dgbtrf in one call, bit for
bit) and :func:`_force_sensitivity_loop`: ∂f_int/∂μ of jack force unknowns (``stages._unknown_sensitivity``,
once per Newton iteration of an activation), the numbers of its NumPy lines bit for bit (chords,
unit vectors, the end forces' scatter summed in bincount's order), and :func:`_targets_loop`: the
values and gradients G of an activation's rise-to-span and (combined) perpendicularity targets at a
Newton iterate in one pass (``bordered.solve_path``'s ``target_error``), the numbers of the targets'
``value`` and of ``bordered._target_gradients`` bit for bit (the same scalar operations in the same
order; tests/unit/test_param_group_ramp.py).
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from bendact_cli.mechanics._compiled import LazyKernel, njit

#: outcomes of :func:`_block_solve_loop`
SOLVED, NONFINITE, K_SINGULAR, SCHUR_SINGULAR = 0, 1, 2, 3


def _block_solve_loop(vals, gather, src, dst, perm, identity, kl, ku, ldab,
                      S, G, r, c, ratio):  # pragma: no cover - compiled
    """(outcome, lo, hi, sol (nf + m,), Ss (nf, m), Gs (m, nf), cs (m,), alpha (m,)).

    K's structural entries: ``vals[src[k]]`` (``gather``: a flat dense K) or ``vals[k]`` (CSC data),
    at row src[k] // nf, column src[k] % nf, stored at dst[k] of the band buffer (ldab, nf) of P K Pᵀ
    (``perm`` new -> old, ``identity``: P = I). S (nf, m), G (m, nf), r (nf,), c (m,) as assembled;
    the equilibrated border Ss = S alpha, Gs = beta G, cs = beta c (alpha = kmax / max |S_k|, beta =
    kmax / max |G_k|, kmax = max |K|) is returned for the caller's whole-matrix fallback. lo, hi: the
    Schur complement's smallest pivot and max |G| |Z| (SCHUR_SINGULAR)."""
    nf = r.shape[0]
    m = c.shape[0]
    nnz = src.shape[0]
    sol = np.empty(nf + m)
    # ---- the border's equilibration (NaN-propagating maxima, as ndarray.max)
    kmax = 0.0
    for k in range(nnz):
        v = abs(vals[src[k]] if gather else vals[k])
        if v != v or v > kmax:
            kmax = v
            if v != v:
                break
    alpha = np.empty(m)
    beta = np.empty(m)
    for j in range(m):
        s = _abs_max(S[:, j])
        alpha[j] = kmax / (s if (s != s or s > 1e-300) else 1e-300)
        g = _abs_max(G[j, :])
        beta[j] = kmax / (g if (g != g or g > 1e-300) else 1e-300)
    Ss = np.empty((nf, m))
    Gs = np.empty((m, nf))
    cs = np.empty(m)
    for i in range(nf):
        for j in range(m):
            Ss[i, j] = S[i, j] * alpha[j]
    for j in range(m):
        for i in range(nf):
            Gs[j, i] = G[j, i] * beta[j]
        cs[j] = c[j] * beta[j]
    # ---- K's band LU (band_factor's tests)
    ab = np.zeros((nf, ldab))   # (the Fortran (ldab, nf) buffer, flat index dst = row + col ldab)
    ipiv = np.zeros(nf, np.int32)
    dims = np.empty(6, np.int32)   # n, kl, ku, ldab, info, nrhs
    if not _band_lu(vals, gather, src, dst, nf, kl, ku, ldab, ab, ipiv, dims):
        return NONFINITE, 0.0, 0.0, sol, Ss, Gs, cs, alpha
    lo, hi, nan = _pivot_range(ab, kl + ku, nf)
    if not nan and (lo <= 1e-13 * hi or lo <= ratio * hi):
        return K_SINGULAR, 0.0, 0.0, sol, Ss, Gs, cs, alpha
    # ---- K [y Z] = [r Ss] (columns in P's numbering)
    trans = np.empty(1, np.int8)
    trans[0] = 78   # 'N'
    B = np.empty((m + 1, nf))   # (Fortran (nf, m + 1))
    for i in range(nf):
        q = i if identity else perm[i]
        B[0, i] = r[q]
        for j in range(m):
            B[j + 1, i] = Ss[q, j]
    dims[5] = m + 1
    _gbtrs(trans.ctypes, dims[0:].ctypes, dims[1:].ctypes, dims[2:].ctypes, dims[5:].ctypes, ab.ctypes,
           dims[3:].ctypes, ipiv.ctypes, B.ctypes, dims[0:].ctypes, dims[4:].ctypes)
    y = np.empty(nf)
    Z = np.empty((nf, m))
    for i in range(nf):
        q = i if identity else perm[i]
        y[q] = B[0, i]
        for j in range(m):
            Z[q, j] = B[j + 1, i]
    # ---- the Schur complement H = Gs Z and its LU (pivots against max |Gs| |Z|)
    H = np.empty((m, m))       # (Fortran: H[b, a] is entry (a, b))
    hmax = 0.0
    finite = True
    for a in range(m):
        for b in range(m):
            h = 0.0
            w = 0.0
            for i in range(nf):
                h += Gs[a, i] * Z[i, b]
                w += abs(Gs[a, i]) * abs(Z[i, b])
            H[b, a] = h
            if not math.isfinite(h):
                finite = False
            if w != w or w > hmax:
                hmax = w
    if not finite:
        return NONFINITE, 0.0, 0.0, sol, Ss, Gs, cs, alpha
    hpiv = np.zeros(m, np.int32)
    hd = np.empty(4, np.int32)     # m, m (lda), info, nrhs
    hd[0] = m
    hd[1] = m
    hd[2] = 0
    hd[3] = 1
    _getrf(hd.ctypes, hd.ctypes, H.ctypes, hd[1:].ctypes, hpiv.ctypes, hd[2:].ctypes)
    hlo = abs(H[0, 0])
    for a in range(1, m):
        v = abs(H[a, a])
        if v != v or v < hlo:
            hlo = v
            if v != v:
                break
    if not hlo > 1e-13 * hmax:
        return SCHUR_SINGULAR, hlo, hmax, sol, Ss, Gs, cs, alpha
    # ---- dmu = H⁻¹ (Gs y + cs), dq = y - Z dmu
    dmu = np.empty(m)
    for a in range(m):
        s = 0.0
        for i in range(nf):
            s += Gs[a, i] * y[i]
        dmu[a] = s + cs[a]
    _getrs(trans.ctypes, hd.ctypes, hd[3:].ctypes, H.ctypes, hd[1:].ctypes, hpiv.ctypes, dmu.ctypes,
           hd[1:].ctypes, hd[2:].ctypes)
    dq = np.empty(nf)
    for i in range(nf):
        s = 0.0
        for j in range(m):
            s += Z[i, j] * dmu[j]
        dq[i] = y[i] - s
    # ---- one step of iterative refinement with the same factors (see bordered._block_elimination)
    kdq = np.zeros(nf)
    for k in range(nnz):
        q = src[k]
        kdq[q // nf] += (vals[q] if gather else vals[k]) * dq[q % nf]
    for i in range(nf):
        s = 0.0
        for j in range(m):
            s += Ss[i, j] * dmu[j]
        kdq[i] = r[i] - kdq[i] - s          # res_k
    for i in range(nf):
        B[0, i] = kdq[i if identity else perm[i]]
    dims[5] = 1
    _gbtrs(trans.ctypes, dims[0:].ctypes, dims[1:].ctypes, dims[2:].ctypes, dims[5:].ctypes, ab.ctypes,
           dims[3:].ctypes, ipiv.ctypes, B.ctypes, dims[0:].ctypes, dims[4:].ctypes)
    e = np.empty(nf)
    for i in range(nf):
        e[i if identity else perm[i]] = B[0, i]
    f = np.empty(m)
    for a in range(m):
        s = 0.0   # G dq
        t = 0.0   # G e
        for i in range(nf):
            s += Gs[a, i] * dq[i]
            t += Gs[a, i] * e[i]
        f[a] = t - (-cs[a] - s)             # G e - res_g
    _getrs(trans.ctypes, hd.ctypes, hd[3:].ctypes, H.ctypes, hd[1:].ctypes, hpiv.ctypes, f.ctypes,
           hd[1:].ctypes, hd[2:].ctypes)
    for i in range(nf):
        s = 0.0
        for j in range(m):
            s += Z[i, j] * f[j]
        sol[i] = dq[i] + (e[i] - s)
    for j in range(m):
        sol[nf + j] = (dmu[j] + f[j]) * alpha[j]
    return SOLVED, 0.0, 0.0, sol, Ss, Gs, cs, alpha


def _band_factor_loop(vals, gather, src, dst, nf, kl, ku, ldab):  # pragma: no cover - compiled
    """``banded.band_factor``'s gather, finiteness test, LAPACK dgbtrf and pivot extremes in one pass:
    (finite, lub (nf, ldab) — the C layout of LAPACK's Fortran (ldab, nf) —, piv (nf,) int32 0-based,
    lo, hi, nan) with lo / hi the least / largest |U_ii| and ``nan`` whether one is NaN (NumPy's min
    and max would be NaN). K's entries as in :func:`_block_solve_loop`."""
    ab = np.zeros((nf, ldab))
    ipiv = np.zeros(nf, np.int32)
    dims = np.empty(5, np.int32)   # n, kl, ku, ldab, info
    if not _band_lu(vals, gather, src, dst, nf, kl, ku, ldab, ab, ipiv, dims):
        return False, ab, ipiv, 0.0, 0.0, False
    for i in range(nf):
        ipiv[i] -= 1
    lo, hi, nan = _pivot_range(ab, kl + ku, nf)
    return True, ab, ipiv, lo, hi, nan


def _force_sensitivity_loop(x, nodes, w_all, gi_force, size):  # pragma: no cover - compiled
    """S (size,) of jack force unknowns (``stages._unknown_sensitivity``'s NumPy lines in one pass):
    the chords d = x[:, nodes[1]] - x[:, nodes[0]] (3, N), L = sqrt(d·d) (the squares summed from the
    first row on, as einsum does), e = d / L; end forces -w e and +w e in the order of
    ``f (2, 3, N).ravel()``, summed into S[gi_force] from 0 in that order (np.bincount's sums)."""
    N = nodes.shape[1]
    out = np.zeros(size)
    L = np.empty(N)
    for j in range(N):
        d0 = x[0, nodes[1, j]] - x[0, nodes[0, j]]
        d1 = x[1, nodes[1, j]] - x[1, nodes[0, j]]
        d2 = x[2, nodes[1, j]] - x[2, nodes[0, j]]
        L[j] = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    k = 0
    for sgn in range(2):
        for i in range(3):
            for j in range(N):
                e = (x[i, nodes[1, j]] - x[i, nodes[0, j]]) / L[j]
                w = -w_all[j] if sgn == 0 else w_all[j]
                out[gi_force[k]] += w * e
                k += 1
    return out


#: kinds of the targets of :func:`_targets_loop`
RISE_TO_SPAN, PERPENDICULAR, COMBINATION = 0, 1, 2


def _abs_max(v):  # pragma: no cover - compiled (inlined by the callers)
    """max |v_i| of a 1-D view, 0 when empty, NaN as soon as one is NaN (ndarray.max's propagation)."""
    s = 0.0
    for i in range(v.shape[0]):
        a = abs(v[i])
        if a != a or a > s:
            s = a
            if a != a:
                break
    return s


def _band_lu(vals, gather, src, dst, nf, kl, ku, ldab, ab, ipiv, dims):  # pragma: no cover - compiled (inlined)
    """K's entries (``vals[src]`` if ``gather`` else ``vals``) into the band buffer ab (nf, ldab) at the
    flat places ``dst``, then LAPACK dgbtrf in place (pivots into ipiv (nf,) int32, 1-based; dims (>= 5,)
    int32 scratch: n, kl, ku, ldab, info); False (nothing factorised) at the first non-finite entry."""
    abf = ab.reshape(nf * ldab)
    for k in range(src.shape[0]):
        v = vals[src[k]] if gather else vals[k]
        if not math.isfinite(v):
            return False
        abf[dst[k]] = v
    dims[0] = nf
    dims[1] = kl
    dims[2] = ku
    dims[3] = ldab
    dims[4] = 0
    _gbtrf(dims[0:].ctypes, dims[0:].ctypes, dims[1:].ctypes, dims[2:].ctypes, ab.ctypes, dims[3:].ctypes,
           ipiv.ctypes, dims[4:].ctypes)
    return True


def _pivot_range(ab, drow, nf):  # pragma: no cover - compiled (inlined by the callers)
    """(lo, hi, nan) of the band LU's pivots |U_ii| (row ``drow`` of ab, nf of them): the smallest, the
    largest and whether one is NaN (band_factor's np.min / np.max, with NaN flagged instead of spread)."""
    lo = abs(ab[0, drow])
    hi = lo
    nan = lo != lo
    for i in range(1, nf):
        a = abs(ab[i, drow])
        if a != a:
            nan = True
        elif a < lo:
            lo = a
        elif a > hi:
            hi = a
    return lo, hi, nan


def _add_entry(idx, acc, cnt, i, v, sign):  # pragma: no cover - compiled (inlined by the caller's loop)
    """acc[i] (+/-)= v in the few (flat index, value) pairs idx[:cnt], acc[:cnt] (a new index starts
    from 0.0: the dict ``acc.get(i, 0.0) + v`` of ``bordered._scalar_entries``). Returns the new count."""
    for j in range(cnt):
        if idx[j] == i:
            acc[j] = acc[j] + v if sign > 0 else acc[j] - v
            return cnt
    idx[cnt] = i
    acc[cnt] = 0.0 + v if sign > 0 else 0.0 - v
    return cnt + 1


def _targets_loop(x, F, kind, ipar, fpar, tstart, tint, tw, free_pos, nf):  # pragma: no cover - compiled
    """(values (m,), Gt (nf, m)) of rise-to-span, perpendicularity and combined perpendicularity
    targets at (x (3, n), F (3, 3, n)): the numbers of their ``value`` and of
    ``bordered._target_gradients`` (``_scalar_entries``: the entries summed from 0 in the same order,
    the same scalar operations) in one pass.

    kind (m,): RISE_TO_SPAN (ipar[k] = a, b, crown; fpar[k] = span axis, up), PERPENDICULAR or
    COMBINATION (terms tstart[k]:tstart[k + 1] of tint (T, 3) = rod node, tip, director and weights tw
    (T,); a PERPENDICULAR has one term of weight 1.0 and its value unweighted). free_pos (6 n,): the
    free-DoF index of each flat (6, n) DoF, -1 where held."""
    n = x.shape[1]
    m = kind.shape[0]
    vals = np.empty(m)
    Gt = np.zeros((nf, m))
    size = 9 * (tint.shape[0] + 1)
    idx = np.empty(size, np.int64)
    acc = np.empty(size)
    for k in range(m):
        cnt = 0
        if kind[k] == RISE_TO_SPAN:
            a, b, cr = ipar[k, 0], ipar[k, 1], ipar[k, 2]
            e0, e1, e2, u0, u1, u2 = fpar[k, 0], fpar[k, 1], fpar[k, 2], fpar[k, 3], fpar[k, 4], fpar[k, 5]
            span = (x[0, b] - x[0, a]) * e0 + (x[1, b] - x[1, a]) * e1 + (x[2, b] - x[2, a]) * e2
            rise = ((x[0, cr] - 0.5 * (x[0, a] + x[0, b])) * u0 + (x[1, cr] - 0.5 * (x[1, a] + x[1, b])) * u1
                    + (x[2, cr] - 0.5 * (x[2, a] + x[2, b])) * u2)
            c = rise / span
            vals[k] = c
            cnt = _add_entry(idx, acc, cnt, cr, u0 / span, 1)
            cnt = _add_entry(idx, acc, cnt, n + cr, u1 / span, 1)
            cnt = _add_entry(idx, acc, cnt, 2 * n + cr, u2 / span, 1)
            cnt = _add_entry(idx, acc, cnt, a, -0.5 * u0 / span + c * e0 / span, 1)
            cnt = _add_entry(idx, acc, cnt, n + a, -0.5 * u1 / span + c * e1 / span, 1)
            cnt = _add_entry(idx, acc, cnt, 2 * n + a, -0.5 * u2 / span + c * e2 / span, 1)
            cnt = _add_entry(idx, acc, cnt, b, -0.5 * u0 / span - c * e0 / span, 1)
            cnt = _add_entry(idx, acc, cnt, n + b, -0.5 * u1 / span - c * e1 / span, 1)
            cnt = _add_entry(idx, acc, cnt, 2 * n + b, -0.5 * u2 / span - c * e2 / span, 1)
        else:
            s = 0.0
            for q in range(tstart[k], tstart[k + 1]):
                rod, tip, dr = tint[q, 0], tint[q, 1], tint[q, 2]
                w = tw[q]
                a0, a1, a2 = F[0, dr, rod], F[1, dr, rod], F[2, dr, rod]
                d0 = x[0, tip] - x[0, rod]
                d1 = x[1, tip] - x[1, rod]
                d2 = x[2, tip] - x[2, rod]
                v = (d0 * a0 + d1 * a1 + d2 * a2) / math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                if kind[k] == PERPENDICULAR:
                    s = v
                else:
                    s = s + w * v
                ell = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                f0, f1, f2 = d0 / ell, d1 / ell, d2 / ell
                ea = f0 * a0 + f1 * a1 + f2 * a2
                g0 = w * ((a0 - f0 * ea) / ell)
                g1 = w * ((a1 - f1 * ea) / ell)
                g2 = w * ((a2 - f2 * ea) / ell)
                cnt = _add_entry(idx, acc, cnt, tip, g0, 1)
                cnt = _add_entry(idx, acc, cnt, n + tip, g1, 1)
                cnt = _add_entry(idx, acc, cnt, 2 * n + tip, g2, 1)
                cnt = _add_entry(idx, acc, cnt, rod, g0, -1)
                cnt = _add_entry(idx, acc, cnt, n + rod, g1, -1)
                cnt = _add_entry(idx, acc, cnt, 2 * n + rod, g2, -1)
                cnt = _add_entry(idx, acc, cnt, 3 * n + rod, w * (a1 * f2 - a2 * f1), 1)
                cnt = _add_entry(idx, acc, cnt, 4 * n + rod, w * (a2 * f0 - a0 * f2), 1)
                cnt = _add_entry(idx, acc, cnt, 5 * n + rod, w * (a0 * f1 - a1 * f0), 1)
            vals[k] = s
        for j in range(cnt):
            p = free_pos[idx[j]]
            if p >= 0:
                Gt[p, k] = acc[j]
    return vals, Gt


def _build():
    """The compiled loop; LAPACK's dgbtrf / dgbtrs / dgetrf / dgetrs of scipy's own LAPACK (through
    ``scipy.linalg.cython_lapack``, bound by symbol names in this process: the machine code stays
    cacheable), as ``_newton_kernel`` binds dgetrf."""
    import llvmlite.binding as llvm
    from numba import types
    from numba.extending import get_cython_function_address

    ip = types.CPointer(types.intc)
    dp = types.CPointer(types.float64)
    cp = types.CPointer(types.int8)
    for name in ("dgbtrf", "dgbtrs", "dgetrf", "dgetrs"):
        llvm.add_symbol("bendact_bk_" + name, get_cython_function_address("scipy.linalg.cython_lapack", name))
    global _gbtrf, _gbtrs, _getrf, _getrs   # (read as globals when the loop is compiled)
    _gbtrf = types.ExternalFunction("bendact_bk_dgbtrf", types.void(ip, ip, ip, ip, dp, ip, ip, ip))
    _gbtrs = types.ExternalFunction("bendact_bk_dgbtrs", types.void(cp, ip, ip, ip, ip, dp, ip, ip, dp, ip, ip))
    _getrf = types.ExternalFunction("bendact_bk_dgetrf", types.void(ip, ip, dp, ip, ip, ip))
    _getrs = types.ExternalFunction("bendact_bk_dgetrs", types.void(cp, ip, ip, dp, ip, ip, dp, ip, ip))
    global _add_entry, _pivot_range, _abs_max, _band_lu   # (compiled helpers, read as globals by the loops)
    _add_entry = njit(_add_entry_py)
    _band_lu = njit(_band_lu_py)
    _pivot_range = njit(_pivot_range_py)
    _abs_max = njit(_abs_max_py)
    return SimpleNamespace(block_solve=njit(_block_solve_loop), force_sensitivity=njit(_force_sensitivity_loop),
                           band_factor=njit(_band_factor_loop), targets=njit(_targets_loop))


_gbtrf = _gbtrs = _getrf = _getrs = None
_add_entry_py = _add_entry   # (the Python function; ``_add_entry`` becomes its compiled twin in _build)
_pivot_range_py = _pivot_range
_band_lu_py = _band_lu
_abs_max_py = _abs_max

#: the compiled loop, or None (numba missing, ``BENDACT_NO_NUMBA=1``, or the build failed)
kernels = LazyKernel(_build)
