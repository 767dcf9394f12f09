"""Axial (truss / cable) element state, end forces and consistent tangent in one pass.

Shared by :class:`~.truss.Truss` and :class:`~.cable.Cable`. Each element has a *mode*:

* ``BAR`` (0): tension and compression, ``N = EA (L - L0) / L0``, ``k_a = EA / L0``;
* ``JACK`` (1): prescribed tension ``N = T`` whatever the length, ``k_a = 0`` (geometric stiffness only);
* ``TIE`` (2): tension only, ``N = max(EA (L - L0) / L0, 0)``, ``k_a = EA / L0`` when taut, else
  ``slack_fraction x EA / L0`` (a slack cable's forces are exactly zero; the small tangent keeps
  Newton's matrix regular).

End forces (12, m) ``f_i = -N e``, ``f_j = +N e`` (moment rows zero), tangent (12, 12, m)
``K_jj = k_a e e^T + N / L (I - e e^T) = K_ii = -K_ij = -K_ji``.

Two implementations of the same arithmetic (operation for operation, so they agree to rounding):
:func:`axial_numpy` (the reference, and the fallback) and a compiled loop (numba, extra ``fast``;
used unless ``BENDACT_NO_NUMBA=1``, imported lazily, ``cache=True``), as the rod kernel
(:mod:`._rod_kernel`). On the few-element cable and strut groups of a tied arch the NumPy version is
bound by the per-call cost of its ~25 small array operations; the loop is one call.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from bendact_cli.mechanics._compiled import LazyKernel, njit

BAR, JACK, TIE = 0, 1, 2


def axial_numpy(xa, xb, mode, EA, L0, T, slack_fraction: float, want_tangent: bool):
    """(L (m,) [m], e (3, m), N (m,) [N], taut (m,) bool, f (12, m), K (12, 12, m) or None).

    xa, xb (3, m) end positions [m]; mode (m,) int (BAR, JACK, TIE), or None: all BAR; EA (m,) [N];
    L0 (m,) [m] (any finite value, e.g. 1, for jacks); T (m,) [N] jack tensions (any value elsewhere).
    ``taut``: a TIE element longer than L0 (False for bars and jacks; None when mode is None)."""
    d = xb - xa
    L = np.sqrt(np.einsum("in,in->n", d, d))
    e = d / L
    stretch = EA * (L - L0) / L0
    if mode is None:                   # all bars (struts): no mode selection
        N, taut = stretch, None
    else:
        tie = mode == TIE
        taut = tie & (stretch > 0.0)
        N = np.where(mode == JACK, T, np.where(tie, np.maximum(stretch, 0.0), stretch))
    f = np.zeros((12, L.shape[0]))
    Ne = N * e
    f[0:3] = -Ne
    f[6:9] = Ne
    if not want_tangent:
        return L, e, N, taut, f, None
    return L, e, N, taut, f, tangent_numpy(L, e, N, taut, mode, EA, L0, slack_fraction)


def tangent_numpy(L, e, N, taut, mode, EA, L0, slack_fraction: float):
    """Tangent (12, 12, m) from the state (L, e, N, taut) of :func:`axial_numpy` (the NumPy path
    of a tangent that follows the end forces at the same state)."""
    k_mat = EA / L0
    if mode is None:
        k_axial = k_mat
    else:
        k_axial = np.where(mode == JACK, 0.0, np.where((mode == TIE) & ~taut, slack_fraction * k_mat, k_mat))
    ee = np.einsum("in,jn->ijn", e, e)
    kjj = k_axial * ee + (N / L) * (_EYE3 - ee)
    K = np.zeros((12, 12, L.shape[0]))
    K[0:3, 0:3] = kjj
    K[6:9, 6:9] = kjj
    K[0:3, 6:9] = -kjj
    K[6:9, 0:3] = -kjj
    return K


_EYE3 = np.eye(3)[:, :, None]


def _element(xa, xb, n, md, EA, L0, T):  # pragma: no cover - compiled
    """(L, e0, e1, e2, N, taut) of element n: :func:`_loop`'s arithmetic for one element, on the
    end points xa, xb (3, m), mode md, EA, L0 and jack tension T of the element."""
    d0 = xb[0, n] - xa[0, n]
    d1 = xb[1, n] - xa[1, n]
    d2 = xb[2, n] - xa[2, n]
    Ln = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
    stretch = EA * (Ln - L0) / L0
    is_taut = md == 2 and stretch > 0.0
    if md == 1:
        Nn = T
    elif md == 2:
        Nn = stretch if stretch > 0.0 else 0.0
    else:
        Nn = stretch
    return Ln, d0 / Ln, d1 / Ln, d2 / Ln, Nn, is_taut


def _axial_stiffness(md, is_taut, k_mat, slack_fraction):  # pragma: no cover - compiled
    """Axial stiffness of one element of mode md: 0 for a jack, the slack fraction of k_mat = EA / L0 for a
    slack tie, k_mat otherwise (:func:`tangent_numpy`'s rule)."""
    if md == 1:
        return 0.0
    if md == 2 and not is_taut:
        return slack_fraction * k_mat
    return k_mat


def _loop(xa, xb, mode, EA, L0, T, slack_fraction, want_tangent, L, e, N, taut, f, K):  # pragma: no cover - compiled
    """The compiled twin of :func:`axial_numpy` (outputs filled in place)."""
    m = xa.shape[1]
    for n in range(m):
        md = mode[n]
        Ln, e0, e1, e2, Nn, is_taut = _element(xa, xb, n, md, EA[n], L0[n], T[n])
        ev = (e0, e1, e2)
        L[n] = Ln
        N[n] = Nn
        taut[n] = is_taut
        for i in range(3):
            e[i, n] = ev[i]
            Ne = Nn * ev[i]
            f[i, n] = -Ne
            f[3 + i, n] = 0.0
            f[6 + i, n] = Ne
            f[9 + i, n] = 0.0
        if want_tangent:
            k_mat = EA[n] / L0[n]
            ka = _axial_stiffness(md, is_taut, k_mat, slack_fraction)
            g = Nn / Ln
            for i in range(12):
                for j in range(12):
                    K[i, j, n] = 0.0
            for i in range(3):
                for j in range(3):
                    eij = ev[i] * ev[j]
                    kij = ka * eij + g * ((1.0 if i == j else 0.0) - eij)
                    K[i, j, n] = kij
                    K[6 + i, 6 + j, n] = kij
                    K[i, 6 + j, n] = -kij
                    K[6 + i, j, n] = -kij


def _scatter_forces(idx, f, total, peak, translations_only):  # pragma: no cover - compiled
    """total[idx] += f entry by entry, rows then elements (np.bincount's order over the ravelled
    (12, m) arrays, bitwise) and peak (4,) <- the running max |.| of the row triples f_i, m_i, f_j,
    m_j (NaN once an entry is NaN, as np.max): the rod kernel's copy, repeated in this file because
    numba's disk cache does not see changes in another file's functions.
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


def _scatter_block(pairs, kpos, kjj, out):  # pragma: no cover - compiled
    """out[kpos[k, e]] += K[i, j, e] for the translation entry pairs (i, j) = divmod(pairs[k], 12)
    (np.bincount's order, as :func:`_scatter_tangent` with ``translations_only``) of the axial
    tangents K given by their blocks kjj (m, 9) (K_ii = K_jj = -K_ij = -K_ji = kjj); an entry
    -kjj is subtracted (x - y is x + (-y), to the bit)."""
    m = kjj.shape[0]
    for k in range(pairs.shape[0]):
        i = pairs[k] // 12
        j = pairs[k] - 12 * i
        if i % 6 >= 3 or j % 6 >= 3:
            continue
        src = 3 * (i % 3) + j % 3
        if (i < 6) == (j < 6):
            for e in range(m):
                p = kpos[k, e]
                if p >= 0:
                    out[p] += kjj[e, src]
        else:
            for e in range(m):
                p = kpos[k, e]
                if p >= 0:
                    out[p] -= kjj[e, src]


def _assemble(x, a, b, mode, EA, L0, T, slack_fraction, want_tangent, idx, total, peak, pairs, kpos, out):  # pragma: no cover
    """One axial group's share of an assembly from the nodal positions x (3, n): the chords of the
    nodes a, b (m,) gathered, each element's state as :func:`_loop` computes it, and the end forces
    scattered into total (6 n,) at idx (12, m) (with the peaks (4,)) or, with ``want_tangent``, the
    tangents into ``out`` at kpos (P, m) of the entry pairs ``pairs`` (P,) (-1: dropped); the moment
    rows and columns, exact zeros, are neither written nor scattered, and a tangent is its block
    K_jj (9 entries per element, not 144)."""
    m = a.shape[0]
    xab = np.empty((6, m))      # the chords' end points
    xa = xab[0:3]
    xb = xab[3:6]
    for e in range(m):
        for i in range(3):
            xa[i, e] = x[i, a[e]]
            xb[i, e] = x[i, b[e]]
    if not want_tangent:
        f = np.empty((12, m))
        for n in range(m):
            _, e0, e1, e2, Nn, _ = _element(xa, xb, n, mode[n], EA[n], L0[n], T[n])
            Ne = Nn * e0
            f[0, n] = -Ne
            f[6, n] = Ne
            Ne = Nn * e1
            f[1, n] = -Ne
            f[7, n] = Ne
            Ne = Nn * e2
            f[2, n] = -Ne
            f[8, n] = Ne
        _scatter_forces(idx, f, total, peak, True)
        return
    kjj = np.empty((m, 9))
    for n in range(m):
        md = mode[n]
        Ln, e0, e1, e2, Nn, is_taut = _element(xa, xb, n, md, EA[n], L0[n], T[n])
        k_mat = EA[n] / L0[n]
        ka = _axial_stiffness(md, is_taut, k_mat, slack_fraction)
        g = Nn / Ln
        ev = (e0, e1, e2)
        for i in range(3):
            for j in range(3):
                eij = ev[i] * ev[j]
                kjj[n, 3 * i + j] = ka * eij + g * ((1.0 if i == j else 0.0) - eij)
    _scatter_block(pairs, kpos, kjj, out)


#: the compiled :func:`_loop` once built (a global of this module: :func:`_assemble` calls it)
_LOOP = None


def _build_loop():
    global _LOOP
    if _LOOP is None:
        import numba

        g = globals()
        for name in ("_element", "_axial_stiffness"):   # (inlined: arrays passed without reference counts)
            if not hasattr(g[name], "py_func"):
                g[name] = numba.njit(cache=True, fastmath=False, nogil=True, inline="always")(g[name])
        _LOOP = njit(_loop)
    return _LOOP


def _build_assembly():
    g = globals()
    _build_loop()
    for name in ("_scatter_forces", "_scatter_tangent", "_scatter_block"):
        if not hasattr(g[name], "py_func"):
            g[name] = njit(g[name])
    return SimpleNamespace(assemble=njit(_assemble))


#: the compiled loop, or None (numba missing, ``BENDACT_NO_NUMBA=1``, or compilation failed)
kernel = LazyKernel(_build_loop)
#: the compiled assembly pass (gather, loop, scatter in one call), or None
assembly = LazyKernel(_build_assembly)


#: m -> (modes (m,) int64 all BAR, tensions (m,) zero) of strut groups (inputs of the loop, never written)
_BARS: dict = {}


def bar_data(m: int):
    """(mode (m,) int64 zeros = BAR, T (m,) zeros) for a group of m struts, kept per size."""
    hit = _BARS.get(m)
    if hit is None:
        if len(_BARS) >= 64:
            _BARS.pop(next(iter(_BARS)))
        hit = _BARS[m] = (np.zeros(m, np.int64), np.zeros(m))
    return hit


def axial_state(xa, xb, mode, EA, L0, T, slack_fraction: float, want_tangent: bool, fn=False):
    """:func:`axial_numpy`'s results, by the compiled loop when it is available (``fn``: the result of
    :func:`kernel` if the caller has it already)."""
    if fn is False:
        fn = kernel()
    if fn is None:
        return axial_numpy(xa, xb, mode, EA, L0, T, slack_fraction, want_tangent)
    m = xa.shape[1]
    if mode is None:
        mode = np.zeros(m, np.int64)
    if T is None:
        T = np.zeros(m)
    L, N = np.empty(m), np.empty(m)
    e = np.empty((3, m))
    taut = np.empty(m, np.bool_)
    f = np.empty((12, m))
    K = np.empty((12, 12, m)) if want_tangent else np.empty((1, 1, 1))
    c = np.ascontiguousarray
    fn(c(xa, float), c(xb, float), mode, EA, L0, T, float(slack_fraction), bool(want_tangent), L, e, N, taut, f, K)
    return L, e, N, taut, f, (K if want_tangent else None)
