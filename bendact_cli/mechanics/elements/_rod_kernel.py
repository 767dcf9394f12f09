"""Compiled (numba) element loop of the Reissner-Simo rod: end forces and consistent tangent.

The same formulas as :meth:`BeamGEM.end_forces` / :meth:`BeamGEM.tangent` (which stay the NumPy
reference and the fallback), written as one loop over elements with scalar 3x3 algebra: on the
small models of the optimiser (tens of elements) the NumPy version is bound by the per-call overhead
of ~100 array operations, not by arithmetic; the loop does the residual and the tangent of 40
elements in microseconds.

Optional: used when ``numba`` imports (extra ``fast``) and the environment variable
``BENDACT_NO_NUMBA`` is not ``1``. numba is imported lazily, on the first kernel call, so the CLI
start-up does not pay its import; ``cache=True`` keeps the machine code in ``__pycache__`` so only
the first process on a machine pays the compilation (see benchmarks/RESULTS.md, "rod kernel").
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from bendact_cli.mechanics._compiled import LazyKernel, njit


def _loop(xa, xb, Ra, Rb, L0, K0, G0, CG, CK, want_tangent, f, K, want_strains, S, Rro, memo, memo_mode):  # pragma: no cover
    """f (12, m) and, when ``want_tangent``, K (12, 12, m) for the elements (entity axis last); when
    ``want_strains`` also the midpoint strains S (6, m) = (Γd, Kd) and frames Rro (3, 3, m) = Λr (the
    values of :meth:`BeamGEM._strains`, for the section resultants of post-processing).

    ``memo`` (18 m,) and ``memo_mode``: 0 unused; 1 the force part's Λr, Θ, n, m of each element are
    written to it; 2 they are read from it instead of computed (a tangent at the state of the forces
    computed last, :func:`_assemble`; f and the strains are then not written)."""
    m = xa.shape[1]
    # the 3x3 and 3-vector scratch as views of two buffers (two allocations per call, not 24)
    W = np.empty((17, 3, 3))
    V = np.empty((7, 3))
    R = W[0]
    H = W[1]
    Rr = W[2]
    Ji = W[3]
    T = W[4]
    JRt = W[5]      # J⁻¹ Λiᵀ
    TJ = W[6]
    P = W[7]
    IP = W[8]
    Cn = W[9]
    Cm = W[10]
    D = W[11]
    G = W[12]
    Nh = W[13]
    Mh = W[14]
    A = W[15]
    B = W[16]
    N0 = V[0]
    M0 = V[1]
    th = V[2]
    d = V[3]
    nv = V[4]
    mv = V[5]
    gam = V[6]
    q = np.empty(4)
    # the quaternion branch is chosen for the whole batch, as rotations._quaternion_fast does (the
    # trace formula only when every trace is positive), so the forces repeat the NumPy arithmetic
    # operation for operation (a stress-free reference built by NumPy gives exactly zero here too)
    all_positive = True
    for e in range(m if memo_mode != 2 else 0):
        tr = 0.0
        for i in range(3):
            s = 0.0
            for k in range(3):
                s += Ra[k, i, e] * Rb[k, i, e]
            tr = s if i == 0 else tr + s
        if not tr > 0.0:
            all_positive = False
            break
    for e in range(m):
        if memo_mode == 2:
            # the force part's results at this state, kept by an earlier call (the same bits)
            for i in range(3):
                for j in range(3):
                    Rr[i, j] = memo[18 * e + 3 * i + j]
                th[i] = memo[18 * e + 9 + i]
                nv[i] = memo[18 * e + 12 + i]
                mv[i] = memo[18 * e + 15 + i]
                d[i] = xb[i, e] - xa[i, e]
            L = L0[e]
        else:
            # relative rotation Λiᵀ Λj (eq. 30)
            for i in range(3):
                for j in range(3):
                    s = 0.0
                    for k in range(3):
                        s += Ra[k, i, e] * Rb[k, j, e]
                    R[i, j] = s
            # quaternion (w >= 0): trace branch when safe, else Shepperd's largest pivot
            tr = R[0, 0] + R[1, 1] + R[2, 2]
            if all_positive:
                q[0] = 1.0 + tr
                q[1] = R[2, 1] - R[1, 2]
                q[2] = R[0, 2] - R[2, 0]
                q[3] = R[1, 0] - R[0, 1]
            else:
                piv = 0
                best = tr
                for k in range(3):
                    if R[k, k] > best:
                        best = R[k, k]
                        piv = k + 1
                if piv == 0:
                    q[0] = 1.0 + tr
                    q[1] = R[2, 1] - R[1, 2]
                    q[2] = R[0, 2] - R[2, 0]
                    q[3] = R[1, 0] - R[0, 1]
                elif piv == 1:
                    q[0] = R[2, 1] - R[1, 2]
                    q[1] = 1.0 + 2.0 * R[0, 0] - tr
                    q[2] = R[0, 1] + R[1, 0]
                    q[3] = R[0, 2] + R[2, 0]
                elif piv == 2:
                    q[0] = R[0, 2] - R[2, 0]
                    q[1] = R[0, 1] + R[1, 0]
                    q[2] = 1.0 + 2.0 * R[1, 1] - tr
                    q[3] = R[1, 2] + R[2, 1]
                else:
                    q[0] = R[1, 0] - R[0, 1]
                    q[1] = R[0, 2] + R[2, 0]
                    q[2] = R[1, 2] + R[2, 1]
                    q[3] = 1.0 + 2.0 * R[2, 2] - tr
            qn = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
            for k in range(4):
                q[k] /= qn
            if q[0] < 0.0:
                for k in range(4):
                    q[k] = -q[k]
            w = q[0]
            s = math.sqrt(q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
            if s < 1e-6:
                fq = (2.0 / w) * (1.0 - s * s / (3.0 * w * w))
            else:
                fq = 2.0 * math.atan2(s, w) / s
            for k in range(3):
                th[k] = fq * q[k + 1]
            # half rotation exp(Θ/2): the normalised (q + 1) (eq. 31)
            hw, hx, hy, hz = q[0] + 1.0, q[1], q[2], q[3]
            hn = math.sqrt(hw * hw + hx * hx + hy * hy + hz * hz)
            hw /= hn
            hx /= hn
            hy /= hn
            hz /= hn
            H[0, 0] = 1 - 2 * (hy * hy + hz * hz)
            H[0, 1] = 2 * (hx * hy - hw * hz)
            H[0, 2] = 2 * (hx * hz + hw * hy)
            H[1, 0] = 2 * (hx * hy + hw * hz)
            H[1, 1] = 1 - 2 * (hx * hx + hz * hz)
            H[1, 2] = 2 * (hy * hz - hw * hx)
            H[2, 0] = 2 * (hx * hz - hw * hy)
            H[2, 1] = 2 * (hy * hz + hw * hx)
            H[2, 2] = 1 - 2 * (hx * hx + hy * hy)
            for i in range(3):
                for j in range(3):
                    Rr[i, j] = Ra[i, 0, e] * H[0, j] + Ra[i, 1, e] * H[1, j] + Ra[i, 2, e] * H[2, j]
            L = L0[e]
            for i in range(3):
                d[i] = xb[i, e] - xa[i, e]
            # strains (eqs. 36, 38), resultants n = Λr C_Γ Γd, m = Λr C_K Kd
            for i in range(3):
                gam[i] = (Rr[0, i] * d[0] + Rr[1, i] * d[1] + Rr[2, i] * d[2]) / L - G0[i, e]
                N0[i] = CG[i, e] * gam[i]
                M0[i] = CK[i, e] * (th[i] / L - K0[i, e])
            for i in range(3):
                nv[i] = Rr[i, 0] * N0[0] + Rr[i, 1] * N0[1] + Rr[i, 2] * N0[2]
                mv[i] = Rr[i, 0] * M0[0] + Rr[i, 1] * M0[1] + Rr[i, 2] * M0[2]
            h0 = 0.5 * (nv[1] * d[2] - nv[2] * d[1])
            h1 = 0.5 * (nv[2] * d[0] - nv[0] * d[2])
            h2 = 0.5 * (nv[0] * d[1] - nv[1] * d[0])
            f[0, e], f[1, e], f[2, e] = -nv[0], -nv[1], -nv[2]
            f[3, e], f[4, e], f[5, e] = h0 - mv[0], h1 - mv[1], h2 - mv[2]
            f[6, e], f[7, e], f[8, e] = nv[0], nv[1], nv[2]
            f[9, e], f[10, e], f[11, e] = h0 + mv[0], h1 + mv[1], h2 + mv[2]
            if want_strains:
                for i in range(3):
                    S[i, e] = gam[i]
                    S[3 + i, e] = th[i] / L - K0[i, e]
                    for j in range(3):
                        Rro[i, j, e] = Rr[i, j]
            if memo_mode == 1:
                for i in range(3):
                    for j in range(3):
                        memo[18 * e + 3 * i + j] = Rr[i, j]
                    memo[18 * e + 9 + i] = th[i]
                    memo[18 * e + 12 + i] = nv[i]
                    memo[18 * e + 15 + i] = mv[i]
        if not want_tangent:
            continue
        # Θ recovered from Kd as the NumPy tangent does
        for i in range(3):
            th[i] = ((th[i] / L - K0[i, e]) + K0[i, e]) * L
        t2 = th[0] * th[0] + th[1] * th[1] + th[2] * th[2]
        t = math.sqrt(t2)
        # J⁻¹(Θ) = 1 - Θ^/2 + dc Θ^²
        if t < 0.1:
            dc = 1.0 / 12.0 + t2 * (1.0 / 720.0 + t2 * (1.0 / 30240.0 + t2 / 1209600.0))
        else:
            hf = 0.5 * t
            dc = (1.0 - hf * math.cos(hf) / math.sin(hf)) / t2
        # T(Θ/2) = 1 + b v^ + c v^² with v = Θ/2
        v0, v1, v2 = 0.5 * th[0], 0.5 * th[1], 0.5 * th[2]
        u2 = v0 * v0 + v1 * v1 + v2 * v2
        u = math.sqrt(u2)
        if u < 1e-4:
            bc = 0.5 - u2 / 24.0
        else:
            sh = math.sin(0.5 * u) / u
            bc = 2.0 * sh * sh
        if u < 0.1:
            cc = 1.0 / 6.0 + u2 * (-1.0 / 120.0 + u2 * (1.0 / 5040.0 + u2 * (-1.0 / 362880.0 + u2 / 39916800.0)))
        else:
            cc = (u - math.sin(u)) / (u * u * u)
        # V^² = v vᵀ - |v|² 1
        for i in range(3):
            for j in range(3):
                dij = 1.0 if i == j else 0.0
                Ji[i, j] = dij + dc * (th[i] * th[j] - t2 * dij)
                T[i, j] = dij
        Ji[0, 1] += 0.5 * th[2]
        Ji[0, 2] -= 0.5 * th[1]
        Ji[1, 0] -= 0.5 * th[2]
        Ji[1, 2] += 0.5 * th[0]
        Ji[2, 0] += 0.5 * th[1]
        Ji[2, 1] -= 0.5 * th[0]
        d[0], d[1], d[2] = v0, v1, v2          # d reused as scratch for v, restored below
        for i in range(3):
            for j in range(3):
                dij = 1.0 if i == j else 0.0
                T[i, j] += cc * (d[i] * d[j] - u2 * dij)
        for i in range(3):
            d[i] = xb[i, e] - xa[i, e]
        T[0, 1] -= bc * v2
        T[0, 2] += bc * v1
        T[1, 0] += bc * v2
        T[1, 2] -= bc * v0
        T[2, 0] -= bc * v1
        T[2, 1] += bc * v0
        for i in range(3):
            for j in range(3):
                JRt[i, j] = Ji[i, 0] * Ra[j, 0, e] + Ji[i, 1] * Ra[j, 1, e] + Ji[i, 2] * Ra[j, 2, e]
        for i in range(3):
            for j in range(3):
                TJ[i, j] = T[i, 0] * JRt[0, j] + T[i, 1] * JRt[1, j] + T[i, 2] * JRt[2, j]
        for i in range(3):
            for j in range(3):
                P[i, j] = 0.5 * (Ra[i, 0, e] * TJ[0, j] + Ra[i, 1, e] * TJ[1, j] + Ra[i, 2, e] * TJ[2, j])
                IP[i, j] = (1.0 if i == j else 0.0) - P[i, j]
        c0, c1, c2 = CG[0, e] / L, CG[1, e] / L, CG[2, e] / L
        k0, k1, k2 = CK[0, e] / L, CK[1, e] / L, CK[2, e] / L
        for i in range(3):
            for j in range(3):
                Cn[i, j] = Rr[i, 0] * c0 * Rr[j, 0] + Rr[i, 1] * c1 * Rr[j, 1] + Rr[i, 2] * c2 * Rr[j, 2]
                Cm[i, j] = Rr[i, 0] * k0 * JRt[0, j] + Rr[i, 1] * k1 * JRt[1, j] + Rr[i, 2] * k2 * JRt[2, j]
        D[0, 0], D[0, 1], D[0, 2] = 0.0, -d[2], d[1]
        D[1, 0], D[1, 1], D[1, 2] = d[2], 0.0, -d[0]
        D[2, 0], D[2, 1], D[2, 2] = -d[1], d[0], 0.0
        Nh[0, 0], Nh[0, 1], Nh[0, 2] = 0.0, -nv[2], nv[1]
        Nh[1, 0], Nh[1, 1], Nh[1, 2] = nv[2], 0.0, -nv[0]
        Nh[2, 0], Nh[2, 1], Nh[2, 2] = -nv[1], nv[0], 0.0
        Mh[0, 0], Mh[0, 1], Mh[0, 2] = 0.0, -mv[2], mv[1]
        Mh[1, 0], Mh[1, 1], Mh[1, 2] = mv[2], 0.0, -mv[0]
        Mh[2, 0], Mh[2, 1], Mh[2, 2] = -mv[1], mv[0], 0.0
        # G = Cn D - n^  (∂n/∂ωr)
        for i in range(3):
            for j in range(3):
                G[i, j] = Cn[i, 0] * D[0, j] + Cn[i, 1] * D[1, j] + Cn[i, 2] * D[2, j] - Nh[i, j]
        for i in range(3):
            for j in range(3):
                cn = Cn[i, j]
                K[i, j, e] = cn
                K[6 + i, j, e] = -cn
                K[i, 6 + j, e] = -cn
                K[6 + i, 6 + j, e] = cn
                # dh_ui = ½ (D Cn - n^) ; dh_uj = -dh_ui
                dh = 0.5 * (D[i, 0] * Cn[0, j] + D[i, 1] * Cn[1, j] + D[i, 2] * Cn[2, j] - Nh[i, j])
                K[3 + i, j, e] = dh
                K[9 + i, j, e] = dh
                K[3 + i, 6 + j, e] = -dh
                K[9 + i, 6 + j, e] = -dh
                # dn_w = G IP, G P
                A[i, j] = G[i, 0] * IP[0, j] + G[i, 1] * IP[1, j] + G[i, 2] * IP[2, j]
                B[i, j] = G[i, 0] * P[0, j] + G[i, 1] * P[1, j] + G[i, 2] * P[2, j]
        for i in range(3):
            for j in range(3):
                a = A[i, j]
                b = B[i, j]
                K[i, 3 + j, e] = -a
                K[6 + i, 3 + j, e] = a
                K[i, 9 + j, e] = -b
                K[6 + i, 9 + j, e] = b
                dhwi = -0.5 * (D[i, 0] * A[0, j] + D[i, 1] * A[1, j] + D[i, 2] * A[2, j])
                dhwj = -0.5 * (D[i, 0] * B[0, j] + D[i, 1] * B[1, j] + D[i, 2] * B[2, j])
                mip = Mh[i, 0] * IP[0, j] + Mh[i, 1] * IP[1, j] + Mh[i, 2] * IP[2, j]
                mp = Mh[i, 0] * P[0, j] + Mh[i, 1] * P[1, j] + Mh[i, 2] * P[2, j]
                dmwi = -mip - Cm[i, j]
                dmwj = -mp + Cm[i, j]
                K[3 + i, 3 + j, e] = dhwi - dmwi
                K[9 + i, 3 + j, e] = dhwi + dmwi
                K[3 + i, 9 + j, e] = dhwj - dmwj
                K[9 + i, 9 + j, e] = dhwj + dmwj


def _scatter_forces(idx, f, total, peak, translations_only):  # pragma: no cover - compiled
    """total[idx] += f entry by entry, rows then elements (np.bincount's order over the ravelled
    (12, m) arrays, bitwise) and peak (4,) <- the running max |.| of the row triples f_i, m_i, f_j,
    m_j (NaN once an entry is NaN, as np.max): ``_kinematics_kernel._scatter_loop`` repeated here
    because numba's disk cache does not see changes in another file's functions.
    ``translations_only``: the moment rows are exact zeros (axial elements) and are skipped (±0
    added to a sum that started at +0, or compared with a peak >= 0, changes no bit)."""
    for c in range(4):
        if translations_only and c % 2 == 1:
            continue
        mx = peak[c]
        nan = mx != mx
        for r in range(3 * c, 3 * c + 3):
            for e in range(f.shape[1]):
                v = f[r, e]
                total[idx[r, e]] += v
                a = abs(v)
                if a != a:
                    nan = True
                elif a > mx:
                    mx = a
        peak[c] = math.nan if nan else mx


def _scatter_tangent(pairs, kpos, K, out, translations_only):  # pragma: no cover - compiled
    """out[kpos[k, e]] += K[i, j, e] for the entry pairs (i, j) = divmod(pairs[k], 12) (increasing)
    and the elements e, where kpos >= 0: the order of the entries ``assemble_tangent``'s NumPy path
    hands to np.bincount ((i, j, e)), so every sum is the same bits. The pairs whose entries are
    all dropped (held DoFs) are not listed; ``translations_only`` skips the pairs of rotation rows or
    columns (exact zeros of axial elements: adding ±0 to a sum that started at +0 changes no bit)."""
    m = K.shape[2]
    for k in range(pairs.shape[0]):
        i = pairs[k] // 12
        j = pairs[k] - 12 * i
        if translations_only and (i % 6 >= 3 or j % 6 >= 3):
            continue
        for e in range(m):
            p = kpos[k, e]
            if p >= 0:
                out[p] += K[i, j, e]


def _assemble(x, F, a, b, L0, K0, G0, CG, CK, want_tangent, idx, total, peak, pairs, kpos, out, ws):  # pragma: no cover
    """One group's share of an assembly from the nodal state x (3, n), F (3, 3, n): the element
    states of the nodes a, b (m,) gathered, :func:`_loop` run, and either the end forces scattered
    into total (6 n,) with indices idx (12, m) (and the peaks (4,), see :func:`_scatter_forces`) or,
    with ``want_tangent``, the element tangents into ``out`` at positions kpos (P, m) of the entry
    pairs ``pairs`` (P,) (-1: a held DoF, dropped; see :func:`_scatter_tangent`).

    ``ws`` (42 m + 1,): the group's state memo — the element states gathered by the last force pass
    (24 m), its Λr, Θ, n, m (18 m) and a flag (1: valid; the caller clears it when the group's
    reference data changed). A tangent pass whose gathered states equal the memo's, entry by entry
    (exactly; NaN never matches), takes the force part from it instead of recomputing it: the
    tangent of a Newton iterate is asked for at the state whose forces were measured last."""
    m = a.shape[0]
    buf = ws[0:24 * m] if not want_tangent else np.empty(24 * m)   # the element states
    xa = buf[0:3 * m].reshape(3, m)
    xb = buf[3 * m:6 * m].reshape(3, m)
    Ra = buf[6 * m:15 * m].reshape(3, 3, m)
    Rb = buf[15 * m:24 * m].reshape(3, 3, m)
    for e in range(m):
        na = a[e]
        nb = b[e]
        for i in range(3):
            xa[i, e] = x[i, na]
            xb[i, e] = x[i, nb]
            for j in range(3):
                Ra[i, j, e] = F[i, j, na]
                Rb[i, j, e] = F[i, j, nb]
    memo = ws[24 * m:42 * m]
    f = np.empty((12, m))
    none2 = np.empty((1, 1))
    none3 = np.empty((1, 1, 1))
    if not want_tangent:
        ws[42 * m] = 0.0
        _LOOP(xa, xb, Ra, Rb, L0, K0, G0, CG, CK, False, f, none3, False, none2, none3, memo, 1)
        ws[42 * m] = 1.0
        _scatter_forces(idx, f, total, peak, False)
        return
    mode = 0
    if ws[42 * m] == 1.0:
        mode = 2
        for k in range(24 * m):
            if not buf[k] == ws[k]:
                mode = 0
                break
    K = np.empty((12, 12, m))
    _LOOP(xa, xb, Ra, Rb, L0, K0, G0, CG, CK, True, f, K, False, none2, none3, memo, mode)
    _scatter_tangent(pairs, kpos, K, out, False)


#: the compiled :func:`_loop` once built (a global of this module: :func:`_assemble` calls it)
_LOOP = None


def _build_loop():
    global _LOOP
    if _LOOP is None:
        _LOOP = njit(_loop)
    return _LOOP


def _build_assembly():
    g = globals()
    _build_loop()
    # the helpers first, in place of their Python versions (the assembly resolves them as globals)
    for name in ("_scatter_forces", "_scatter_tangent"):
        if not hasattr(g[name], "py_func"):
            g[name] = njit(g[name])
    return SimpleNamespace(assemble=njit(_assemble), scatter_tangent=g["_scatter_tangent"])


#: the compiled loop, or None (numba missing, ``BENDACT_NO_NUMBA=1``, or compilation failed)
kernel = LazyKernel(_build_loop)
#: the compiled assembly pass (``assemble``: gather, loop, scatter in one call; ``scatter_tangent``), or None
assembly = LazyKernel(_build_assembly)


_NO_MEMO = np.zeros(0)


def rod_forces_tangent(fn, xa, xb, Ra, Rb, L0, K0, G0, CG, CK, want_tangent: bool):
    """Run the compiled loop ``fn``: f (12, m) and K (12, 12, m) (None unless ``want_tangent``)."""
    m = xa.shape[1]
    f = np.empty((12, m))
    K = np.empty((12, 12, m)) if want_tangent else np.empty((1, 1, 1))
    c = np.ascontiguousarray
    none = np.empty((1, 1))
    fn(c(xa, float), c(xb, float), c(Ra, float), c(Rb, float), L0, K0, G0, CG, CK, want_tangent, f, K,
       False, none, none.reshape(1, 1, 1), _NO_MEMO, 0)
    return f, (K if want_tangent else None)


def rod_forces_strains(fn, xa, xb, Ra, Rb, L0, K0, G0, CG, CK):
    """Run the compiled loop ``fn`` without the tangent: f (12, m), strains Γd (3, m), Kd (3, m) [-, 1/m]
    and midpoint frames Λr (3, 3, m), the same numbers as the NumPy ``BeamGEM._strains``."""
    m = xa.shape[1]
    f = np.empty((12, m))
    S = np.empty((6, m))
    Rr = np.empty((3, 3, m))
    c = np.ascontiguousarray
    fn(c(xa, float), c(xb, float), c(Ra, float), c(Rb, float), L0, K0, G0, CG, CK, False, f,
       np.empty((1, 1, 1)), True, S, Rr, _NO_MEMO, 0)
    return f, S[0:3], S[3:6], Rr
