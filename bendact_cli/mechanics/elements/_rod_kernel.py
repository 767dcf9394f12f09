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


# ----------------------------------------------------------------------------- 3x3 algebra in registers
# A 3x3 matrix is a 9-tuple, row by row (a[3 i + j] = A_ij): tuples are values, kept in registers
# by LLVM; the scratch arrays they replace were memory it could not keep there (every store to an
# output array might have changed them, so they were reloaded). Each sum is written in the order of
# the array loops they replace (left to right over k), so the same bits.
def _mm(a, b):  # pragma: no cover - compiled
    """A B: (A_i0 B_0j + A_i1 B_1j) + A_i2 B_2j."""
    return (a[0] * b[0] + a[1] * b[3] + a[2] * b[6], a[0] * b[1] + a[1] * b[4] + a[2] * b[7],
            a[0] * b[2] + a[1] * b[5] + a[2] * b[8],
            a[3] * b[0] + a[4] * b[3] + a[5] * b[6], a[3] * b[1] + a[4] * b[4] + a[5] * b[7],
            a[3] * b[2] + a[4] * b[5] + a[5] * b[8],
            a[6] * b[0] + a[7] * b[3] + a[8] * b[6], a[6] * b[1] + a[7] * b[4] + a[8] * b[7],
            a[6] * b[2] + a[7] * b[5] + a[8] * b[8])


def _tr(a):  # pragma: no cover - compiled
    """Aᵀ."""
    return (a[0], a[3], a[6], a[1], a[4], a[7], a[2], a[5], a[8])


def _hat_mm(x, y, z, b):  # pragma: no cover - compiled
    """v^ B for v = (x, y, z): the rows v × B_:j, (y B_2j - z B_1j, z B_0j - x B_2j, x B_1j - y B_0j) —
    :func:`_mm` of the skew matrix with its three products by an exact zero left out (they add ±0:
    the same bits but for the sign of a zero result)."""
    return (y * b[6] - z * b[3], y * b[7] - z * b[4], y * b[8] - z * b[5],
            z * b[0] - x * b[6], z * b[1] - x * b[7], z * b[2] - x * b[8],
            x * b[3] - y * b[0], x * b[4] - y * b[1], x * b[5] - y * b[2])


def _mm_hat(a, x, y, z):  # pragma: no cover - compiled
    """A v^ for v = (x, y, z): columns (A_i1 z - A_i2 y, A_i2 x - A_i0 z, A_i0 y - A_i1 x) (as
    :func:`_hat_mm`, the products by the zeros left out)."""
    return (a[1] * z - a[2] * y, a[2] * x - a[0] * z, a[0] * y - a[1] * x,
            a[4] * z - a[5] * y, a[5] * x - a[3] * z, a[3] * y - a[4] * x,
            a[7] * z - a[8] * y, a[8] * x - a[6] * z, a[6] * y - a[7] * x)


def _frame_of(R, e):  # pragma: no cover - compiled
    """R[:, :, e] as a 9-tuple."""
    return (R[0, 0, e], R[0, 1, e], R[0, 2, e], R[1, 0, e], R[1, 1, e], R[1, 2, e], R[2, 0, e], R[2, 1, e],
            R[2, 2, e])


def _relative(a, b):  # pragma: no cover - compiled
    """Aᵀ B summed from zero ((0 + A_0i B_0j) + A_1i B_1j) + A_2i B_2j (eq. 30: Λiᵀ Λj)."""
    return (((0.0 + a[0] * b[0]) + a[3] * b[3]) + a[6] * b[6], ((0.0 + a[0] * b[1]) + a[3] * b[4]) + a[6] * b[7],
            ((0.0 + a[0] * b[2]) + a[3] * b[5]) + a[6] * b[8],
            ((0.0 + a[1] * b[0]) + a[4] * b[3]) + a[7] * b[6], ((0.0 + a[1] * b[1]) + a[4] * b[4]) + a[7] * b[7],
            ((0.0 + a[1] * b[2]) + a[4] * b[5]) + a[7] * b[8],
            ((0.0 + a[2] * b[0]) + a[5] * b[3]) + a[8] * b[6], ((0.0 + a[2] * b[1]) + a[5] * b[4]) + a[8] * b[7],
            ((0.0 + a[2] * b[2]) + a[5] * b[5]) + a[8] * b[8])


def _midpoint_frame(ra, R, all_positive):  # pragma: no cover - compiled
    """(Λr (9-tuple), Θ (3 floats)): Θ = log(R) and Λr = Λi exp(Θ^/2) of the frame ra (9-tuple) and
    the relative rotation R = Λiᵀ Λj (9-tuple): the quaternion (w >= 0) from the trace when
    ``all_positive``, else from Shepperd's largest pivot, its log, and the half rotation as the
    normalised (q + 1) (eqs. 30-31)."""
    tr = R[0] + R[4] + R[8]
    piv = 0
    if not all_positive:
        best = tr
        for k in range(3):
            if R[4 * k] > best:
                best = R[4 * k]
                piv = k + 1
    if piv == 0:
        q0 = 1.0 + tr
        q1 = R[7] - R[5]
        q2 = R[2] - R[6]
        q3 = R[3] - R[1]
    elif piv == 1:
        q0 = R[7] - R[5]
        q1 = 1.0 + 2.0 * R[0] - tr
        q2 = R[1] + R[3]
        q3 = R[2] + R[6]
    elif piv == 2:
        q0 = R[2] - R[6]
        q1 = R[1] + R[3]
        q2 = 1.0 + 2.0 * R[4] - tr
        q3 = R[5] + R[7]
    else:
        q0 = R[3] - R[1]
        q1 = R[2] + R[6]
        q2 = R[5] + R[7]
        q3 = 1.0 + 2.0 * R[8] - tr
    qn = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
    q0 /= qn
    q1 /= qn
    q2 /= qn
    q3 /= qn
    if q0 < 0.0:
        q0, q1, q2, q3 = -q0, -q1, -q2, -q3
    s = math.sqrt(q1 * q1 + q2 * q2 + q3 * q3)
    if s < 1e-6:
        fq = (2.0 / q0) * (1.0 - s * s / (3.0 * q0 * q0))
    else:
        fq = 2.0 * math.atan2(s, q0) / s
    hw, hx, hy, hz = q0 + 1.0, q1, q2, q3
    hn = math.sqrt(hw * hw + hx * hx + hy * hy + hz * hz)
    hw /= hn
    hx /= hn
    hy /= hn
    hz /= hn
    H = (1 - 2 * (hy * hy + hz * hz), 2 * (hx * hy - hw * hz), 2 * (hx * hz + hw * hy),
         2 * (hx * hy + hw * hz), 1 - 2 * (hx * hx + hz * hz), 2 * (hy * hz - hw * hx),
         2 * (hx * hz - hw * hy), 2 * (hy * hz + hw * hx), 1 - 2 * (hx * hx + hy * hy))
    return _mm(ra, H), fq * q1, fq * q2, fq * q3


#: the element tangent's 3x3 blocks (rows / columns u_i, w_i, u_j, w_j), block row by block row:
#: 9 b + 8 s for the block b of the eight distinct ones an element row of U holds (see
#: :func:`_tangent_into`) and s = 1 where the entry is its negative
_BLOCKS = (0, 10, 8, 11,
           1, 4, 9, 6,
           8, 2, 0, 3,
           1, 5, 9, 7)


def _sources():
    """(144,) int64: for the entry i 12 + j of the (12, 12) tangent, its place in a row of U (72) (+72
    where the entry is its negative) — a global array, which numba compiles in as a constant (a table
    lookup per entry pair, not the tuple's index arithmetic)."""
    out = np.empty(144, np.int64)
    for i in range(12):
        for j in range(12):
            c = _BLOCKS[(i // 3) * 4 + j // 3]
            out[12 * i + j] = 9 * (c % 8) + 3 * (i % 3) + j % 3 + (72 if c >= 8 else 0)
    return out


#: see :func:`_sources`
_SOURCES = _sources()


def _put_entry(U, e, k, cn, dcn, a, b, da, db, mip, mp, cm):  # pragma: no cover - compiled
    """Entry k (3 i + j) of the eight blocks of element e into U[e] (see :func:`_tangent_into`)."""
    U[e, k] = cn
    U[e, 9 + k] = 0.5 * dcn           # dh_ui = ½ (D Cn - n^) ; dh_uj = -dh_ui
    U[e, 18 + k] = a
    U[e, 27 + k] = b
    dhwi = -0.5 * da
    dhwj = -0.5 * db
    dmwi = -mip - cm
    dmwj = -mp + cm
    U[e, 36 + k] = dhwi - dmwi
    U[e, 45 + k] = dhwi + dmwi
    U[e, 54 + k] = dhwj - dmwj
    U[e, 63 + k] = dhwj + dmwj


def _tangent_into(U, e, ra, Rr, th0, th1, th2, d0, d1, d2, n0, n1, n2, m0, m1, m2, L, CG, CK):  # pragma: no cover
    """U[e] (72,): the consistent tangent (12, 12) of element e at frame ra of its i end (9-tuple),
    midpoint frame Rr, Θ, chord d, spatial resultants n, m, rest length L (see BeamGEM.tangent), as
    its eight distinct 3x3 blocks (row by row): Cn = ∂n/∂d, dh = ∂h/∂u_i, A = -∂f_i/∂w_i,
    B = -∂f_i/∂w_j and the rotation blocks K_{w_i w_i}, K_{w_j w_i}, K_{w_i w_j}, K_{w_j w_j}; the
    other eight are ± these (:data:`_BLOCKS`). Element-major and half the entries: one contiguous row
    per element, where the (12, 12, m) array took 144 strided stores."""
    t2 = th0 * th0 + th1 * th1 + th2 * th2
    t = math.sqrt(t2)
    # J⁻¹(Θ) = 1 - Θ^/2 + dc Θ^²
    sin_half = 0.0
    hf = 0.5 * t
    if t < 0.1:
        dc = 1.0 / 12.0 + t2 * (1.0 / 720.0 + t2 * (1.0 / 30240.0 + t2 / 1209600.0))
    else:
        sin_half = math.sin(hf)
        dc = (1.0 - hf * math.cos(hf) / sin_half) / t2
    # T(Θ/2) = 1 + b v^ + c v^² with v = Θ/2
    v0, v1, v2 = 0.5 * th0, 0.5 * th1, 0.5 * th2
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
        # (|Θ/2| is 0.5 |Θ| to the bit: sin(|Θ|/2) of J⁻¹ once computed serves here)
        su = sin_half if (u == hf and t >= 0.1) else math.sin(u)
        cc = (u - su) / (u * u * u)
    # 1 + dc (Θ Θᵀ - |Θ|² 1) - Θ^/2 and 1 + cc (v vᵀ - |v|² 1) + bc v^ (the arithmetic of the array
    # loops they replace, dij + dc (Θi Θj - t2 dij), without its products and sums with dij = 0, which
    # change nothing but the sign of a zero)
    Ji = (1.0 + dc * (th0 * th0 - t2), dc * (th0 * th1) + 0.5 * th2, dc * (th0 * th2) - 0.5 * th1,
          dc * (th1 * th0) - 0.5 * th2, 1.0 + dc * (th1 * th1 - t2), dc * (th1 * th2) + 0.5 * th0,
          dc * (th2 * th0) + 0.5 * th1, dc * (th2 * th1) - 0.5 * th0, 1.0 + dc * (th2 * th2 - t2))
    T = (1.0 + cc * (v0 * v0 - u2), cc * (v0 * v1) - bc * v2, cc * (v0 * v2) + bc * v1,
         cc * (v1 * v0) + bc * v2, 1.0 + cc * (v1 * v1 - u2), cc * (v1 * v2) - bc * v0,
         cc * (v2 * v0) - bc * v1, cc * (v2 * v1) + bc * v0, 1.0 + cc * (v2 * v2 - u2))
    JRt = _mm(Ji, _tr(ra))          # J⁻¹ Λiᵀ
    TJ = _mm(T, JRt)
    P = _mm(ra, TJ)
    P = (0.5 * P[0], 0.5 * P[1], 0.5 * P[2], 0.5 * P[3], 0.5 * P[4], 0.5 * P[5], 0.5 * P[6], 0.5 * P[7], 0.5 * P[8])
    IP = (1.0 - P[0], 0.0 - P[1], 0.0 - P[2], 0.0 - P[3], 1.0 - P[4], 0.0 - P[5], 0.0 - P[6], 0.0 - P[7],
          1.0 - P[8])
    c0, c1, c2 = CG[0, e] / L, CG[1, e] / L, CG[2, e] / L
    k0, k1, k2 = CK[0, e] / L, CK[1, e] / L, CK[2, e] / L
    RrT = _tr(Rr)
    Cn = _mm((Rr[0] * c0, Rr[1] * c1, Rr[2] * c2, Rr[3] * c0, Rr[4] * c1, Rr[5] * c2, Rr[6] * c0, Rr[7] * c1,
              Rr[8] * c2), RrT)
    Cm = _mm((Rr[0] * k0, Rr[1] * k1, Rr[2] * k2, Rr[3] * k0, Rr[4] * k1, Rr[5] * k2, Rr[6] * k0, Rr[7] * k1,
              Rr[8] * k2), JRt)
    # d^, n^, m^ as products with skew matrices (D = d^, Nh = n^, Mh = m^); n^ has zeros on its
    # diagonal, where X - n^ is X (same bits)
    CD = _mm_hat(Cn, d0, d1, d2)
    G = (CD[0], CD[1] + n2, CD[2] - n1, CD[3] - n2, CD[4], CD[5] + n0, CD[6] + n1, CD[7] - n0,
         CD[8])         # ∂n/∂ωr = Cn D - n^
    DC = _hat_mm(d0, d1, d2, Cn)
    DCN = (DC[0], DC[1] + n2, DC[2] - n1, DC[3] - n2, DC[4], DC[5] + n0, DC[6] + n1, DC[7] - n0, DC[8])
    A = _mm(G, IP)      # ∂n/∂w_i, ∂n/∂w_j up to sign: G (1 - P), G P
    B = _mm(G, P)
    DA = _hat_mm(d0, d1, d2, A)
    DB = _hat_mm(d0, d1, d2, B)
    MIP = _hat_mm(m0, m1, m2, IP)
    MP = _hat_mm(m0, m1, m2, P)
    _put_entry(U, e, 0, Cn[0], DCN[0], A[0], B[0], DA[0], DB[0], MIP[0], MP[0], Cm[0])
    _put_entry(U, e, 1, Cn[1], DCN[1], A[1], B[1], DA[1], DB[1], MIP[1], MP[1], Cm[1])
    _put_entry(U, e, 2, Cn[2], DCN[2], A[2], B[2], DA[2], DB[2], MIP[2], MP[2], Cm[2])
    _put_entry(U, e, 3, Cn[3], DCN[3], A[3], B[3], DA[3], DB[3], MIP[3], MP[3], Cm[3])
    _put_entry(U, e, 4, Cn[4], DCN[4], A[4], B[4], DA[4], DB[4], MIP[4], MP[4], Cm[4])
    _put_entry(U, e, 5, Cn[5], DCN[5], A[5], B[5], DA[5], DB[5], MIP[5], MP[5], Cm[5])
    _put_entry(U, e, 6, Cn[6], DCN[6], A[6], B[6], DA[6], DB[6], MIP[6], MP[6], Cm[6])
    _put_entry(U, e, 7, Cn[7], DCN[7], A[7], B[7], DA[7], DB[7], MIP[7], MP[7], Cm[7])
    _put_entry(U, e, 8, Cn[8], DCN[8], A[8], B[8], DA[8], DB[8], MIP[8], MP[8], Cm[8])


def _core(xa, xb, Ra, Rb, L0, K0, G0, CG, CK, want_tangent, f, U, want_strains, S, Rro, memo, memo_mode):  # pragma: no cover
    """f (12, m) and, when ``want_tangent``, U (m, 72) the tangents' distinct blocks
    (:func:`_tangent_into`) for the elements (entity axis last but in U); when
    ``want_strains`` also the midpoint strains S (6, m) = (Γd, Kd) and frames Rro (3, 3, m) = Λr (the
    values of :meth:`BeamGEM._strains`, for the section resultants of post-processing).

    ``memo`` (18 m,) and ``memo_mode``: 0 unused; 1 the force part's Λr, Θ, n, m of each element are
    written to it; 2 they are read from it instead of computed (a tangent at the state of the forces
    computed last, :func:`_assemble`; f and the strains are then not written)."""
    m = xa.shape[1]
    # the quaternion branch is chosen for the whole batch, as rotations._quaternion_fast does (the
    # trace formula only when every trace is positive), so the forces repeat the NumPy arithmetic
    # operation for operation (a stress-free reference built by NumPy gives exactly zero here too);
    # the trace branch is assumed until a trace is not positive, which restarts the batch (one pass
    # over the elements, not a pass for the traces first)
    all_positive = True
    e = 0
    while e < m:
        L = L0[e]
        d0 = xb[0, e] - xa[0, e]
        d1 = xb[1, e] - xa[1, e]
        d2 = xb[2, e] - xa[2, e]
        ra = _frame_of(Ra, e)
        if memo_mode == 2:
            # the force part's results at this state, kept by an earlier call (the same bits)
            o = 18 * e
            Rr = (memo[o], memo[o + 1], memo[o + 2], memo[o + 3], memo[o + 4], memo[o + 5], memo[o + 6],
                  memo[o + 7], memo[o + 8])
            th0, th1, th2 = memo[o + 9], memo[o + 10], memo[o + 11]
            n0, n1, n2 = memo[o + 12], memo[o + 13], memo[o + 14]
            m0, m1, m2 = memo[o + 15], memo[o + 16], memo[o + 17]
        else:
            R = _relative(ra, _frame_of(Rb, e))
            if all_positive and not R[0] + R[4] + R[8] > 0.0:
                # a trace <= 0 (or NaN): the whole batch again from its first element, with
                # Shepperd's pivot (what is written for the elements before is written again)
                all_positive = False
                e = 0
                continue
            Rr, th0, th1, th2 = _midpoint_frame(ra, R, all_positive)
            # strains (eqs. 36, 38), resultants n = Λr C_Γ Γd, m = Λr C_K Kd
            g0 = (Rr[0] * d0 + Rr[3] * d1 + Rr[6] * d2) / L - G0[0, e]
            g1 = (Rr[1] * d0 + Rr[4] * d1 + Rr[7] * d2) / L - G0[1, e]
            g2 = (Rr[2] * d0 + Rr[5] * d1 + Rr[8] * d2) / L - G0[2, e]
            N0 = CG[0, e] * g0
            N1 = CG[1, e] * g1
            N2 = CG[2, e] * g2
            M0 = CK[0, e] * (th0 / L - K0[0, e])
            M1 = CK[1, e] * (th1 / L - K0[1, e])
            M2 = CK[2, e] * (th2 / L - K0[2, e])
            n0 = Rr[0] * N0 + Rr[1] * N1 + Rr[2] * N2
            n1 = Rr[3] * N0 + Rr[4] * N1 + Rr[5] * N2
            n2 = Rr[6] * N0 + Rr[7] * N1 + Rr[8] * N2
            m0 = Rr[0] * M0 + Rr[1] * M1 + Rr[2] * M2
            m1 = Rr[3] * M0 + Rr[4] * M1 + Rr[5] * M2
            m2 = Rr[6] * M0 + Rr[7] * M1 + Rr[8] * M2
            h0 = 0.5 * (n1 * d2 - n2 * d1)
            h1 = 0.5 * (n2 * d0 - n0 * d2)
            h2 = 0.5 * (n0 * d1 - n1 * d0)
            f[0, e], f[1, e], f[2, e] = -n0, -n1, -n2
            f[3, e], f[4, e], f[5, e] = h0 - m0, h1 - m1, h2 - m2
            f[6, e], f[7, e], f[8, e] = n0, n1, n2
            f[9, e], f[10, e], f[11, e] = h0 + m0, h1 + m1, h2 + m2
            if want_strains:
                S[0, e], S[1, e], S[2, e] = g0, g1, g2
                S[3, e] = th0 / L - K0[0, e]
                S[4, e] = th1 / L - K0[1, e]
                S[5, e] = th2 / L - K0[2, e]
                for i in range(3):
                    for j in range(3):
                        Rro[i, j, e] = Rr[3 * i + j]
            if memo_mode == 1:
                o = 18 * e
                for k in range(9):
                    memo[o + k] = Rr[k]
                memo[o + 9], memo[o + 10], memo[o + 11] = th0, th1, th2
                memo[o + 12], memo[o + 13], memo[o + 14] = n0, n1, n2
                memo[o + 15], memo[o + 16], memo[o + 17] = m0, m1, m2
        if not want_tangent:
            e += 1
            continue
        # Θ recovered from Kd as the NumPy tangent does
        th0 = ((th0 / L - K0[0, e]) + K0[0, e]) * L
        th1 = ((th1 / L - K0[1, e]) + K0[1, e]) * L
        th2 = ((th2 / L - K0[2, e]) + K0[2, e]) * L
        _tangent_into(U, e, ra, Rr, th0, th1, th2, d0, d1, d2, n0, n1, n2, m0, m1, m2, L, CG, CK)
        e += 1


def _expand_tangent(U, K):  # pragma: no cover - compiled
    """K (12, 12, m) <- the tangents of the blocks U (m, 72) (:data:`_SOURCES`; a negation is exact)."""
    for r in range(144):
        src = _SOURCES[r]
        i = r // 12
        j = r - 12 * i
        if src >= 72:
            for e in range(U.shape[0]):
                K[i, j, e] = -U[e, src - 72]
        else:
            for e in range(U.shape[0]):
                K[i, j, e] = U[e, src]


def _loop(xa, xb, Ra, Rb, L0, K0, G0, CG, CK, want_tangent, f, K, want_strains, S, Rro, memo, memo_mode):  # pragma: no cover
    """:func:`_core` with the tangents K (12, 12, m) (entity axis last) in place of its blocks: the
    element loop of :meth:`BeamGEM.end_forces` / :meth:`BeamGEM.tangent` and of section reads."""
    m = xa.shape[1]
    U = np.empty((m if want_tangent else 0, 72))
    _core(xa, xb, Ra, Rb, L0, K0, G0, CG, CK, want_tangent, f, U, want_strains, S, Rro, memo, memo_mode)
    if want_tangent:
        _expand_tangent(U, K)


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


def _scatter_blocks(pairs, kpos, U, out):  # pragma: no cover - compiled
    """out[kpos[k, e]] += K[i, j, e] for the entry pairs (i, j) = divmod(pairs[k], 12) and the
    elements e, where kpos >= 0, with K given by its blocks U (m, 72) (:func:`_tangent_into`): the
    order of :func:`_scatter_tangent` ((i, j, e), np.bincount's), so the same sums; an entry that is
    the negative of its block's is subtracted (x - y is x + (-y), to the bit)."""
    m = U.shape[0]
    for k in range(pairs.shape[0]):
        src = _SOURCES[pairs[k]]
        if src >= 72:
            src -= 72
            for e in range(m):
                p = kpos[k, e]
                if p >= 0:
                    out[p] -= U[e, src]
        else:
            for e in range(m):
                p = kpos[k, e]
                if p >= 0:
                    out[p] += U[e, src]


def _assemble(x, F, a, b, L0, K0, G0, CG, CK, want_tangent, idx, total, peak, pairs, kpos, out, ws):  # pragma: no cover
    """One group's share of an assembly from the nodal state x (3, n), F (3, 3, n): the element
    states of the nodes a, b (m,) gathered, :func:`_core` run, and either the end forces scattered
    into total (6 n,) with indices idx (12, m) (and the peaks (4,), see :func:`_scatter_forces`) or,
    with ``want_tangent``, the element tangents into ``out`` at positions kpos (P, m) of the entry
    pairs ``pairs`` (P,) (-1: a held DoF, dropped; see :func:`_scatter_blocks`).

    ``ws`` (42 m + 1,): the group's state memo — the element states gathered by the last force pass
    (24 m), its Λr, Θ, n, m (18 m) and a flag (1: valid; the caller clears it when the group's
    reference data changed). A tangent pass whose gathered states equal the memo's, entry by entry
    (exactly; NaN never matches), takes the force part from it instead of recomputing it: the
    tangent of a Newton iterate is asked for at the state whose forces were measured last. The
    tangent pass gathers into the memo's state slots as it compares (no buffer of its own: the
    states it computes from are then the current ones to the bit, a zero's sign included); a
    mismatch clears the flag (the force part there is no longer of the slots' state)."""
    m = a.shape[0]
    st = ws[0:24 * m]               # the element states
    xa = st[0:3 * m].reshape(3, m)
    xb = st[3 * m:6 * m].reshape(3, m)
    Ra = st[6 * m:15 * m].reshape(3, 3, m)
    Rb = st[15 * m:24 * m].reshape(3, 3, m)
    memo = ws[24 * m:42 * m]
    if not want_tangent:
        for e in range(m):
            na = a[e]
            nb = b[e]
            for i in range(3):
                xa[i, e] = x[i, na]
                xb[i, e] = x[i, nb]
                for j in range(3):
                    Ra[i, j, e] = F[i, j, na]
                    Rb[i, j, e] = F[i, j, nb]
        f = np.empty((12, m))
        ws[42 * m] = 0.0
        _core(xa, xb, Ra, Rb, L0, K0, G0, CG, CK, False, f, f, False, f, f.reshape((12, m, 1)), memo, 1)
        ws[42 * m] = 1.0
        _scatter_forces(idx, f, total, peak, False)
        return
    same = ws[42 * m] == 1.0
    for e in range(m):
        na = a[e]
        nb = b[e]
        for i in range(3):
            v = x[i, na]
            if not v == xa[i, e]:
                same = False
            xa[i, e] = v
            v = x[i, nb]
            if not v == xb[i, e]:
                same = False
            xb[i, e] = v
            for j in range(3):
                v = F[i, j, na]
                if not v == Ra[i, j, e]:
                    same = False
                Ra[i, j, e] = v
                v = F[i, j, nb]
                if not v == Rb[i, j, e]:
                    same = False
                Rb[i, j, e] = v
    if not same:
        ws[42 * m] = 0.0
    U = np.empty((m, 72))
    if same:
        _core(xa, xb, Ra, Rb, L0, K0, G0, CG, CK, True, U, U, False, U, U.reshape((m, 72, 1)), memo, 2)
    else:
        f = np.empty((12, m))
        _core(xa, xb, Ra, Rb, L0, K0, G0, CG, CK, True, f, U, False, f, f.reshape((12, m, 1)), memo, 0)
    _scatter_blocks(pairs, kpos, U, out)


#: the compiled :func:`_loop` once built (the kernel of the element methods)
_LOOP = None

#: the helpers of :func:`_core`, compiled in place of their Python versions before it and inlined in
#: numba's IR (each call would otherwise pass its arrays with reference counts and return its tuples
#: through memory)
_HELPERS = ("_mm", "_tr", "_hat_mm", "_mm_hat", "_frame_of", "_relative", "_midpoint_frame", "_put_entry",
            "_tangent_into")


def _build_loop():
    global _LOOP
    if _LOOP is None:
        import numba

        g = globals()
        for name in _HELPERS:
            if not hasattr(g[name], "py_func"):      # (not yet a numba dispatcher)
                g[name] = numba.njit(cache=True, fastmath=False, nogil=True, inline="always")(g[name])
        # the loops :func:`_loop` and :func:`_assemble` call, resolved as globals of this module
        for name in ("_core", "_expand_tangent"):
            if not hasattr(g[name], "py_func"):
                g[name] = njit(g[name])
        _LOOP = njit(_loop)
    return _LOOP


def _build_assembly():
    g = globals()
    _build_loop()
    # the helpers first, in place of their Python versions (the assembly resolves them as globals)
    for name in ("_scatter_forces", "_scatter_tangent", "_scatter_blocks"):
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
