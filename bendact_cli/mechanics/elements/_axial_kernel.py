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


def _loop(xa, xb, mode, EA, L0, T, slack_fraction, want_tangent, L, e, N, taut, f, K):  # pragma: no cover - compiled
    """The compiled twin of :func:`axial_numpy` (outputs filled in place)."""
    m = xa.shape[1]
    for n in range(m):
        d0 = xb[0, n] - xa[0, n]
        d1 = xb[1, n] - xa[1, n]
        d2 = xb[2, n] - xa[2, n]
        Ln = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        ev = (d0 / Ln, d1 / Ln, d2 / Ln)
        stretch = EA[n] * (Ln - L0[n]) / L0[n]
        md = mode[n]
        is_taut = md == 2 and stretch > 0.0
        if md == 1:
            Nn = T[n]
        elif md == 2:
            Nn = stretch if stretch > 0.0 else 0.0
        else:
            Nn = stretch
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
            if md == 1:
                ka = 0.0
            elif md == 2 and not is_taut:
                ka = slack_fraction * k_mat
            else:
                ka = k_mat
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


#: the compiled loop, or None (numba missing, ``BENDACT_NO_NUMBA=1``, or compilation failed)
kernel = LazyKernel(lambda: njit(_loop))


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
