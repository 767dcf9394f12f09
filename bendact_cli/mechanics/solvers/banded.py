"""Banded LU of the Newton tangent: ordering, gather, LAPACK gbtrf / gbtrs, and the solver choice.

A rod is a chain: numbered along its length, its tangent (nf, nf) is a band matrix of half-bandwidth
~ 2 x (DoFs per node) - 1 (11 for a spatial rod, 5 for a planar one), and a band LU costs
O(nf b²) instead of the dense O(nf³) or SuperLU's per-entry overhead (OpenSees solves its rods with a
banded solver for the same reason). Structures that are not a single chain (a tied arch with the tie
cable between its supports, rigid links, two arches of a footbridge tied by cross beams) are numbered
on the free-DoF graph of the element connectivity by reverse Cuthill-McKee (``scipy.sparse.csgraph``)
or, narrower where the graph is a ring, by a breadth-first search from one of a few DoFs inside it
(:func:`_narrowest_numbering`; the Table 24 arch: half-bandwidth 17 against RCM's 26 and the
node-major 100 at 8 elements per segment); the natural node-major numbering is kept when it is the
narrowest (a rod).

:class:`BandPlan` holds, per tangent pattern (computed once from the structural entries, cached with
the pattern): the permutation P (the band matrix is P K Pᵀ, a *symmetric* permutation, so det and the
solution map back exactly), the lower / upper half-bandwidths kl, ku, and the gather index arrays that
copy the structural entries of K — a dense (nf, nf) array or the pattern's CSC matrix, whatever
:func:`~.newton.assemble_tangent` returns — into LAPACK's band storage in one ``take`` / ``put``.

The choice (:func:`choose`): an operation count of each factorisation (one factorisation and two
right-hand sides per Newton iteration, a watched iteration's), with the per-call and per-entry
overheads of the wrappers on this machine, in µs:

* dense getrf / getrs: ``DENSE_CALL + DENSE_PER_ENTRY nf² + ((2/3) nf³ + 4 nf²) / DENSE_RATE``;
* band gbtrf / gbtrs: ``BAND_CALL + nf (BAND_PER_DOF + BAND_PER_STORED ldab)
  + nf (2 kl (kl + ku) + 4 (2 kl + ku)) / BAND_RATE`` (ldab = 2 kl + ku + 1 stored entries per
  column: the buffer, the gather and gbtrf's column loop);
* SuperLU (only above the dense-assembly limit, where K arrives as CSC):
  ``SPARSE_CALL + SPARSE_PER_ENTRY nnz(K)`` — a lower bound of its cost (no fill; SuperLU's fill and
  supernode work only add to it), so the band LU is chosen only where it beats the best SuperLU
  could do. Structures whose graph has no narrow numbering (a hub node tied to many, a fine 2-D grid
  shell) keep SuperLU.

Crossovers this gives: a dense K (at most DENSE_LIMIT = 150 free DoFs) goes to the band LU from
~60 free DoFs for a spatial rod (b = 11), ~40 for a planar one (b = 5), ~80 for the Table 24 tied
arch (b = 17: the rod and the cable polygon side by side); a CSC K goes to the band LU up to a
half-bandwidth of ~45 for graphs with ~18 entries per row of K (3D rods and trusses; two braced
arches, b = 53, stay with SuperLU).
The constants are timings of benchmarks/bench_linear.py on this 2-core machine (CPU time, best of
many); they only move the crossovers, never a result beyond round-off. NumPy / SciPy; with numba, the
gather and gbtrf run in one compiled call of the same LAPACK routine (``_bordered_kernel``: the same
numbers, less per-call overhead; the solves stay with the f2py wrapper, whose overhead is no larger
than a compiled call's).

Inside the compiled plain Newton loop (``_plain_kernel``), where neither LU pays a wrapper, the band LU
wins from far smaller sizes: :func:`choose_compiled` makes that loop's own choice for a dense tangent by
the ``LOOP_*`` costs measured there (benchmarks/bench_plain_lu.py); the Python paths keep :func:`choose`'s.
"""

from __future__ import annotations

import math

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
from scipy.sparse.csgraph import breadth_first_order, reverse_cuthill_mckee

from bendact_cli.mechanics.solvers import _bordered_kernel as _bk

__all__ = ["BandPlan", "BandLU", "band_factor", "block_elimination_cost", "block_elimination_pays", "choose", "choose_compiled",
           "estimated_cost"]

#: LAPACK's band LU with partial pivoting, fetched once (the scipy.linalg wrappers' checks cost more
#: than the factorisation of a rod's tangent)
_GBTRF, _GBTRS = sla.get_lapack_funcs(("gbtrf", "gbtrs"), dtype=np.float64)

# ---- the cost model of :func:`choose` [µs, flops/µs] (see the module docstring); fitted to the
# timings of synthetic full-band matrices (nf 30-6000, b 2-60) on this machine, 1 BLAS thread
#: dense getrf + getrs: per call, per entry of K (the finiteness check, the copy) and the flop rate
DENSE_CALL = 17.0
DENSE_PER_ENTRY = 0.0046
DENSE_RATE = 3.8e4
#: band gbtrf + gbtrs: per call (two wrappers, index bookkeeping), per DoF, per stored band entry
#: (zeroing, gather, gbtrf's column loop) and the flop rate
BAND_CALL = 24.0
BAND_PER_DOF = 0.11
BAND_PER_STORED = 0.0028
BAND_RATE = 1.0e4
#: the same two inside the compiled plain Newton loop (``_plain_kernel.loop``: no wrapper, no Python call;
#: :func:`choose_compiled`). Fitted (weighted least squares, non-negative) to benchmarks/bench_plain_lu.py:
#: the loop's own lines (dense: ``_newton_kernel.lu_factor`` = finiteness test, Fortran copy, dgetrf, pivot
#: test, then dgetrs; band: zeroed buffer, gather, finiteness test, dgbtrf, pivot scan, dgbtrs) compiled
#: as the loop has them, CPU time best of 7 x 200 calls, nf 12-150, b 2-26, on this machine (2026-12-17):
#: e.g. nf 27 b 5 (the 10-element §3.6.1 elastica) dense 5.6 µs, band 3.1; nf 54 b 11 18.2 / 10.1;
#: nf 27 b 26 5.6 / 6.4; nf 12 b 11 1.4 / 1.7. The model picks the faster one at all 37 points measured.
#: Dense: no separable n³ term at nf <= 150 (the loop runs only for a dense tangent, nf <= DENSE_LIMIT):
#: the call and the per-entry cost (copy, finiteness test, dgetrf's blocked kernel on n² data) carry it
LOOP_DENSE_CALL = 0.65
LOOP_DENSE_PER_ENTRY = 0.0060
#: band: per call (none measurable), per DoF, per stored band entry and the flop rate [flops/µs]
LOOP_BAND_CALL = 0.0
LOOP_BAND_PER_DOF = 0.063
LOOP_BAND_PER_STORED = 0.0030
LOOP_BAND_RATE = 2.3e5
#: the loop switches to the band LU only where its estimate is below this fraction of the dense one: the
#: model is off by up to ~25 % at some points of the fit, so a smaller predicted gain is no measured gain,
#: and a switch moves round-off (the 4-element Bathe bend, b 11 at 24 DoFs: 4.0 against 4.1 µs, stays dense)
LOOP_BAND_MARGIN = 0.8
#: SuperLU: per call and per structural entry of K (lower bound: no fill)
SPARSE_CALL = 80.0
SPARSE_PER_ENTRY = 0.07


class _BandSingular(Exception):
    """A zero pivot of the band LU (raised as the caller's singular-tangent exception)."""


class BandPlan:
    """Ordering, half-bandwidths and gather indices of one tangent pattern.

    ``rows``, ``cols``: the structural entries of K (duplicates allowed; kept unique in the order of
    CSC data, sorted by ``cols * nf + rows``, the order of the pattern's CSC matrices); ``layout``:
    the pattern's CSC (indices, indptr) of those entries, if it has them. Attributes: ``perm`` (nf,)
    new -> old DoF (the band matrix is ``K[perm][:, perm]``), ``kl``, ``ku``, ``ldab = 2 kl + ku + 1``
    (LAPACK storage with room for the fill of the pivoting), ``src`` (nnz,) flat indices of the
    entries in a C-ordered dense K, ``dst`` (nnz,) their flat indices in the band storage buffer
    (ldab * nf, the Fortran layout of (ldab, nf)), ``ordering`` "natural" or "rcm"."""

    def __init__(self, nf: int, rows, cols, layout=None):
        if layout is None:
            keys = np.unique(np.asarray(cols, np.int64) * nf + np.asarray(rows, np.int64))
            rows, cols = keys % nf, keys // nf
            layout = (rows.astype(np.int32), np.searchsorted(cols, np.arange(nf + 1)).astype(np.int32))
        else:
            # (the pattern's CSC layout: unique entries, already in CSC order; ``rows`` = its indices)
            rows = np.asarray(rows, np.int64)
            cols = np.asarray(cols, np.int64)
        self.nf = nf
        self.nnz = rows.size
        perm, (kl, ku), ordering = _narrowest_numbering(nf, rows, cols, layout)
        self.perm = perm
        self.ordering = ordering
        self.identity = ordering == "natural"
        self.inverse = np.empty(nf, np.int64)
        self.inverse[perm] = np.arange(nf)
        self.kl, self.ku = int(kl), int(ku)
        self.ldab = 2 * self.kl + self.ku + 1
        self.src = rows * nf + cols
        if self.identity:
            self.dst = (self.kl + self.ku + rows - cols) + cols * self.ldab
        else:
            i, j = self.inverse[rows], self.inverse[cols]
            self.dst = (self.kl + self.ku + i - j) + j * self.ldab
        self.diag_row = self.kl + self.ku
        # the CSC layout (indices, indptr) of K's structural entries (the order of ``dst``); the
        # pattern passes its own arrays, so that its matrices are recognised without a comparison
        self.layout = layout

    # ---- gather
    def band_of(self, K) -> np.ndarray:
        """LAPACK band storage (ldab, nf) (Fortran-ordered, a fresh buffer) of P K Pᵀ: K a dense
        (nf, nf) array or a CSC matrix, both with the plan's structure (entries outside it are zero
        for a dense K; a CSC matrix with another layout is gathered entry by entry)."""
        buf = np.zeros(self.ldab * self.nf)
        if sp.issparse(K):
            K = K.tocsc()
            if K.nnz == self.nnz and self._same_layout(K):
                buf[self.dst] = K.data
            else:
                coo = K.tocoo()
                i, j = self.inverse[coo.row], self.inverse[coo.col]
                d = i - j
                if np.any((d > self.kl) | (-d > self.ku)):
                    raise ValueError("the matrix has entries outside the plan's band")
                np.add.at(buf, (self.kl + self.ku + d) + j * self.ldab, coo.data)
        else:
            buf[self.dst] = np.take(K, self.src)
        return buf.reshape(self.nf, self.ldab).T

    def _same_layout(self, K) -> bool:
        ind, ptr = self.layout
        if (K.indices is ind or K.indices.base is ind) and (K.indptr is ptr or K.indptr.base is ptr):
            return True
        return np.array_equal(K.indices, ind) and np.array_equal(K.indptr, ptr)

    def cost(self, nrhs: int = 2) -> float:
        """Estimated CPU time [µs] of one band factorisation and ``nrhs`` solves (module docstring)."""
        return estimated_cost("banded", self.nf, self.nnz, self.kl, self.ku, nrhs)


def _half_bandwidths(rows, cols):
    if not rows.size:
        return 0, 0
    d = rows - cols
    return int(max(d.max(), 0)), int(max((-d).max(), 0))


#: breadth-first numberings tried from this many start DoFs (evenly spread over the natural
#: numbering, i.e. along the structure) besides reverse Cuthill-McKee; fewer on large patterns
BFS_STARTS = 8
BFS_STARTS_LARGE = 2
LARGE = 20000


def _narrowest_numbering(nf, rows, cols, layout):
    """(perm new -> old (nf,), (kl, ku), name) of the narrowest of: the natural numbering, reverse
    Cuthill-McKee (scipy, from its own peripheral start) and breadth-first numberings from a few
    start DoFs spread along the structure (RCM's start is a peripheral node — an end of a tied arch's
    ring or a support; a start inside the ring folds it at that point, which can halve the band: the
    Table 24 arch 26 -> 17 at 8 elements per segment). A BFS numbering has the bandwidth of its
    level structure, as Cuthill-McKee's (the reversal and the degree order within a level change the
    profile, not the bandwidth). Ties keep the earlier candidate."""
    natural = _half_bandwidths(rows, cols)
    best = (np.arange(nf), natural, "natural")
    if nf <= 2 or not rows.size:
        return best
    # the structure is symmetric (element blocks): the CSC layout is also the graph's CSR
    indices, indptr = layout
    graph = sp.csr_matrix((np.ones(indices.size, np.int8), indices, indptr), shape=(nf, nf))
    symmetric = _is_symmetric(graph)
    candidates = [("rcm", lambda: reverse_cuthill_mckee(graph, symmetric_mode=symmetric))]
    best = _narrower(best, candidates, nf, rows, cols)
    # a chain numbered along itself (a rod) is already at its narrowest: the search is for structures
    # whose natural numbering loses to RCM (rings, ladders: tied arches, braced pairs)
    candidates = []
    if symmetric and best[2] == "rcm":
        n_starts = BFS_STARTS if nf <= LARGE else BFS_STARTS_LARGE
        for s0 in np.unique(np.linspace(0, nf - 1, n_starts + 2).astype(np.int64)[1:-1]):
            candidates.append(("bfs", lambda s0=int(s0): breadth_first_order(graph, s0, directed=False,
                                                                             return_predecessors=False)))
    return _narrower(best, candidates, nf, rows, cols)


def _narrower(best, candidates, nf, rows, cols):
    """The narrowest of ``best`` and the numberings ``candidates`` [(name, make)] (ties: the earlier)."""
    for name, make in candidates:
        p = np.asarray(make(), np.int64)
        if p.size != nf:        # (a disconnected structure: BFS numbers one component only)
            continue
        inv = np.empty(nf, np.int64)
        inv[p] = np.arange(nf)
        bw = _half_bandwidths(inv[rows], inv[cols])
        if max(bw) < max(best[1]):
            best = (p, bw, name)
    return best


def _is_symmetric(graph) -> bool:
    t = graph.T.tocsr()
    t.sort_indices()
    g = graph.copy()
    g.sort_indices()
    return np.array_equal(t.indptr, g.indptr) and np.array_equal(t.indices, g.indices)


def estimated_cost(method: str, nf: int, nnz: int, kl: int = 0, ku: int = 0, nrhs: int = 2) -> float:
    """Estimated CPU time [µs] of one factorisation and ``nrhs`` solves of an (nf, nf) tangent with
    ``nnz`` structural entries by ``method`` ("dense", "banded" with half-bandwidths kl, ku, "sparse":
    through the Python wrappers; "loop_dense", "loop_banded": inside the compiled plain Newton loop)."""
    if method == "dense":
        return DENSE_CALL + DENSE_PER_ENTRY * nf ** 2 + ((2.0 / 3.0) * nf ** 3 + 2.0 * nrhs * nf ** 2) / DENSE_RATE
    if method == "banded":
        ldab = 2 * kl + ku + 1
        flops = nf * (2.0 * kl * (kl + ku) + 2.0 * nrhs * (2 * kl + ku))
        return BAND_CALL + nf * (BAND_PER_DOF + BAND_PER_STORED * ldab) + flops / BAND_RATE
    if method == "sparse":
        return SPARSE_CALL + SPARSE_PER_ENTRY * nnz
    if method == "loop_dense":
        return LOOP_DENSE_CALL + LOOP_DENSE_PER_ENTRY * nf ** 2
    if method == "loop_banded":
        ldab = 2 * kl + ku + 1
        flops = nf * (2.0 * kl * (kl + ku) + 2.0 * nrhs * (2 * kl + ku))
        return LOOP_BAND_CALL + nf * (LOOP_BAND_PER_DOF + LOOP_BAND_PER_STORED * ldab) + flops / LOOP_BAND_RATE
    raise ValueError(f"unknown method {method!r}")


def choose(plan: BandPlan, dense_assembly: bool) -> str:
    """The factorisation of a pattern: "dense" or "banded" when K is assembled dense, "banded" or
    "sparse" (SuperLU) when it is assembled CSC — whichever :func:`estimated_cost` says is cheaper."""
    other = "dense" if dense_assembly else "sparse"
    if plan.nf == 0:
        return other
    band = plan.cost()
    return "banded" if band < estimated_cost(other, plan.nf, plan.nnz) else other


#: the compiled plain Newton loop makes its own dense / band choice (:func:`choose_compiled`); False: it
#: takes the pattern's (:func:`choose`), as the Python iterations do — bitwise the general loop's numbers
COMPILED_CHOICE = True


def choose_compiled(plan: BandPlan, nrhs: int = 1) -> str:
    """The factorisation of a *dense* tangent inside the compiled plain Newton loop
    (``_plain_kernel.loop``): "banded" or "dense", whichever the loop's own costs (``LOOP_*``, measured
    in the compiled loop, where neither pays a wrapper) say is cheaper, the band LU by at least
    ``1 - LOOP_BAND_MARGIN``. The band LU wins there from far
    smaller sizes than through the wrappers (:func:`choose`): a planar rod (b = 5) from ~12 free DoFs, a
    spatial one (b = 11) from ~32, b = 17 from ~45, against ~40 / ~60 / ~80 (below ~12 DoFs both cost
    ~1 µs). Only the compiled loop takes it; the Python
    iterations (and ``BENDACT_NO_NUMBA=1``) keep :func:`choose`'s. Round-off only: the same equations,
    another pivot order."""
    if plan.nf == 0:
        return "dense"
    band = estimated_cost("loop_banded", plan.nf, plan.nnz, plan.kl, plan.ku, nrhs)
    dense = estimated_cost("loop_dense", plan.nf, plan.nnz, nrhs=nrhs)
    return "banded" if band < LOOP_BAND_MARGIN * dense else "dense"


#: the compiled block elimination's own cost on top of the band factorisation [µs] (one call: the
#: border's equilibration, the gather, the Schur complement and its LU, the refinement's products;
#: ``_bordered_kernel``; the NumPy version, without numba, costs ~90 µs more at 100-400 free DoFs)
BLOCK_CALL = 10.0


def block_elimination_cost(plan: BandPlan, m: int) -> float:
    """Estimated CPU time [µs] of the compiled block elimination of K bordered by m unknowns: K's band
    gather and LU (gbtrf), m + 2 band solves (gbtrs: [r S] and the refinement), the products of the
    border and of the refinement (K dq over the structural entries)."""
    nf, kl, ku = plan.nf, plan.kl, plan.ku
    ldab = 2 * kl + ku + 1
    flops = nf * (2.0 * kl * (kl + ku) + 2.0 * (m + 2) * (2 * kl + ku) + 2.0 * m * m + 8.0 * m) + 2.0 * plan.nnz
    return BLOCK_CALL + nf * (BAND_PER_DOF + BAND_PER_STORED * ldab) + flops / BAND_RATE


def block_elimination_pays(plan: BandPlan, m: int) -> bool:
    """For a *dense* K bordered by m unknowns: the band LU's block elimination is estimated cheaper than
    the dense LU of the whole bordered matrix (nf + m). (A CSC K always takes the block elimination when
    its pattern chose the band LU: SuperLU of the bordered matrix, with its dense border rows and
    columns, costs more than SuperLU of K.) The estimate is the compiled block elimination's (the
    choice does not depend on whether numba is there: without it the NumPy version of the same
    elimination runs, at about the dense LU's cost on a 100-DoF arch)."""
    return block_elimination_cost(plan, m) < estimated_cost("dense", plan.nf + m, 0)


class BandLU:
    """Band LU factors of P K Pᵀ (``lub`` (ldab, nf) LAPACK storage, ``piv`` (nf,) 0-based row
    interchanges) with the plan that maps back to K's numbering."""

    __slots__ = ("lub", "piv", "plan")

    def __init__(self, lub, piv, plan):
        self.lub, self.piv, self.plan = lub, piv, plan

    @property
    def diagonal(self) -> np.ndarray:
        """U's diagonal (nf,) (of the permuted matrix)."""
        return self.lub[self.plan.diag_row]

    def det_sign(self) -> float:
        """sign det K: the row interchanges' parity x the signs of U's diagonal (the symmetric
        permutation P K Pᵀ has the determinant of K)."""
        swaps = int(np.count_nonzero(self.piv != np.arange(self.piv.size)))
        return (-1.0) ** swaps * float(np.prod(np.sign(self.diagonal)))

    def solve(self, r) -> np.ndarray:
        """x (nf,) or (nf, k) with K x = r."""
        plan = self.plan
        rp = r if plan.identity else r[plan.perm]
        x, info = _GBTRS(self.lub, plan.kl, plan.ku, rp, self.piv)
        if info != 0:  # pragma: no cover - an argument error of the wrapper
            raise ValueError(f"illegal value in argument {-info} of gbtrs")
        if plan.identity:
            return x
        out = np.empty_like(x)
        out[plan.perm] = x
        return out


def band_factor(K, plan: BandPlan, singular=_BandSingular, det_sign=None) -> BandLU:
    """Band LU of K (dense or CSC, the plan's structure) by LAPACK gbtrf with partial pivoting.
    Raises ``singular`` (an exception class) on non-finite entries or a pivot below 1e-13 of the
    largest in magnitude (the test of the dense LU). ``det_sign`` (a list): sign det K is appended
    before the pivot test (as the dense solve does).

    With numba: the gather, the tests and gbtrf in one compiled call (scipy's own dgbtrf: the same
    factors; ``_bordered_kernel``) for a dense K or a CSC K in the plan's layout."""
    kern = _bk.kernels() if plan.nf else None
    vals = None
    if kern is not None:
        if type(K) is np.ndarray:
            if K.dtype == np.float64 and K.ndim == 2:
                vals, gather = K.reshape(-1), True
        elif sp.issparse(K) and K.format == "csc" and K.dtype == np.float64 and K.nnz == plan.nnz \
                and plan._same_layout(K):
            vals, gather = K.data, False
    if vals is not None:
        finite, ab, piv, lo, hi, nan = kern.band_factor(vals, gather, plan.src, plan.dst, plan.nf, plan.kl,
                                                        plan.ku, plan.ldab)
        if not finite:
            raise singular("non-finite tangent")
        lu = BandLU(ab.T, piv, plan)
        if det_sign is not None:
            det_sign.append(lu.det_sign())
        if not nan and lo <= 1e-13 * hi:   # (NumPy's min / max: NaN, when a pivot is NaN, passes the test)
            raise singular(f"zero pivot (min/max pivot {np.float64(lo) / np.float64(hi):.1e})")
        return lu
    ab = plan.band_of(K)
    # (one sum instead of an elementwise test: a NaN or inf entry makes it non-finite; the exact test
    # only then, so an overflowing sum of finite entries is no false alarm)
    if not math.isfinite(float(ab.sum())) and not np.isfinite(ab).all():
        raise singular("non-finite tangent")
    lub, piv, info = _GBTRF(ab, plan.kl, plan.ku, overwrite_ab=1)
    if info < 0:  # pragma: no cover - an argument error of the wrapper
        raise ValueError(f"illegal value in argument {-info} of gbtrf")
    lu = BandLU(lub, piv, plan)
    if det_sign is not None:
        det_sign.append(lu.det_sign())
    dU = np.abs(lu.diagonal)
    if dU.size:
        lo, hi = dU.min(), dU.max()
        if lo <= 1e-13 * hi:
            raise singular(f"zero pivot (min/max pivot {lo / hi:.1e})")
    return lu
