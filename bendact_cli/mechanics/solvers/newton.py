"""Newton-Raphson static solver on the same discrete equations as dynamic relaxation.

The unknowns are the free nodal DoFs (translations u and spatial spins w, node-major order); an
iteration solves ``K Δ = r`` with ``r = λ p - f_int`` and updates ``x <- x + Δu``,
``Λ <- expm(Δw) Λ`` (eq. 47). The tangent ``K = ∂f_int/∂(u, w)`` is taken element by element: a
group's analytic ``tangent(xa, xb, Ra, Rb)`` if it has one (the Reissner-Simo rods: ``BeamGEM.tangent``),
otherwise central differences of its
``end_forces`` with respect to the 12 element DoFs, evaluated for all elements at once (the 24
perturbed copies of the element batch go through the kernel in a single vectorised call).

Load / prescribed-motion stepping: at load level λ the nodal loads are λ p and the held DoFs are
at ``x_start + λ (x_target - x_start)`` and ``expm(λ log(Λ_target Λ_startᵀ)) Λ_start``.
:func:`solve_newton` is the bordered solver :func:`~.bordered.solve_path` with no unknowns (m = 0):
ONE stepping implementation (secant or last-state predictor, plain Newton then a line-search retry with a rotation
cap, step halving, the stability watch). Its load steps are solve_path's ``levels`` (each tried as one
step first, a failed step halved and the failed targets retried in turn), ``max_cuts`` halvings of a
load step set ``min_step``.

Linear solve: the tangent is assembled dense up to ``DENSE_LIMIT`` free DoFs, CSC above; each
pattern's factorisation is chosen once by an operation count (:mod:`.banded`): dense LAPACK LU, the
band LU (gbtrf on the narrowest of the natural, reverse Cuthill-McKee and breadth-first numberings of
the free DoFs — a rod is a band of half-width 5 planar / 11 spatial) or SuperLU. All keep the zero-pivot test (min / max |U_ii| <= 1e-13)
and the sign of det K.

Convergence: relative residual ``max(|r_f|∞, |r_m|∞ / Lc) / scale <= tol`` with Lc the mean
element length and ``scale = max(|λ p|, max |element end force|)`` (moments divided by Lc), i.e.
the out-of-balance force relative to the largest force in the structure. Out-of-balance forces
below the rounding floor ``10 eps k_max |x|_max`` count as zero (stiff axial springs make the
element forces of nearly inextensible rods uncertain at that level).
"""

from __future__ import annotations

import math
import time

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import _assembly_kernel as _asm
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.solvers import banded
from bendact_cli.mechanics.solvers import _newton_kernel as _nk
from bendact_cli.mechanics.solvers import _plain_kernel as _pk
from bendact_cli.mechanics.solvers.result import SolverResult

__all__ = ["solve_newton", "impose_prescribed", "roundoff_floor", "element_tangent_fd", "assemble_tangent", "find_mechanism",
           "DENSE_LIMIT", "FD_STEP", "LINEAR_SOLVER"]

#: tangents with at most this many free DoFs are assembled as dense arrays, larger ones as CSC
#: matrices; each pattern's factorisation is then chosen by an operation count (:mod:`.banded`):
#: dense LAPACK LU or the band LU (on a bandwidth-reducing numbering) for a dense K, the band LU or
#: SuperLU (single-threaded) for a CSC K
DENSE_LIMIT = 150
#: the factorisation of the Newton tangent: "auto" (by the operation count of :func:`.banded.choose`),
#: "lu" (dense LAPACK LU for a dense K, SuperLU for a CSC K: the choice before the band LU existed) or
#: "banded" (the band LU wherever K has a pattern)
LINEAR_SOLVER = "auto"
#: relative step of the central differences (≈ cube root of machine epsilon)
FD_STEP = 6e-6

_UNIT = np.eye(3)


def element_tangent_fd(group, xa, xb, Ra, Rb, step: float = FD_STEP, active=None) -> np.ndarray:
    """Numerical tangent (12, 12, n_el) of ``group.end_forces`` by central differences.

    Column k is ∂f/∂q_k for the element DoFs q = [u_i, w_i, u_j, w_j] (spins applied as
    ``expm(±h e_k) Λ``). Translation steps are ``step * chord length``, rotation steps ``step`` rad.
    ``active`` (indices in 0..11, default all) restricts the perturbed DoFs: the other columns are
    zero (a planar model needs 6 of the 12, i.e. half the kernel work).
    If the group sets ``batch_tiling = True`` its kernel is called once on a batch of 2 x len(active)
    x n_el perturbed elements; otherwise once per perturbation (each still vectorised over elements).
    """
    m = xa.shape[1]
    cols = np.arange(12) if active is None else np.asarray(active, int)
    reps = 2 * cols.size
    d = xb - xa
    L = np.sqrt(np.einsum("in,in->n", d, d))
    hu = step * np.where(L > 0, L, 1.0)
    hw = step
    XA = np.repeat(xa[:, None, :], reps, axis=1)
    XB = np.repeat(xb[:, None, :], reps, axis=1)
    RA = np.repeat(Ra[:, :, None, :], reps, axis=2)
    RB = np.repeat(Rb[:, :, None, :], reps, axis=2)
    for j, q in enumerate(cols):
        end, comp = divmod(int(q), 6)
        for c, sign in ((2 * j, 1.0), (2 * j + 1, -1.0)):
            if comp < 3:
                (XA if end == 0 else XB)[comp, c] += sign * hu
            else:
                Q = rot.expm_so3(_UNIT[:, comp - 3] * (sign * hw))
                (RA if end == 0 else RB)[:, :, c] = np.einsum("ij,jkn->ikn", Q, Ra if end == 0 else Rb)
    if getattr(group, "batch_tiling", False):
        f = group.end_forces(XA.reshape(3, reps * m), XB.reshape(3, reps * m),
                             RA.reshape(3, 3, reps * m), RB.reshape(3, 3, reps * m)).reshape(12, reps, m)
    else:
        f = np.stack([group.end_forces(XA[:, c], XB[:, c], RA[:, :, c], RB[:, :, c]) for c in range(reps)], axis=1)
    h = np.where((cols % 6 < 3)[:, None], hu[None, :], hw)          # (len(cols), m)
    K = np.zeros((12, 12, m))
    K[:, cols, :] = (f[:, 0::2] - f[:, 1::2]) / (2.0 * h[None, :, :])
    return K


def _group_tangent(group, xa, xb, Ra, Rb):
    if hasattr(group, "tangent"):
        return np.asarray(group.tangent(xa, xb, Ra, Rb), float)
    return element_tangent_fd(group, xa, xb, Ra, Rb)


class _Pattern:
    """Free-DoF numbering and precomputed scatter indices of the tangent.

    The index arrays depend only on the topology (element node numbers per group) and the free DoFs:
    they are kept in a small cache keyed by those, so the stages of a staged analysis (each with its
    own Model, the same mesh) and repeated solves share them; the groups themselves are bound anew."""

    _cache: dict = {}
    _CACHE_SIZE = 32

    def __init__(self, model, free):
        n = model.n_nodes
        self.n = n
        # (each group's nodes read once: a parametric group delegates the attribute)
        with_nodes = [(g, np.asarray(g.nodes)) for g in model.groups]
        with_nodes = [gn for gn in with_nodes if gn[1].shape[1] > 0]
        groups = [g for g, _ in with_nodes]
        key = (n, np.asarray(free, bool).tobytes(),
               tuple(np.ascontiguousarray(nodes, dtype=np.int64).tobytes() for _, nodes in with_nodes))
        hit = _Pattern._cache.get(key)
        if hit is None:
            hit = self._build(n, free, groups)
            if len(_Pattern._cache) >= _Pattern._CACHE_SIZE:
                _Pattern._cache.pop(next(iter(_Pattern._cache)))
            _Pattern._cache[key] = hit
        self.free_idx, self.nf, index, self._layout_box, self.idx6, self.dense_keys, self._band_box = hit
        self.dense = self.nf <= DENSE_LIMIT
        self.groups = [(g,) + ix for g, ix in zip(groups, index)]

    @classmethod
    def of(cls, model, free):
        """The pattern of ``model`` with the free DoFs ``free`` (6, n) bool, kept on the model (its
        ``_cache``) for its next solves: the same object while ``free`` is the same array (the model's
        read-only ``free_dofs()``) and ``DENSE_LIMIT`` the same (its groups never change)."""
        cache = getattr(model, "_cache", None)
        if cache is None:
            return cls(model, free)
        kept = cache.get("pattern")
        if kept is not None and kept[0] is free and kept[1] == DENSE_LIMIT:
            return kept[2]
        pat = cls(model, free)
        if not free.flags.writeable:   # (an array the caller may change in place is not a key)
            cache["pattern"] = (free, DENSE_LIMIT, pat)
        return pat

    @staticmethod
    def _build(n, free, groups):
        flat_free = np.asarray(free, bool).T.ravel()    # node-major: 6 k + d
        free_idx = np.flatnonzero(flat_free)
        nf = free_idx.size
        g2f = np.full(6 * n, -1)
        g2f[free_idx] = np.arange(nf)
        index = []
        for g in groups:
            nodes = np.asarray(g.nodes, int)
            gd = np.concatenate([6 * nodes[0][None, :] + np.arange(6)[:, None],
                                 6 * nodes[1][None, :] + np.arange(6)[:, None]], axis=0)   # (12, m)
            re = g2f[gd]
            rows = np.broadcast_to(re[:, None, :], (12, 12, nodes.shape[1]))
            cols = np.broadcast_to(re[None, :, :], (12, 12, nodes.shape[1]))
            sel = np.flatnonzero(((rows >= 0) & (cols >= 0)).ravel())
            r = rows.ravel()[sel]
            c = cols.ravel()[sel]
            index.append((sel, r, c, r * nf + c))
        # the free DoFs as flat indices of a (6, n) C-ordered array (d n + k for DoF 6 k + d): reduce /
        # expand index the nodal arrays directly instead of copying their transpose
        idx6 = (free_idx % 6) * n + free_idx // 6
        # the dense scatter keys of all groups, concatenated once (the order of ``index``)
        dense_keys = np.concatenate([ix[3] for ix in index]) if index else np.zeros(0, np.int64)
        return free_idx, nf, index, [None], idx6, dense_keys, [None]

    @property
    def _csc_layout(self):
        """(inverse, indices, indptr, nnz) of the CSC layout of K's structural entries (computed once
        per pattern): ``inverse`` maps the concatenated per-group entries to the CSC data."""
        if self._layout_box[0] is None:
            r = np.concatenate([g[2] for g in self.groups]) if self.groups else np.zeros(0, int)
            c = np.concatenate([g[3] for g in self.groups]) if self.groups else np.zeros(0, int)
            keys, inverse = np.unique(c.astype(np.int64) * self.nf + r, return_inverse=True)
            indptr = np.searchsorted(keys // self.nf, np.arange(self.nf + 1))
            self._layout_box[0] = (inverse, (keys % self.nf).astype(np.int32), indptr.astype(np.int32), keys.size)
        return self._layout_box[0]

    def _band(self):
        """(BandPlan, the operation-count choice for this pattern's assembly format), computed once
        (cached with the pattern; the choice per format: DENSE_LIMIT may differ between calls)."""
        if self._band_box[0] is None:
            _, indices, indptr, _ = self._csc_layout
            cols = np.repeat(np.arange(self.nf), np.diff(indptr))
            self._band_box[0] = (banded.BandPlan(self.nf, indices, cols, layout=(indices, indptr)), {})
        plan, choice = self._band_box[0]
        method = choice.get(self.dense)
        if method is None:
            method = choice[self.dense] = banded.choose(plan, self.dense)
        return plan, method

    @property
    def band_plan(self) -> banded.BandPlan:
        """Ordering, half-bandwidths and gather indices of the band LU (:class:`.banded.BandPlan`)."""
        return self._band()[0]

    @property
    def solver(self) -> str:
        """The factorisation of this pattern's tangents: "dense" (LAPACK getrf), "banded" (gbtrf on
        the band numbering) or "sparse" (SuperLU), by ``LINEAR_SOLVER`` (default: the operation count
        of :func:`.banded.choose`)."""
        if LINEAR_SOLVER == "lu":
            return "dense" if self.dense else "sparse"
        if self.nf == 0:
            return "dense" if self.dense else "sparse"
        if LINEAR_SOLVER == "banded":
            return "banded"
        return self._band()[1]

    def csc(self, vals) -> sp.csc_matrix:
        """CSC matrix (nf, nf) from the concatenated per-group entry values (in the order of
        ``self.groups``' (r, c) index arrays; duplicates summed). The sparsity layout is computed
        once per pattern, so each assembly is a bincount, not a COO -> CSC conversion."""
        inverse, indices, indptr, nnz = self._csc_layout
        data = np.bincount(inverse, weights=vals, minlength=nnz)
        return sp.csc_matrix((data, indices, indptr), shape=(self.nf, self.nf))

    def reduce(self, v6n):
        """Free-DoF vector (nf,) (node-major order) of a nodal array (6, n)."""
        if type(v6n) is np.ndarray:   # (np.take's own call on an array, without its wrapper)
            return v6n.take(self.idx6)
        return np.take(v6n, self.idx6)

    def reduce_columns(self, v6nm):
        """(nf, m) of an array (6, n, m) (m nodal vectors)."""
        return v6nm.reshape(6 * self.n, -1)[self.idx6]

    def expand(self, dq):
        """Nodal array (6, n) (C-ordered) of a free-DoF vector (nf,), zero at the held DoFs."""
        full = np.zeros((6, self.n))
        full.ravel()[self.idx6] = dq
        return full


def assemble_tangent(model, x, frames, pattern: _Pattern | None = None):
    """Tangent stiffness restricted to the free DoFs: dense (nf, nf) array or CSC sparse matrix.

    With the compiled kernels (numba) each group adds its element tangents straight into the
    matrix (or the CSC data) in one compiled pass (:mod:`..._assembly_kernel`): the same entries in
    the same order as the NumPy path below (np.bincount of the selected entries), so the same bits."""
    if pattern is None:
        pattern = _Pattern(model, model.free_dofs())
    nf = pattern.nf
    k = _asm.kernels()
    if k is not None:
        plan = model._assembly_plan()
        # the positions of the entries, per mesh and free DoFs (kept on the pattern for its next calls)
        maps = pattern.__dict__.get("_assembly_maps")
        if maps is None or maps[0] is not plan.topology:
            maps = (plan.topology, plan.topology.tangent_maps(pattern.free_idx, nf, pattern.dense))
            pattern._assembly_maps = maps
        positions, size, layout = maps[1]
        out = np.zeros(size)
        _asm.tangent(k, plan, np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(frames, dtype=float),
                     positions, out, _group_tangent)
        if layout is None:
            return out.reshape(nf, nf)
        return sp.csc_matrix((out, layout[0], layout[1]), shape=(nf, nf))
    if pattern.dense:
        # one scatter of all groups' entries (duplicates summed by bincount, in the same order)
        vals = [_group_tangent(g, *model.element_states(x, frames, g)).ravel()[sel]
                for g, sel, _, _, _ in pattern.groups]
        if not vals:
            return np.zeros((nf, nf))
        vals = np.concatenate(vals) if len(vals) > 1 else vals[0]
        return np.bincount(pattern.dense_keys, weights=vals, minlength=nf * nf).reshape(nf, nf)
    vals = [_group_tangent(g, *model.element_states(x, frames, g)).ravel()[sel]
            for g, sel, _, _, _ in pattern.groups]
    return pattern.csc(np.concatenate(vals) if vals else np.zeros(0))


class _Singular(Exception):
    pass


def check_pivots(u_diagonal) -> None:
    """_Singular when the smallest |U_ii| of an LU's diagonal (nf,) is at most 1e-13 of the largest
    (the zero-pivot test of every Newton factorisation: dense, band, SuperLU, bordered)."""
    dU = np.abs(u_diagonal)
    if dU.size:
        lo, hi = dU.min(), dU.max()
        if lo <= 1e-13 * hi:   # (an all-zero U: NaN, as the compiled path reports it)
            raise _Singular(f"zero pivot (min/max pivot {lo / hi if hi else math.nan:.1e})")


def _parity(perm) -> float:
    """Sign (+1 / -1) of a permutation array: (-1)^(n - number of cycles); the cycles are labelled by
    their smallest index with pointer doubling (log2 n vectorised passes, no loop over the entries)."""
    p = np.asarray(perm, np.int64)
    label = np.arange(p.size)
    step = p.copy()
    for _ in range(max(1, int(np.ceil(np.log2(max(p.size, 2)))) + 1)):
        label = np.minimum(label, label[step])
        step = step[step]
    cycles = int(np.count_nonzero(label == np.arange(p.size)))
    return -1.0 if (p.size - cycles) % 2 else 1.0


#: LAPACK's LU (dgetrf / dgetrs) called directly: scipy's lu_factor / lu_solve wrappers (array-API
#: dispatch, argument checks, a warning filter) cost more than the factorisation of a 100 x 100 tangent
_GETRF, _GETRS = sla.get_lapack_funcs(("getrf", "getrs"), dtype=np.float64)


def lu_dense(J, pattern=None):
    """LU of a dense square matrix J (nf, nf) by LAPACK getrf with partial pivoting: (lu, piv) as
    scipy's ``lu_factor``. Raises _Singular on non-finite entries or a pivot below 1e-13 of the
    largest (in magnitude). ``pattern`` (the :class:`_Pattern` of J, a tangent): when its solver is
    "banded", the band LU instead — (:class:`.banded.BandLU`, its pivots), which
    :func:`lu_solve_dense` takes the same way."""
    if pattern is not None and _method(pattern) == "banded":
        lu = banded.band_factor(J, pattern.band_plan, _Singular)
        return lu, lu.piv
    k = _nk.kernels()
    if k is not None and type(J) is np.ndarray and J.dtype == np.float64 and J.ndim == 2:
        # the same dgetrf on the same Fortran copy, with the finiteness and pivot tests, in one compiled call
        finite, lu, piv, info, singular, lo, hi = k.lu_factor(J)
        if not finite:
            raise _Singular("non-finite tangent")
        if singular:   # (an all-zero U: 0/0 is NaN, as NumPy's division prints it)
            raise _Singular(f"zero pivot (min/max pivot {lo / hi if hi else math.nan:.1e})")
        return lu, piv
    if not np.isfinite(J).all():
        raise _Singular("non-finite tangent")
    lu, piv, info = _GETRF(J)
    if info < 0:  # pragma: no cover - an argument error of the wrapper
        raise ValueError(f"illegal value in argument {-info} of getrf")
    check_pivots(lu.diagonal())
    return lu, piv


def lu_solve_dense(lu, piv, r):
    """Solve with the factors of :func:`lu_dense` (dense or band): r (nf,) or (nf, k)."""
    if isinstance(lu, banded.BandLU):
        return lu.solve(r)
    x, info = _GETRS(lu, piv, r)
    if info != 0:  # pragma: no cover - an argument error of the wrapper
        raise ValueError(f"illegal value in argument {-info} of getrs")
    return x


def _method(dense) -> str:
    """The factorisation named by a solve's ``dense`` argument: a bool (True: dense LU, False:
    SuperLU) or the tangent's :class:`_Pattern` (its ``solver``)."""
    if dense is True or dense is False:
        return "dense" if dense else "sparse"
    if isinstance(dense, _Pattern):
        return dense.solver
    return "dense" if dense else "sparse"


def _solve(K, r, dense, det_sign=None):
    """Solve K x = r. ``dense``: True (dense LAPACK LU), False (SuperLU) or the :class:`_Pattern` of
    K (its ``solver``: dense, band LU of :mod:`.banded` or SuperLU). ``det_sign`` (a list): the sign of
    det K from the LU (pivots' parity x signs of U's diagonal) is appended — free, and it flips when
    an eigenvalue crosses zero (the stability watch of the iterates); sparse: from SuperLU's
    permutations and U; banded: gbtrf's interchanges and U (the symmetric permutation of the band
    numbering leaves det K unchanged)."""
    method = _method(dense)
    if method == "banded":
        return banded.band_factor(K, dense.band_plan, _Singular, det_sign).solve(r)
    if method == "dense":
        if det_sign is None:
            return lu_solve_dense(*lu_dense(K), r)
        if not np.isfinite(K).all():
            raise _Singular("non-finite tangent")
        lu, piv, info = _GETRF(K)
        if det_sign is not None:
            swaps = int(np.count_nonzero(piv != np.arange(piv.size)))
            det_sign.append((-1.0) ** swaps * float(np.prod(np.sign(lu.diagonal()))))
        check_pivots(lu.diagonal())
        return lu_solve_dense(lu, piv, r)
    try:
        lu = spla.splu(K.tocsc())
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise _Singular(str(exc)) from None
    if det_sign is not None:   # Pr K Pc = L U, L unit lower: sign det K = parities x signs of diag U
        det_sign.append(_parity(lu.perm_r) * _parity(lu.perm_c) * float(np.prod(np.sign(lu.U.diagonal()))))
    check_pivots(lu.U.diagonal())
    return lu.solve(r)


def impose_prescribed(t, x, F, held_t, x_start, x_target, frame_nodes, v_frames, F_start):
    """State (x (3, n), F (3, 3, n)) with the held DoFs at path parameter ``t`` in [0, 1]: held
    translations ``held_t`` (3, n) at x_start + t (x_target - x_start), prescribed frames of
    ``frame_nodes`` (n,) bool at exp(t v) F_start (v (3, k) the log of the frames' total turn).
    Copies; the inputs are not changed."""
    x = x.copy()
    F = F.copy()
    x[held_t] = (x_start + t * (x_target - x_start))[held_t]
    if np.any(frame_nodes):
        F[:, :, frame_nodes] = rot.rotate_frames(t * v_frames, F_start[:, :, frame_nodes])
    return x, F


def find_mechanism(model, x=None, frames=None, tol: float = 1e-10):
    """Raise DesignError if the tangent at (x, frames) (default: the initial state with the targets
    applied) is singular, naming the node and DoF that move most in the zero-stiffness mode."""
    x = model.target_positions(model.positions if x is None else x)
    frames = model.target_frames(model.frames if frames is None else frames)
    pat = _Pattern(model, model.free_dofs())
    if pat.nf == 0:
        return
    K = assemble_tangent(model, x, frames, pat)
    K = K.toarray() if sp.issparse(K) else K
    Kd = np.abs(np.diag(K))
    scale = np.where(Kd > 0, 1.0 / np.sqrt(np.where(Kd > 0, Kd, 1.0)), 1.0)
    Ks = scale[:, None] * K * scale[None, :]
    u, s, vt = np.linalg.svd(Ks)
    if s[-1] <= tol * s[0]:
        mode = pat.expand(vt[-1] * scale)
        node = int(np.argmax(np.abs(mode).max(axis=0)))
        dof = ("ux", "uy", "uz", "wx", "wy", "wz")[int(np.argmax(np.abs(mode[:, node])))]
        raise DesignError(f"the supports leave a rigid-body mechanism (zero-stiffness mode, largest at node "
                          f"{node} {dof}); hold more DoFs", key="supports")


def roundoff_floor(model, x) -> float:
    """Smallest meaningful out-of-balance force [N]: 10 eps k_max |x|_max, the rounding error of
    element forces computed from positions of magnitude |x| with stiffness k_max [N/m]."""
    k = _translation_stiffness_max(model)
    # (kept on the model for the state it was taken at, as bytes, while k is the model's for good: a
    # model of frozen groups solved again from the same state)
    cache = getattr(model, "_cache", None)
    kept = None if cache is None else cache.get("floor")
    final = cache is not None and cache.get("kmax", (0, 0, False))[2]
    if kept is not None and final and type(x) is np.ndarray and x.dtype == np.float64 and kept[0] == x.shape \
            and kept[1] == x.tobytes():
        return kept[2]
    floor = 10.0 * _EPS * k * max(float(np.abs(x).max(initial=0.0)), model.characteristic_length())
    if final and type(x) is np.ndarray and x.dtype == np.float64:
        cache["floor"] = (x.shape, x.tobytes(), floor)
    return floor


_EPS = float(np.finfo(float).eps)
#: (n_nodes, id of each group) -> (the groups, k_max) of models whose groups are all frozen dataclasses
#: (their data are replaced only by making new groups): the stages and load cases of a staged analysis,
#: and repeated solves, share their element groups
_STIFFNESS_MAX: dict = {}
_STIFFNESS_MAX_SIZE = 16


def _translation_stiffness_max(model) -> float:
    """max of ``model.nodal_stiffness()[:3]`` [N/m] (0 without elements), kept while the element groups
    are the same frozen groups (their identities and the node count: the same assembled stiffness).

    A solver wrapper (``ParametricGroup``, ``ActiveDofTangent``) counts as the group it delegates to at
    the call (its ``current`` / ``group``: ``nodal_stiffness`` is that group's), so a jack's stage is kept
    until ``set_parameters`` replaces its group. Kept on the model (its ``_cache``, checked against the
    groups' identities) and in a small table across models (the stages and load cases of a staged
    analysis, and repeated solves, share their element groups; the table holds the groups, so their ids
    stay unique while kept)."""
    cache = getattr(model, "_cache", None)
    kept = None if cache is None else cache.get("kmax")
    if kept is not None and kept[2]:   # (frozen groups, no wrappers: the model's groups never change)
        return kept[1]
    groups = tuple(_stiffness_owner(g) for g in model.groups)
    n = model.n_nodes
    frozen = all(getattr(getattr(type(g), "__dataclass_params__", None), "frozen", False) for g in groups)
    if frozen:
        if kept is not None and len(kept[0]) == len(groups) and all(a is b for a, b in zip(kept[0], groups)):
            return kept[1]
        key = (n,) + tuple(id(g) for g in groups)
        hit = _STIFFNESS_MAX.get(key)   # (one read: the table may change meanwhile in another thread)
        if hit is not None and all(a is b for a, b in zip(hit[0], groups)):
            k = hit[1]
        else:
            k = float(model.nodal_stiffness()[:3].max(initial=0.0))
            if len(_STIFFNESS_MAX) >= _STIFFNESS_MAX_SIZE:
                _STIFFNESS_MAX.pop(next(iter(_STIFFNESS_MAX)), None)
            _STIFFNESS_MAX[key] = (groups, k)
        if cache is not None:
            cache["kmax"] = (groups, k, all(a is b for a, b in zip(groups, model.groups)))
        return k
    return float(model.nodal_stiffness()[:3].max(initial=0.0))


def _stiffness_owner(g):
    """The group whose ``nodal_stiffness`` a solver wrapper returns (itself for any other group)."""
    bo = _bordered()
    while True:
        if type(g) is bo.ParametricGroup:
            g = g.__dict__["current"]
        elif type(g) is bo.ActiveDofTangent:
            g = g.__dict__["group"]
        else:
            return g


class _AtFloor(float):
    """A relative residual whose out-of-balance force is at the rounding floor: its value is the
    residual actually reached (reported as it is), and it passes any tolerance test ``res <= tol``
    because no smaller residual is reachable in double precision."""

    def __le__(self, other):
        return True


def _measure(model, x, F, loads, lam, free6, Lc, floor=0.0, load_max=None, forces=None):
    """Relative residual and the residual (6, n) at (x, F).

    scale = max(|λ p|, |element end forces|) with moments divided by Lc; the out-of-balance
    force below ``floor`` (rounding) counts as zero. ``load_max``: (max |p_f|, max |p_m|) of ``loads``
    when the caller has them (a Newton step evaluates the same loads at every iterate). ``forces``:
    ``model.internal_forces(x, F, return_scale=True)`` when the caller has it (not changed here)."""
    f_int, scale_forces = model.internal_forces(x, F, return_scale=True) if forces is None else forces
    # r, its row maxima and the measure in one pass (compiled, or NumPy: _newton_kernel.residual)
    num, r, _ = _nk.residual(loads, lam, f_int, ~free6, _NO_INDEX, Lc)
    return _relative(num, lam, load_maxima(loads) if load_max is None else load_max, scale_forces, Lc, floor), r


_NO_INDEX = np.zeros(0, np.intp)


def _relative(num, lam, load_max, scale_forces, Lc, floor):
    """The relative residual of an out-of-balance measure ``num`` [N] (max |r_f|, max |r_m| / Lc):
    num / max(|λ| max |p_f|, max element end force, (|λ| max |p_m|, max end moment) / Lc), an
    :class:`_AtFloor` when num <= ``floor``; 0 or inf when that scale is zero. (|λ p| = |λ| |p|
    exactly: rounding is monotonic; the maxima are combined in Python: tiny arrays.)"""
    pf, pm = load_max
    sf, sm = scale_forces
    scale = max(abs(lam) * pf, sf, abs(lam) * pm / Lc, sm / Lc)
    if scale == 0.0:
        return 0.0 if num <= floor else np.inf
    if num <= floor:   # at the rounding floor: converged, the residual reached is reported as it is
        return _AtFloor(num / scale)
    return num / scale


def _measure_free(model, x, F, loads, held6, idx6, Lc, floor, load_max, forces=None):
    """:func:`_measure` under the loads ``loads`` (λ = 1) with the held DoFs given as ``held6``
    (6, n) bool and the free-DoF indices ``idx6`` of the tangent pattern: (relative residual,
    r (6, n), r on the free DoFs (nf,), the out-of-balance measure num [N]) — the Newton loop's
    residual, its right-hand side and the measure its divergence test bounds."""
    f_int, scale_forces = model.internal_forces(x, F, return_scale=True) if forces is None else forces
    num, r, rf = _nk.residual(loads, 1.0, f_int, held6, idx6, Lc)
    return _relative(num, 1.0, load_max, scale_forces, Lc, floor), r, rf, num


def load_maxima(loads):
    """(max |p_f|, max |p_m|) [N, N m] of nodal loads (6, n)."""
    if not loads.shape[1]:
        return 0.0, 0.0
    out = _nk.load_maxima(loads)   # (the compiled pass: the same maxima, NaN the same)
    if out is not None:
        return out
    pl = np.maximum.reduce(np.abs(loads), axis=1).tolist()   # (.max(axis=1) without its wrapper)
    if math.isnan(sum(pl)):
        return math.nan, math.nan
    return max(pl[0], pl[1], pl[2]), max(pl[3], pl[4], pl[5])


def _merit(r, Lc):
    """Absolute residual norm (forces [N], moments / Lc) for the line search."""
    q = np.einsum("in,in->i", r, r).tolist()   # the 6 rows' sums of squares in one pass
    return math.sqrt(q[0] + q[1] + q[2] + (q[3] + q[4] + q[5]) / (Lc * Lc))


def solve_newton(model, x0=None, frames0=None, *, load_steps=(1.0,), tol: float = 1e-8,
                 max_iterations: int = 50, line_search: bool = True, adaptive: bool = True,
                 max_cuts: int = 12, max_rotation: float = np.inf, record_energy: bool = True,
                 extrapolate: bool = True, stability: str = "auto", critical_rtol: float = 1e-3,
                 **unknown) -> SolverResult:
    """Static equilibrium by Newton-Raphson with load / prescribed-motion stepping.

    Parameters
    ----------
    model: Model
    x0, frames0: initial state (3, n), (3, 3, n); default the model's positions/frames.
    load_steps: int N (λ = 1/N, 2/N, ..., 1) or an increasing sequence of load factors ending at
        the final value (e.g. (0.5, 0.75, 1.0) for loads 300/450/600 of 600).
    tol: relative residual tolerance (see module docstring).
    max_iterations: per load step.
    line_search: if a step fails with plain Newton, retry it with Crisfield's line search on s(α) = Δ·r(x + αΔ) (accept when |s(α)| <= |s(0)|/2,
        otherwise regula falsi / bounded extrapolation, at most 4 trials).
    adaptive: halve a load step that fails to converge (at most ``max_cuts`` times in a row).
    max_rotation: cap [rad] of the nodal spin increment per iteration (the whole step is scaled;
        the line-search retry caps at min(max_rotation, 1 rad)).
    record_energy: record the strain energy at every iteration in the history.
    extrapolate: start each load step from the secant extrapolation of the last two converged
        states (positions linearly, frames through the log of their relative rotation), or from the
        last converged state when its out-of-balance norm is the smaller (solve_path's predictor
        "best": the secant overshoots where the path bends sharply, e.g. the second load step of the
        Bathe-Bolourchi bend after a first one from rest).
    stability: watching the path for critical points (:mod:`.stability`):
        ``"auto"`` (default) — a *load-controlled* solve (nonzero loads, no prescribed motion of
        the held DoFs) is watched (solve_path's watch): every converged state's tangent must keep the
        inertia of the start (n₋ of its symmetric part, LDLᵀ pivots), no step may jump to another
        branch, and the first Newton correction of a step stays in a trust region (0.2 rad, 5 % of the
        structure size: a step far beyond a limit point can otherwise leap onto the far branch) or
        keeps a positive stiffness along itself (a stable, stiffening path); a step failing the
        last is halved (its sub-steps are no snapshots), a rejected converged step starts
        the bracketing / bisection of the critical point, and a confirmed one stops the solve with
        status 2 and a message naming the kind (limit point / bifurcation) and its load factor
        (± ``critical_rtol`` relative), the last stable state returned. A solve driven by a
        prescribed motion (the elastica raised from a straight rod, the bend + twist of §3.6.3)
        may cross bifurcations on purpose — the tangent can be indefinite there and displacement
        control keeps the path unique — so it is only *reported*: the count per iteration in
        ``history["negative_eigenvalues"]`` and, when the final state is unstable, a note in the
        message. So is a solve with fixed-axis nodal moments at a node free to turn about more than
        one axis (not conservative: no energy, the inertia of the symmetric tangent is no stability
        criterion; the cantilever rolled into a circle by an end moment passes such counts).
        ``"stop"`` watches any solve, ``"report"`` only records, ``"off"`` skips it.
    critical_rtol: relative bracket width to which a critical load factor is located.

    Returns a SolverResult (status 0 converged, 1 max iterations, 2 singular tangent / diverged /
    critical point under load control, 3 step cut too small); the history has one entry per iteration.
    """
    bordered = _bordered()   # (its solve_path looked up at each call: tests and benchmarks patch it)
    if unknown:
        raise TypeError(f"solve_newton: unknown option(s) {', '.join(sorted(unknown))}")
    if stability not in ("auto", "stop", "report", "off"):
        raise DesignError(f"stability must be auto, stop, report or off (got {stability!r})", key="stability")
    t0 = time.perf_counter()
    # (solve_path copies the start state)
    x = model.positions if x0 is None else x0
    F = model.frames if frames0 is None else frames0
    if isinstance(load_steps, (int, np.integer)):
        if load_steps < 1:
            raise DesignError("load_steps must be >= 1", key="load_steps")
        levels = list(np.arange(1, int(load_steps) + 1) / int(load_steps))
    else:
        levels = [float(v) for v in load_steps]
        if not levels or any(b <= a for a, b in zip([0.0] + levels[:-1], levels)):
            raise DesignError("load_steps must be positive and increasing", key="load_steps")
    # the path of solve_path: t in [0, 1] with the loads λ p, λ = t λ_last (the prescribed motion reaches
    # its target at the last load step)
    lam_last = levels[-1]
    marks = [v / lam_last for v in levels]
    gaps = [b - a for a, b in zip([0.0] + marks[:-1], marks)]   # (the numbers of np.diff)
    loads = model.nodal_loads
    # (solve_path only reads the path's loads: the zero start kept on the model, read-only, and the loads
    # themselves when the last level is 1 — 1.0 x loads, the same numbers)
    cache = getattr(model, "_cache", None)
    zero = None if cache is None else cache.get("zero_loads")
    if zero is None or zero.shape != loads.shape:
        zero = np.zeros_like(loads)
        zero.flags.writeable = False
        if cache is not None:
            cache["zero_loads"] = zero
    path = bordered.BorderedPath(model=model, loads_start=zero, loads_end=loads if lam_last == 1.0 else lam_last * loads,
                                 target_start=_EMPTY, target_end=_EMPTY, unknowns_start=_EMPTY)

    # the curve length of every iterate is taken after the solve, in one pass over all of them (the
    # iterates are new arrays, never changed in place); so is the strain energy column without energies
    iterates = []
    keep = iterates.append
    if record_energy:
        def extra(xi, Fi):
            keep(xi)
            return {"strain_energy": model.strain_energy(xi, Fi)}
    else:
        def extra(xi, Fi):
            keep(xi)
            return _NO_COLUMNS
        # (solve_path's protocol: this record only keeps the positions, so a block of iterates (k, 3, n)
        # may be appended to ``iterates`` at once)
        extra.states = iterates

    res = bordered.solve_path(path, x, F, tol=tol, max_iterations=max_iterations, initial_step=float(gaps[0]),
                              min_step=float(min(gaps)) / 2.0 ** max_cuts if adaptive else np.inf, max_step=1.0,
                              growth=2.0, easy_iterations=max_iterations, max_rotation=max_rotation,
                              max_translation=np.inf, line_search=line_search, branch_guard=False,
                              stability=stability, critical_rtol=critical_rtol, levels=marks, extrapolate=extrapolate,
                              record=extra, singular_start="stop")
    rh = res.history
    if iterates:
        rh["curve_length"] = _curve_lengths(model, iterates)
        if not record_energy:
            nan = np.empty(rh["curve_length"].size)   # (np.full's NaNs without its wrapper)
            nan.fill(np.nan)
            rh["strain_energy"] = nan
    # (solve_path's columns are float64 arrays already: np.asarray(v, float) would return them as they are)
    hist = {k: rh[k] if k == "step" or (type(rh[k]) is np.ndarray and rh[k].dtype is _F64)
            else np.asarray(rh[k], float) for k in _KEYS if k in rh}
    if lam_last != 1.0:   # (x 1.0: the same numbers)
        hist["load_factor"] = hist["load_factor"] * lam_last
    lam = float(res.load_factor) * lam_last
    status, message = res.status, res.message
    if res.status == 0:
        message = f"converged: relative residual {res.residual:.2e} in {res.iterations} iterations"
        n_last = int(res.negative_eigenvalues[-1]) if res.negative_eigenvalues.size else 0
        if stability != "off" and n_last:
            moving = _moves(model, np.asarray(x, float), np.asarray(F, float), model.characteristic_length())
            message += (f"; the tangent at the final state has {n_last} negative eigenvalue(s): an "
                        "unstable equilibrium" + (" held by the prescribed motion" if moving else ""))
    elif res.status == 3 or (res.status == 2 and res.critical is None and "mechanism" not in res.message):
        if not adaptive:
            status = 2 if ("singular" in res.failure or "diverged" in res.failure) else 1
        else:
            status = 3
        # step cuts = halvings of the load step in which the last attempt failed
        seg = int(min(np.searchsorted(np.asarray(marks), res.failed_at - 1e-14), len(marks) - 1))
        tried = max(res.failed_at - float(res.load_factor), 1e-300)
        cuts = max(int(round(np.log2(max(gaps[seg] / tried, 1.0)))), 0)
        message = (f"Newton failed at load factor {res.failed_at * lam_last:.4g} after {cuts} step cuts: "
                   f"{res.failure}; last converged load factor {lam:.4g}")
    # Model.reactions at the returned state, from the internal forces solve_path has there
    reactions = res.internal_forces - (loads if lam == 1.0 else lam * loads)   # (1.0 x loads: the same numbers)
    np.putmask(reactions, model.free_dofs(), 0.0)   # (reactions[free] = 0.0; the model's ~held_dofs(), kept)
    return SolverResult(x=res.x, frames=res.frames, success=status == 0, status=status, message=message,
                        iterations=res.iterations, history=hist, reactions=reactions,
                        snapshots=[sn for sn, t in zip(res.snapshots, np.asarray(res.snapshot_t).tolist()) if t in marks],
                        load_factor=lam, residual=res.residual, solver="newton",
                        wall_time=time.perf_counter() - t0)


#: solve_newton's history columns in their order (negative_eigenvalues: with the stability watch)
_KEYS = ("step", "load_factor", "residual_norm", "curve_length", "strain_energy", "line_search_alpha",
         "negative_eigenvalues")
_NO_COLUMNS: dict = {}
_F64 = np.dtype(np.float64)
#: no targets, no unknowns (shared: read-only)
_EMPTY = np.zeros(0)
_EMPTY.flags.writeable = False


def _bordered():
    """The module :mod:`.bordered`, imported on first use (it imports this module)."""
    global _BORDERED
    if _BORDERED is None:
        from bendact_cli.mechanics.solvers import bordered
        _BORDERED = bordered
    return _BORDERED


_BORDERED = None


def _curve_lengths(model, iterates) -> np.ndarray:
    """(k,) [m] ``model.curve_length`` of each of k states x (3, n), in one vectorised pass (``iterates``:
    a list of states (3, n) and blocks of consecutive states (j, 3, n), k in all)."""
    if not iterates:
        return np.zeros(0)
    if len(iterates) == 1 and iterates[0].ndim == 3 and iterates[0].dtype == np.float64:
        X = iterates[0]   # (one block of iterates: the compiled loop's of a one-step solve, as it is)
    elif all(a.ndim == 2 for a in iterates):
        X = np.array(iterates, dtype=float)          # (k, 3, n) (np.stack's array, in one call)
    else:   # (states (3, n) and blocks of them (k, 3, n), in order)
        X = np.concatenate([a[None] if a.ndim == 2 else a for a in iterates]).astype(float, copy=False)
    chains = _rod_chord_nodes(model)
    # (two states or more: einsum's (k, m) result is then laid out (m, k), and np.add.reduce sums its
    # elements in order; a single state's row is contiguous, summed pairwise: the NumPy code below)
    if chains and X.ndim == 3 and X.shape[0] >= 2 and X.dtype == np.float64:
        kern = _pk.chord_kernels()
        runs = None if kern is None else _chain_runs(model, chains)
        if runs is not None and X.shape[1] == 3 and X.shape[2] >= runs[2]:
            # (every group a chain inside the states: the same numbers in one compiled pass)
            total = np.empty(X.shape[0])
            kern.chord_sums(X, runs[0], runs[1], total)
            return total
    total = None
    k = X.shape[0]
    for a, b, first in chains:
        # (fancy indexing, not take: the gathered layout decides einsum's order of the three squares; a
        # chain of consecutive nodes takes two slices into an array of that layout, (m, k, 3) in memory:
        # the same differences, the same sums)
        if first is None:
            d = X[:, :, b] - X[:, :, a]
        else:
            m = a.size
            d = np.empty((m, k, 3)).transpose(1, 2, 0)
            np.subtract(X[:, :, first + 1:first + m + 1], X[:, :, first:first + m], out=d)
        s = np.add.reduce(np.sqrt(np.einsum("kin,kin->kn", d, d)), axis=1)   # (= .sum(axis=1))
        total = s if total is None else total + s   # (0 + s = s: chord sums are >= 0)
    return np.zeros(X.shape[0]) if total is None else total


def _rod_chord_nodes(model):
    """[(a, b, first)] per group with rotations: its element end nodes (the rows of ``nodes``) and, where
    they are a chain of consecutive nodes (a = first .. first + m - 1, b = a + 1), ``first`` (else None);
    kept in the model's cache (its groups never change)."""
    cache = getattr(model, "_cache", None)
    kept = None if cache is None else cache.get("curve_chord_nodes")
    if kept is not None:
        return kept
    out = []
    for g in model.groups:
        if g.uses_rotations:
            nodes = np.asarray(g.nodes)
            a, b = nodes[0], nodes[1]
            first = None
            if a.size and np.issubdtype(nodes.dtype, np.integer) and a[0] >= 0 \
                    and np.array_equal(a, np.arange(a[0], a[0] + a.size)) and np.array_equal(b, a + 1):
                first = int(a[0])
            out.append((a, b, first))
    if cache is not None:
        cache["curve_chord_nodes"] = out
    return out


def _chain_runs(model, chains):
    """(first nodes, element counts) (int64 arrays, one entry per group of ``chains``, the model's
    :func:`_rod_chord_nodes`), the node count they reach, when every group is a chain of consecutive
    nodes, else None; kept in the
    model's cache with the chains' list it was made of."""
    cache = getattr(model, "_cache", None)
    kept = None if cache is None else cache.get("curve_chain_runs")
    if kept is not None and kept[0] is chains:
        return kept[1]
    runs = None if any(f is None for _, _, f in chains) else (
        np.array([f for _, _, f in chains], np.int64), np.array([a.size for a, _, _ in chains], np.int64),
        max(f + a.size for a, _, f in chains) + 1)
    if cache is not None:
        cache["curve_chain_runs"] = (chains, runs)
    return runs


def _moves(model, x, F, Lc) -> bool:
    """The held DoFs are driven (prescribed motion from (x, F) to the model's targets)."""
    from bendact_cli.mechanics.solvers import stability as stab

    fh = model.frame_held_nodes() & np.all(np.isfinite(model.prescribed_frames), axis=(0, 1))
    v = rot.logm_so3(np.einsum("ikn,jkn->ijn", model.prescribed_frames[:, :, fh], F[:, :, fh]))
    return stab.prescribed_motion(x, model.target_positions(x), model.held_dofs(), v, Lc)
