"""The element-group side of a Newton iterate in one compiled pass per group: internal forces
scattered into the nodal array (6, n), element tangents scattered into the dense (nf, nf) tangent
or the data of its CSC matrix.

``Model.internal_forces`` and ``newton.assemble_tangent`` use it when numba is available (extra
``fast``, unless ``BENDACT_NO_NUMBA=1``); their NumPy code stays the reference and the fallback. On
the models of the optimiser (tens of elements) the NumPy way of an iterate — gather the element
states, call the group, check and copy its arrays, ravel, select the free entries, concatenate,
bincount — costs several times the element arithmetic; here each group makes one call of its
compiled pass (gather + element loop + scatter) per request:

* rods (:class:`~.elements.beam_gem.BeamGEM`): ``elements/_rod_kernel._assemble``;
* struts and cables (:class:`~.elements.truss.Truss`, :class:`~.elements.cable.Cable`):
  ``elements/_axial_kernel._assemble``;
* any other group (rigid links, groups with a central-difference tangent, duck-typed groups, and
  every wrapper that is not the solver's ``ParametricGroup``) is evaluated by its own methods and
  only its scatter is compiled (:func:`_scatter_tangent_loop` here, the force scatter of
  ``_kinematics_kernel``).

A ``ParametricGroup`` (jacks and bordered unknowns of the stages) is resolved to its ``current``
group at every call (``set_parameters`` replaces it between iterates).

Same bits as the NumPy path on the same element kernels: the element loops are the ones the
groups' methods run, and every scatter adds its entries in np.bincount's order (rows, then
elements, groups in turn; tangent entries (i, j, e) as ``assemble_tangent`` selects them), each
sum starting from zero. The forces and the tangent are separate requests: a tangent is computed
only when asked for (the converged iterate and the trial states of a line search need none). The
tangent of a Newton iterate is asked for at the state whose forces were measured last: the rod
pass keeps, per Model, the element states of its last force pass and their force-part results
(Λr, Θ, n, m), and a tangent pass at exactly those states (compared in the kernel; the reference
arrays by identity) starts from them instead of recomputing them — the same numbers.

The compiled group passes live beside the element loops they call (numba's disk cache does not see
changes in another file), so the scatter loops have a copy in each kernel file; the tests check
every copy against np.bincount.
"""

from __future__ import annotations

import operator
import threading
from types import SimpleNamespace

import numpy as np

from bendact_cli.mechanics._compiled import LazyKernel, njit

ROD, AXIAL = 1, 2

#: element group class -> (kind, function(group) -> the reference arrays of its compiled pass);
#: exact classes only (a subclass or a wrapper may change the forces or the tangent)
_KINDS: dict = {}


def register(cls, kind: int, args) -> None:
    """Declare ``cls`` (exact type) evaluated by the compiled pass ``kind`` (ROD: args(group) ->
    (L0, K0, G0, CG, CK); AXIAL: -> (mode, EA, L0, T, slack_fraction))."""
    _KINDS[cls] = (kind, args)


def _scatter_tangent_loop(pairs, kpos, K, out):  # pragma: no cover - compiled
    """out[kpos[k, e]] += K[i, j, e] for the entry pairs (i, j) = divmod(pairs[k], 12) (increasing)
    and the elements e, where kpos >= 0: np.bincount's order of the entries ``assemble_tangent``
    selects ((i, j, e)), so the same bits (the kernel files' ``_scatter_tangent``, for the groups
    without a compiled pass)."""
    m = K.shape[2]
    for k in range(pairs.shape[0]):
        i = pairs[k] // 12
        j = pairs[k] - 12 * i
        for e in range(m):
            p = kpos[k, e]
            if p >= 0:
                out[p] += K[i, j, e]


def _build():
    from bendact_cli.mechanics import _kinematics_kernel as _kk
    from bendact_cli.mechanics.elements import _axial_kernel as _ak
    from bendact_cli.mechanics.elements import _rod_kernel as _rk

    rod, axial, kk = _rk.assembly(), _ak.assembly(), _kk.kernels()
    if rod is None or axial is None or kk is None:
        raise RuntimeError("a compiled kernel did not build")
    return SimpleNamespace(rod=rod.assemble, axial=axial.assemble, scatter=kk.scatter,
                           scatter_tangent=njit(_scatter_tangent_loop))


#: the compiled passes (rod, axial, scatter, scatter_tangent), or None (numba missing,
#: ``BENDACT_NO_NUMBA=1``, or a build failed: the NumPy path)
kernels = LazyKernel(_build)

# (placeholders of the arguments a request does not use: never written)
_NO_IDX = np.zeros((1, 1), np.int64)
_NO_TOTAL = np.zeros(1)
_NO_PEAK = np.zeros(4)
_NO_PAIRS = np.zeros(0, np.int64)
_NO_KPOS = np.full((1, 1), -1, np.int64)
_NO_OUT = np.zeros(1)


class Topology:
    """What the assembly of a mesh needs that depends on its node numbers only: per group with
    elements the end nodes a, b (m,) and the force scatter indices (12, m) into the (6, n)
    row-major array, and the tangent positions per set of free DoFs (:meth:`tangent_maps`).
    Kept per mesh (every stage and path makes a new Model of the same mesh)."""

    def __init__(self, n, nodes, scatter):
        self.n = n
        self.ends = [(np.ascontiguousarray(nd[0], dtype=np.intp), np.ascontiguousarray(nd[1], dtype=np.intp),
                      np.ascontiguousarray(ix, dtype=np.int64)) for nd, ix in zip(nodes, scatter)]
        self._maps: dict = {}

    def tangent_maps(self, free_idx, nf: int, dense: bool):
        """(per group (pairs (P,) int64, positions (P, m) int64), output size, CSC layout (indices,
        indptr) or None) for the free DoFs ``free_idx`` (node-major flat DoF numbers 6 k + d,
        increasing). ``pairs``: the entries i 12 + j (increasing) of the (12, 12) element tangent that
        reach a free row and column at some element; ``positions``: where each lands in the flat
        output (-1: a held DoF, dropped) — the dense (nf, nf) C-order index r nf + c, or the slot of
        the CSC data (the canonical layout: columns, then rows, sorted)."""
        key = (np.asarray(free_idx).tobytes(), int(nf), bool(dense))
        hit = self._maps.get(key)
        if hit is not None:
            return hit
        g2f = np.full(6 * self.n, -1, np.int64)
        g2f[np.asarray(free_idx, np.int64)] = np.arange(nf)
        rows, cols = [], []
        for a, b, _ in self.ends:
            re = g2f[np.concatenate([6 * a[None, :] + np.arange(6)[:, None],
                                     6 * b[None, :] + np.arange(6)[:, None]], axis=0)]     # (12, m)
            rows.append(np.broadcast_to(re[:, None, :], (12, 12, a.size)).reshape(144, a.size))
            cols.append(np.broadcast_to(re[None, :, :], (12, 12, a.size)).reshape(144, a.size))
        valid = [(r >= 0) & (c >= 0) for r, c in zip(rows, cols)]
        if dense:
            pos = [np.where(v, r * nf + c, -1) for r, c, v in zip(rows, cols, valid)]
            size, layout = nf * nf, None
        else:
            keys = [np.where(v, c * nf + r, -1) for r, c, v in zip(rows, cols, valid)]
            uniq = np.unique(np.concatenate([k[v] for k, v in zip(keys, valid)])) if keys else np.zeros(0, np.int64)
            pos = [np.where(v, np.searchsorted(uniq, k), -1) for k, v in zip(keys, valid)]
            indptr = np.searchsorted(uniq // max(nf, 1), np.arange(nf + 1))
            size, layout = uniq.size, ((uniq % max(nf, 1)).astype(np.int32), indptr.astype(np.int32))
        maps = []
        for p, v in zip(pos, valid):
            pairs = np.flatnonzero(v.any(axis=1)).astype(np.int64)
            maps.append((pairs, np.ascontiguousarray(p[pairs], dtype=np.int64)))
        hit = (maps, size, layout)
        if len(self._maps) >= 8:
            self._maps.pop(next(iter(self._maps)), None)
        self._maps[key] = hit
        return hit


#: (n, node arrays' bytes) -> Topology
_TOPOLOGIES: dict = {}
_TOPOLOGY_SIZE = 64


def topology(n: int, nodes, scatter) -> Topology:
    """The Topology of a mesh of n nodes with groups' end nodes ``nodes`` [(2, m) ...] and force
    scatter indices ``scatter`` [(12, m) ...] (shared by the Models of one mesh)."""
    key = (n,) + tuple((nd.shape, np.ascontiguousarray(nd, dtype=np.int64).tobytes()) for nd in nodes)
    hit = _TOPOLOGIES.get(key)
    if hit is None:
        if len(_TOPOLOGIES) >= _TOPOLOGY_SIZE:
            _TOPOLOGIES.pop(next(iter(_TOPOLOGIES)), None)
        hit = _TOPOLOGIES[key] = Topology(n, nodes, scatter)
    return hit


class Plan:
    """A Model's groups with elements, each with its Topology entry: ``items`` = [(group, wrapped,
    a, b, idx, ws, ref)], ``wrapped`` True for a ParametricGroup (evaluated through its ``current``),
    ``ws`` the rod pass's state memo (42 m + 1 floats: the element states and force-part results of
    the last force pass, and a valid flag; ``_rod_kernel._assemble``) and ``ref`` [the reference
    arrays it was computed with] (compared by identity: the element groups' arrays are replaced,
    never edited in place). ``lock``: one pass at a time per Model (the memo is read and written
    whole under it; the compiled passes release the GIL). The memos are consecutive views of one
    buffer ``memo`` (``memo_offsets``: where each item's starts), which the compiled Newton loop of
    ``solvers/_plain_kernel`` takes whole."""

    def __init__(self, groups, topo: Topology):
        try:
            from bendact_cli.mechanics.solvers.bordered import ParametricGroup
        except ImportError:  # pragma: no cover - the solvers are part of the package
            ParametricGroup = ()
        self.topology = topo
        self.lock = threading.RLock()   # (re-entrant: a duck-typed group may evaluate the model itself)
        sizes = [42 * e[0].size + 1 for e in topo.ends[:len(groups)]]
        self.memo_offsets = np.concatenate([[0], np.cumsum(sizes, dtype=np.int64)]).astype(np.int64)
        self.memo = np.zeros(int(self.memo_offsets[-1]))
        self.items = [(g, isinstance(g, ParametricGroup) if ParametricGroup else False) + e
                      + (self.memo[o:o + k], [None]) for g, e, o, k in zip(groups, topo.ends, self.memo_offsets, sizes)]


def element_states(a, b, x, F):
    return x.take(a, axis=1), x.take(b, axis=1), F.take(a, axis=2), F.take(b, axis=2)


def forces(ns, plan: Plan, x, F, total, peak) -> None:
    """Add every group's end forces to total (6 n,) and their peaks to peak (4,) (compiled passes)."""
    with plan.lock:
        for g, wrapped, a, b, idx, ws, ref in plan.items:
            if wrapped:
                g = g.__dict__["current"]
            kind = _KINDS.get(type(g))
            if kind is None:
                f = g.end_forces(*element_states(a, b, x, F))
                ns.scatter(idx, np.ascontiguousarray(f, dtype=float), total, peak)
            elif kind[0] == ROD:
                args = kind[1](g)
                ref[0] = args
                ns.rod(x, F, a, b, *args, False, idx, total, peak, _NO_PAIRS, _NO_KPOS, _NO_OUT, ws)
            else:
                ns.axial(x, a, b, *kind[1](g), False, idx, total, peak, _NO_PAIRS, _NO_KPOS, _NO_OUT)


def tangent(ns, plan: Plan, x, F, maps, out, group_tangent) -> None:
    """Add every group's element tangents to ``out`` (flat dense (nf nf,) or CSC data (nnz,)) at the
    positions ``maps`` (per group (pairs, positions), :meth:`Topology.tangent_maps`);
    ``group_tangent(group, xa, xb, Ra, Rb)`` evaluates the groups without a compiled pass."""
    with plan.lock:
        for (g, wrapped, a, b, _, ws, ref), (pairs, kpos) in zip(plan.items, maps):
            if wrapped:
                g = g.__dict__["current"]
            kind = _KINDS.get(type(g))
            if kind is None:
                K = group_tangent(g, *element_states(a, b, x, F))
                ns.scatter_tangent(pairs, kpos, np.ascontiguousarray(K, dtype=float), out)
            elif kind[0] == ROD:
                args = kind[1](g)
                last = ref[0]
                if last is None or not all(map(operator.is_, args, last)):
                    ws[-1] = 0.0          # (other reference data than the memo's: not valid)
                ns.rod(x, F, a, b, *args, True, _NO_IDX, _NO_TOTAL, _NO_PEAK, pairs, kpos, out, ws)
            else:
                ns.axial(x, a, b, *kind[1](g), True, _NO_IDX, _NO_TOTAL, _NO_PEAK, pairs, kpos, out)


def bound_passes(ns, plan: Plan, maps):
    """(forces(x, F, total, peak), tangent(x, F, out)): :func:`forces` and :func:`tangent` of a plan
    whose groups all have compiled passes (no ParametricGroup: callers check), with each group's
    reference arrays taken once — for the iterations of one Newton step, in which no group changes
    (``bordered.solve_path``'s plain Newton). The same compiled calls on the same arguments, the same
    memo handling, so the same numbers; None when a group has no compiled pass."""
    rods, axials = [], []
    for (g, wrapped, a, b, idx, ws, ref), (pairs, kpos) in zip(plan.items, maps):
        kind = _KINDS.get(type(g))
        if wrapped or kind is None:
            return None
        if kind[0] == ROD:
            rods.append((a, b, kind[1](g), idx, ws, ref, pairs, kpos))
        else:
            axials.append((a, b, kind[1](g), idx, pairs, kpos))
    lock, rod, axial = plan.lock, ns.rod, ns.axial
    if len(rods) == 1 and not axials and len(plan.items) == 1:
        a, b, args, idx, ws, ref, pairs, kpos = rods[0]
        is_ = operator.is_

        def forces1(x, F, total, peak):
            with lock:
                ref[0] = args
                rod(x, F, a, b, *args, False, idx, total, peak, _NO_PAIRS, _NO_KPOS, _NO_OUT, ws)

        def tangent1(x, F, out):
            with lock:
                last = ref[0]
                if last is None or not all(map(is_, args, last)):
                    ws[-1] = 0.0
                rod(x, F, a, b, *args, True, _NO_IDX, _NO_TOTAL, _NO_PEAK, pairs, kpos, out, ws)

        return forces1, tangent1
    kinds = [ROD if _KINDS[type(g)][0] == ROD else AXIAL for g, *_ in plan.items]
    # (the groups in the plan's order: the scatter sums follow it)
    seq, ri, ai = [], 0, 0
    for k in kinds:
        if k == ROD:
            seq.append((True, rods[ri]))
            ri += 1
        else:
            seq.append((False, axials[ai]))
            ai += 1

    def forces_n(x, F, total, peak):
        with lock:
            for is_rod, e in seq:
                if is_rod:
                    a, b, args, idx, ws, ref, _, _ = e
                    ref[0] = args
                    rod(x, F, a, b, *args, False, idx, total, peak, _NO_PAIRS, _NO_KPOS, _NO_OUT, ws)
                else:
                    a, b, args, idx, _, _ = e
                    axial(x, a, b, *args, False, idx, total, peak, _NO_PAIRS, _NO_KPOS, _NO_OUT)

    def tangent_n(x, F, out):
        with lock:
            for is_rod, e in seq:
                if is_rod:
                    a, b, args, _, ws, ref, pairs, kpos = e
                    last = ref[0]
                    if last is None or not all(map(operator.is_, args, last)):
                        ws[-1] = 0.0
                    rod(x, F, a, b, *args, True, _NO_IDX, _NO_TOTAL, _NO_PEAK, pairs, kpos, out, ws)
                else:
                    a, b, args, _, pairs, kpos = e
                    axial(x, a, b, *args, True, _NO_IDX, _NO_TOTAL, _NO_PEAK, pairs, kpos, out)

    return forces_n, tangent_n
