"""Newton-Raphson static solver on the same discrete equations as dynamic relaxation.

The unknowns are the free nodal DoFs (translations u and spatial spins w, node-major order); an
iteration solves ``K Δ = r`` with ``r = λ p - f_int`` and updates ``x <- x + Δu``,
``Λ <- expm(Δw) Λ`` (eq. 47). The tangent ``K = ∂f_int/∂(u, w)`` is taken element by element: a
group's analytic ``tangent(xa, xb, Ra, Rb)`` if it has one (the Reissner-Simo rods: ``BeamGEM.tangent``),
otherwise central differences of its
``end_forces`` with respect to the 12 element DoFs, evaluated for all elements at once (the 24
perturbed copies of the element batch go through the kernel in a single vectorised call).

Load / prescribed-motion stepping: at load level λ the nodal loads are λ p and the held DoFs are
at ``x_start + λ (x_target - x_start)`` and ``expm(λ log(Λ_target Λ_startᵀ)) Λ_start``. A step that
does not converge is halved (adaptive); a backtracking line search on the residual norm and a cap
on the rotation increment keep iterations in the basin of attraction.

Convergence: relative residual ``max(|r_f|∞, |r_m|∞ / Lc) / scale <= tol`` with Lc the mean
element length and ``scale = max(|λ p|, max |element end force|)`` (moments divided by Lc), i.e.
the out-of-balance force relative to the largest force in the structure. Out-of-balance forces
below the rounding floor ``10 eps k_max |x|_max`` count as zero (stiff axial springs make the
element forces of nearly inextensible rods uncertain at that level).
"""

from __future__ import annotations

import time
import warnings

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.solvers.result import SolverResult

__all__ = ["solve_newton", "impose_prescribed", "roundoff_floor", "element_tangent_fd", "assemble_tangent", "find_mechanism",
           "DENSE_LIMIT", "FD_STEP"]

#: systems with at most this many free DoFs are factorised densely (LAPACK), larger ones by SuperLU
#: (single-threaded; multi-threaded BLAS on mid-size matrices is slow on a loaded machine)
DENSE_LIMIT = 150
#: relative step of the central differences (≈ cube root of machine epsilon)
FD_STEP = 6e-6

_UNIT = np.eye(3)
_TOL = [1e-8]   # the tolerance of the running solve (for the rounding-floor report)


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
    """Free-DoF numbering and precomputed scatter indices of the tangent."""

    def __init__(self, model, free):
        n = model.n_nodes
        self.n = n
        flat_free = free.T.ravel()                      # node-major: 6 k + d
        self.free_idx = np.flatnonzero(flat_free)
        self.nf = self.free_idx.size
        g2f = np.full(6 * n, -1)
        g2f[self.free_idx] = np.arange(self.nf)
        self.dense = self.nf <= DENSE_LIMIT
        self.groups = []
        for g in model.groups:
            nodes = np.asarray(g.nodes, int)
            if nodes.shape[1] == 0:
                continue
            gd = np.concatenate([6 * nodes[0][None, :] + np.arange(6)[:, None],
                                 6 * nodes[1][None, :] + np.arange(6)[:, None]], axis=0)   # (12, m)
            re = g2f[gd]
            rows = np.broadcast_to(re[:, None, :], (12, 12, nodes.shape[1]))
            cols = np.broadcast_to(re[None, :, :], (12, 12, nodes.shape[1]))
            sel = np.flatnonzero(((rows >= 0) & (cols >= 0)).ravel())
            r = rows.ravel()[sel]
            c = cols.ravel()[sel]
            self.groups.append((g, sel, r, c, r * self.nf + c))

        self._csc_layout = None

    def csc(self, vals) -> sp.csc_matrix:
        """CSC matrix (nf, nf) from the concatenated per-group entry values (in the order of
        ``self.groups``' (r, c) index arrays; duplicates summed). The sparsity layout is computed
        once per pattern, so each assembly is a bincount, not a COO -> CSC conversion."""
        if self._csc_layout is None:
            r = np.concatenate([g[2] for g in self.groups]) if self.groups else np.zeros(0, int)
            c = np.concatenate([g[3] for g in self.groups]) if self.groups else np.zeros(0, int)
            keys, inverse = np.unique(c.astype(np.int64) * self.nf + r, return_inverse=True)
            indptr = np.searchsorted(keys // self.nf, np.arange(self.nf + 1))
            self._csc_layout = (inverse, (keys % self.nf).astype(np.int32), indptr.astype(np.int32), keys.size)
        inverse, indices, indptr, nnz = self._csc_layout
        data = np.bincount(inverse, weights=vals, minlength=nnz)
        return sp.csc_matrix((data, indices, indptr), shape=(self.nf, self.nf))

    def reduce(self, v6n):
        return v6n.T.ravel()[self.free_idx]

    def expand(self, dq):
        full = np.zeros(6 * self.n)
        full[self.free_idx] = dq
        return full.reshape(self.n, 6).T


def assemble_tangent(model, x, frames, pattern: _Pattern | None = None):
    """Tangent stiffness restricted to the free DoFs: dense (nf, nf) array or CSC sparse matrix."""
    if pattern is None:
        pattern = _Pattern(model, model.free_dofs())
    nf = pattern.nf
    if pattern.dense:
        K = np.zeros(nf * nf)
        for g, sel, r, c, key in pattern.groups:
            Ke = _group_tangent(g, *model.element_states(x, frames, g))
            K += np.bincount(key, weights=Ke.ravel()[sel], minlength=nf * nf)
        return K.reshape(nf, nf)
    vals = [_group_tangent(g, *model.element_states(x, frames, g)).ravel()[sel]
            for g, sel, _, _, _ in pattern.groups]
    return pattern.csc(np.concatenate(vals) if vals else np.zeros(0))


class _Singular(Exception):
    pass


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


def _solve(K, r, dense, det_sign=None):
    """Solve K x = r (dense LAPACK LU or SuperLU). ``det_sign`` (a list): the sign of
    det K from the LU (pivots' parity x signs of U's diagonal) is appended — free, and it flips when
    an eigenvalue crosses zero (the stability watch of the iterates); sparse: from SuperLU's
    permutations and U."""
    if dense:
        if not np.all(np.isfinite(K)):
            raise _Singular("non-finite tangent")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", sla.LinAlgWarning)
            lu, piv = sla.lu_factor(K, check_finite=False)
        if det_sign is not None:
            swaps = int(np.count_nonzero(piv != np.arange(piv.size)))
            det_sign.append((-1.0) ** swaps * float(np.prod(np.sign(np.diag(lu)))))
        dU = np.abs(np.diag(lu))
        if dU.size and dU.min() <= 1e-13 * dU.max():
            raise _Singular(f"zero pivot (min/max pivot {dU.min() / dU.max():.1e})")
        return sla.lu_solve((lu, piv), r, check_finite=False)
    try:
        lu = spla.splu(K.tocsc())
    except RuntimeError as exc:  # "Factor is exactly singular"
        raise _Singular(str(exc)) from None
    if det_sign is not None:   # Pr K Pc = L U, L unit lower: sign det K = parities x signs of diag U
        det_sign.append(_parity(lu.perm_r) * _parity(lu.perm_c) * float(np.prod(np.sign(lu.U.diagonal()))))
    dU = np.abs(lu.U.diagonal())
    if dU.size and dU.min() <= 1e-13 * dU.max():
        raise _Singular(f"zero pivot (min/max pivot {dU.min() / dU.max():.1e})")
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
        F[:, :, frame_nodes] = np.einsum("ijn,jkn->ikn", rot.expm_so3(t * v_frames), F_start[:, :, frame_nodes])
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
    k = model.nodal_stiffness()[:3]
    return 10.0 * np.finfo(float).eps * float(k.max(initial=0.0)) * max(float(np.abs(x).max(initial=0.0)),
                                                                       model.characteristic_length())


class _AtFloor(float):
    """A relative residual whose out-of-balance force is at the rounding floor: its value is the
    residual actually reached (reported as it is), and it passes any tolerance test ``res <= tol``
    because no smaller residual is reachable in double precision."""

    def __le__(self, other):
        return True


def _measure(model, x, F, loads, lam, free6, Lc, floor=0.0):
    """Relative residual and the residual (6, n) at (x, F).

    scale = max(|λ p|, |element end forces|) with moments divided by Lc; the out-of-balance
    force below ``floor`` (rounding) counts as zero."""
    f_int, (sf, sm) = model.internal_forces(x, F, return_scale=True)
    r = lam * loads - f_int
    r[~free6] = 0.0
    scale = max(np.abs(lam * loads[:3]).max(initial=0.0), sf,
                (np.abs(lam * loads[3:]).max(initial=0.0)) / Lc, sm / Lc)
    num = max(np.abs(r[:3]).max(initial=0.0), np.abs(r[3:]).max(initial=0.0) / Lc)
    if scale == 0.0:
        return (0.0 if num <= floor else np.inf), r
    if num <= floor:   # at the rounding floor: converged, the residual reached is reported as it is
        return _AtFloor(num / scale), r
    return num / scale, r


def _merit(r, Lc):
    """Absolute residual norm (forces [N], moments / Lc) for the line search."""
    return float(np.sqrt(np.sum(r[:3] ** 2) + np.sum(r[3:] ** 2) / (Lc * Lc)))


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
        states (positions linearly, frames through the log of their relative rotation).
    stability: watching the path for critical points (:mod:`.stability`):
        ``"auto"`` (default) — a *load-controlled* solve (nonzero loads, no prescribed motion of
        the held DoFs) is watched: every iterate's tangent must keep the inertia of the start
        (n₋ of its symmetric part; LDLᵀ pivots at the start and at each converged step, the sign of
        det K from the solve's LU at the iterates), no step may jump to another branch, and the first
        Newton correction of a step stays in a trust region (0.2 rad, 5 % of the structure size:
        a step far beyond a limit point can otherwise leap onto the far branch); a step failing the
        last two is halved (its sub-steps are no snapshots), a rejected converged step starts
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
    from bendact_cli.mechanics.solvers import stability as stab

    if unknown:
        raise TypeError(f"solve_newton: unknown option(s) {', '.join(sorted(unknown))}")
    if stability not in ("auto", "stop", "report", "off"):
        raise DesignError(f"stability must be auto, stop, report or off (got {stability!r})", key="stability")
    t0 = time.perf_counter()
    _TOL[0] = tol
    x = np.array(model.positions if x0 is None else x0, dtype=float, copy=True)
    F = np.array(model.frames if frames0 is None else frames0, dtype=float, copy=True)
    if isinstance(load_steps, (int, np.integer)):
        if load_steps < 1:
            raise DesignError("load_steps must be >= 1", key="load_steps")
        levels = list(np.arange(1, int(load_steps) + 1) / int(load_steps))
    else:
        levels = [float(v) for v in load_steps]
        if not levels or any(b <= a for a, b in zip([0.0] + levels[:-1], levels)):
            raise DesignError("load_steps must be positive and increasing", key="load_steps")
    x_start, F_start = x.copy(), F.copy()
    x_target = model.target_positions(x_start)
    fh = model.frame_held_nodes() & np.all(np.isfinite(model.prescribed_frames), axis=(0, 1))
    v_frames = rot.logm_so3(np.einsum("ikn,jkn->ijn", model.prescribed_frames[:, :, fh], F_start[:, :, fh]))
    held6 = model.held_dofs()
    free6 = ~held6
    pat = _Pattern(model, free6)
    Lc = model.characteristic_length()
    loads = model.nodal_loads
    floor = roundoff_floor(model, model.target_positions(x_start))
    # load control: loads act and no held DoF is driven (then a critical point ends the path)
    moving = stab.prescribed_motion(x_start, x_target, held6, v_frames, Lc)
    loaded = bool(np.any(pat.reduce(loads) != 0.0)) if pat.nf else False
    # nodal moments about more than one free axis are not conservative (then the solve is only reported)
    conservative = stab.conservative_moments(loads, free6)
    watch = stability == "stop" or (stability == "auto" and loaded and not moving and conservative)
    recording = stability != "off"
    p_free = pat.reduce(loads)
    extent = float(np.linalg.norm(np.ptp(x_start, axis=1))) or Lc   # structure size [m]
    start_in_equilibrium = watch and _measure(model, x_start, F_start, loads, 0.0, free6, Lc,
                                              floor)[0] <= max(100.0 * tol, 1e-6)

    hist = {"step": [], "load_factor": [], "residual_norm": [], "curve_length": [], "strain_energy": [],
            "line_search_alpha": []}
    if recording:
        hist["negative_eigenvalues"] = []
    snapshots = []
    it_total = 0
    n_stable = [None]       # n₋ of the tangent at the start of a watched path
    last_count = [None]     # n₋ of the last tangent factorised (reported at the end)
    comp_start = [None]     # K⁻¹p at the start of a watched path (reference compliance)
    ref_sign = [None]       # sign of det K at the start of a watched path

    def impose(lam, x, F):
        return impose_prescribed(lam, x, F, held6[:3], x_start, x_target, fh, v_frames, F_start)

    def record(lam, res, alpha, x, F, count=np.nan):
        hist["step"].append(it_total)
        hist["load_factor"].append(lam)
        hist["residual_norm"].append(res)
        hist["curve_length"].append(model.curve_length(x))
        hist["strain_energy"].append(model.strain_energy(x, F) if record_energy else np.nan)
        hist["line_search_alpha"].append(alpha)
        if recording:
            hist["negative_eigenvalues"].append(count)

    def finish(x, F, lam, status, message, res):
        if recording and status == 0 and last_count[0]:
            message += (f"; the tangent at the final state has {last_count[0]} negative eigenvalue(s): an "
                        "unstable equilibrium" + (" held by the prescribed motion" if moving else ""))
        return SolverResult(x=x, frames=F, success=status == 0, status=status, message=message,
                            iterations=it_total, history={k: np.asarray(v) for k, v in hist.items()},
                            reactions=model.reactions(x, F, lam), snapshots=snapshots, load_factor=lam,
                            residual=res, solver="newton", wall_time=time.perf_counter() - t0)

    def _large(D):
        """An increment D (6, n) beyond the leap thresholds of the stability module."""
        return stab.leaps(D, extent)

    def attempt(lam, use_ls, cap, base, strict=False):
        """Newton iterations at load level lam from the converged state ``base`` = (λ, x, F, the
        state before it or None, K⁻¹p at it or None). Returns (converged, x, F, residual, failure,
        rejected, K⁻¹p at the last tangent) with ``rejected`` non-empty when a watched step left
        the stable branch (inertia changed, or a jump to another branch)."""
        nonlocal it_total
        lam0, x0s, F0s, prv, comp0 = base
        # the base is on the equilibrium path (a converged step, or a start in equilibrium): the
        # inertia of its tangent is the reference and the jump test applies
        on_path = lam0 > 0.0 or start_in_equilibrium
        xs, Fs = x0s, F0s
        predicted = False
        if extrapolate and prv is not None and lam0 > prv[0]:
            # secant predictor from the last two converged states (positions and spins)
            s = (lam - lam0) / (lam0 - prv[0])
            xs = x0s + s * (x0s - prv[1])
            w = rot.logm_so3(np.einsum("ijn,kjn->ikn", F0s, prv[2]))
            Fs = np.einsum("ijn,jkn->ikn", rot.expm_so3(s * w), F0s)
            predicted = True
        xi, Fi = impose(lam, xs, Fs)
        converged = False
        failure = ""
        rejected = ""
        comp = []              # K⁻¹p with the tangents of the step (first and latest kept)
        step_count = None      # n₋ + n₀ of the latest tangent of the step (≈ the converged state)
        last_move = path_move = 0.0   # the last Newton increment and the sum of all (max norm)
        K_last = None          # the latest tangent of the step
        wandered = False       # an iterate left the stable region (the step is halved, not located)
        fresh = False          # K_last assembled at the converged state
        counted = False        # step_count is K_last's (its pivots were counted)
        res, r = _measure(model, xi, Fi, loads, lam, free6, Lc, floor)
        record(lam, res, 0.0, xi, Fi)
        merit0 = max(_merit(r, Lc), floor)
        for _ in range(max_iterations):
            if res <= tol:
                converged = True
                break
            if not np.isfinite(res) or _merit(r, Lc) > 1e12 * merit0:
                failure = "diverged"
                break
            rf = pat.reduce(r)
            K = assemble_tangent(model, xi, Fi, pat)
            K_last = K
            first_of_path = watch and n_stable[0] is None and on_path
            # every iterate of a watched step keeps the inertia of the stable path: an iterate past
            # it means the step may cross a fold onto another branch (a far, stable one cannot be told
            # from the end states alone), so the step is not certified. Counted by LDLᵀ pivots at the
            # path start and in the bisection; else by the sign of det K from the LU of the solve
            # (free; it flips when one eigenvalue crosses zero)
            by_pivots = watch and on_path and (strict or first_of_path)
            counted = by_pivots
            if by_pivots:
                inertia = stab.tangent_inertia(K)
                step_count = inertia.negative + inertia.zero
                last_count[0] = step_count
                hist["negative_eigenvalues"][-1] = step_count
                if first_of_path:
                    n_stable[0] = step_count
                if step_count != n_stable[0]:
                    failure = (f"an iterate left the stable region ({step_count} negative/zero "
                               f"eigenvalues, {n_stable[0]} on the stable path)")
                    wandered = True
                    if strict:
                        # bisection steps are small and start on the stable side, where Newton stays
                        # in the stable region (1-D fold: concave load-displacement curve); an iterate
                        # past the fold means the target lies beyond the critical point
                        rejected = failure
                    break
            try:
                if watch:
                    sign = []
                    sol = _solve(K, np.column_stack([rf, p_free]), pat.dense, sign)
                    dq = sol[:, 0]
                    comp = [sol[:, 1]] if not comp else [comp[0], sol[:, 1]]
                    if sign and first_of_path:
                        ref_sign[0] = sign[0]
                    elif sign and on_path and not by_pivots and ref_sign[0] is not None and sign[0] != ref_sign[0]:
                        failure = "an iterate left the stable region (det K changed sign)"
                        wandered = True
                        break
                else:
                    dq = _solve(K, rf, pat.dense)
            except _Singular as exc:
                if lam_done == 0.0 and it_total == 0 and not use_ls:
                    raise _Singular(f"singular tangent at the start ({exc}): the supports leave a "
                                    "rigid-body mechanism") from None
                failure = f"singular tangent ({exc})"
                break
            if not np.all(np.isfinite(dq)):
                failure = "singular tangent (non-finite increment)"
                break
            D = pat.expand(dq)
            wmax = np.sqrt(np.einsum("in,in->n", D[3:], D[3:])).max(initial=0.0)
            alpha = min(1.0, cap / wmax) if wmax > 0 else 1.0
            if watch and on_path and not comp[1:] and _large(alpha * D):
                # trust region of the watch: a step whose first correction turns a section by more than
                # LEAP_ROTATION or moves a node by more than LEAP_TRANSLATION x the structure size can leap
                # over a snap-through onto a far branch through positive definite tangents only
                failure = "the first Newton correction is too large to certify the step (halved)"
                wandered = True
                if strict:
                    rejected = failure
                break
            it_total += 1
            rf0 = pat.reduce(r)
            s0 = float(dq @ rf0)
            a_lo, s_lo = 0.0, s0
            for _ls in range(4 if use_ls else 1):
                xn = xi + alpha * D[:3]
                Fn = np.einsum("ijn,jkn->ikn", rot.expm_so3(alpha * D[3:]), Fi)
                res_n, r_n = _measure(model, xn, Fn, loads, lam, free6, Lc, floor)
                if not use_ls or res_n <= tol or not np.isfinite(res_n) or s0 == 0.0:
                    break
                s_n = float(dq @ pat.reduce(r_n))
                if abs(s_n) <= 0.5 * abs(s0):   # Crisfield: accept when the slope fell enough
                    break
                if s_n < 0.0 or s_n * s_lo < 0:  # root of s(α) bracketed: regula falsi
                    a_new = a_lo + (alpha - a_lo) * s_lo / (s_lo - s_n)
                else:                            # no sign change: extrapolate, bounded
                    a_new = alpha * min(2.0, s0 / max(s0 - s_n, 1e-30)) if s_n < s0 else 0.5 * alpha
                    a_lo, s_lo = alpha, s_n
                a_new = float(np.clip(a_new, 0.1 * alpha, max(alpha, 1.0)))
                if abs(a_new - alpha) < 0.05 * alpha:
                    break
                alpha = a_new
            xi, Fi, res, r = xn, Fn, res_n, r_n
            last_move = alpha * float(np.abs(dq).max(initial=0.0))
            path_move += last_move
            record(lam, res, alpha, xi, Fi)
        else:
            converged = res <= tol
            if not converged:
                failure = f"no convergence in {max_iterations} iterations (residual {res:.2e})"
        if converged and watch and (K_last is None or last_move > 1e-3 * path_move):
            # the latest tangent is not the converged state's (converged at the predictor, or in one
            # large correction, e.g. a linear step): evaluate it there, the converged state is judged
            K_last = assemble_tangent(model, xi, Fi, pat)
            fresh = True
            try:
                comp = [_solve(K_last, p_free, pat.dense)]
            except _Singular:
                comp = []
        if converged and recording and K_last is not None and (fresh or not counted):
            inertia = stab.tangent_inertia(K_last)
            step_count = last_count[0] = inertia.negative + inertia.zero
            hist["negative_eigenvalues"][-1] = step_count
        if converged and watch and n_stable[0] is None and step_count is not None:
            n_stable[0] = step_count   # a start off equilibrium: the first converged state is the reference
        elif converged and watch and step_count is not None and step_count != n_stable[0]:
            # the converged state's tangent (that of the last Newton correction) changed its inertia:
            # an eigenvalue crossed zero within the step (iterates of a large step may pass through
            # indefinite tangents; only the converged state counts)
            converged = False
            rejected = failure = (f"the tangent's inertia changed ({step_count} negative/zero eigenvalues, "
                                  f"{n_stable[0]} on the stable path)")
        if comp0 is None and comp and not predicted:
            comp0 = comp[0]    # the first tangent was the base state's
        if comp_start[0] is None and comp0 is not None and on_path:
            comp_start[0] = comp0
        if converged and watch and comp and comp0 is not None and n_stable[0] == 0 and on_path:
            # branch-jump test on the work-conjugate displacement of the step (stability module)
            du = pat.reduce(np.vstack([xi - x0s, rot.logm_so3(np.einsum("ijn,kjn->ikn", Fi, F0s))]))
            dlam = lam - lam0
            ratio = stab.jump_ratio(dlam * p_free, du, dlam * comp0, dlam * comp[-1],
                                    None if comp_start[0] is None else dlam * comp_start[0])
            if not (-1e-6 < ratio <= stab.JUMP_RATIO):
                converged = False
                rejected = failure = (f"the step jumped to another branch (conjugate displacement {ratio:.3g} "
                                      "times its linear prediction)")
        return converged, xi, Fi, res, failure, rejected or ("wandered" if wandered else ""), \
            (comp[-1] if comp else comp0)

    lam_done = 0.0
    x_done, F_done = x.copy(), F.copy()
    comp_done = None
    prev = None
    pending = list(levels)
    cuts = 0
    res = np.nan
    # plain Newton first; on failure the same step with line search and a rotation cap; then halve
    modes = [(False, max_rotation)] + ([(True, min(max_rotation, 1.0))] if line_search else [])

    watch_levels = set()    # load levels inserted by the watch's cuts (not the user's steps)

    def advance(lam_from, state_from, lam_to):
        """One certified step of the critical-point bisection (no extrapolation)."""
        ok = False
        for use_ls, cap in modes:
            ok, xi, Fi, _, _, rejected, comp = attempt(lam_to, use_ls, cap,
                                                       (lam_from, state_from[0], state_from[1], None, None),
                                                       strict=True)
            if ok or rejected:
                break
        return ok, ((xi, Fi, comp) if ok else None)

    def critical_stop(lam_bad, reason):
        """Bracket and bisect the critical point between lam_done and lam_bad; classify it.
        Returns a SolverResult, or None when the step was only too large (the state then moved on)."""
        nonlocal x_done, F_done, lam_done, comp_done, prev, cuts, pending, res
        cp, lam_r, st = stab.locate_critical_point(advance, lam_done, (x_done, F_done, comp_done), lam_bad,
                                                   rtol=critical_rtol)
        if cp is None:   # a refused / failed step that was only too large for Newton (or for its
            # secant predictor): the bisection moved on to lam_r, stepping resumes there without predictor
            (x_done, F_done, comp_done), lam_done, prev, cuts = st, lam_r, None, 0
            res, _ = _measure(model, x_done, F_done, loads, lam_done, free6, Lc, floor)
            snapshots.append((it_total, x_done.copy()))
            pending = [v for v in pending if v > lam_r * (1 + 1e-14)]
            return None
        x_done, F_done, comp_done = cp.state
        lam_done = cp.lower
        stab.classify_bracket(cp, assemble_tangent(model, x_start, F_start, pat),
                              assemble_tangent(model, x_done, F_done, pat), p_free,
                              pat.reduce(stab.dof_scale(model.n_nodes, Lc)), rtol=critical_rtol,
                              negative=n_stable[0])
        res, _ = _measure(model, x_done, F_done, loads, lam_done, free6, Lc, floor)
        if not reason and not (abs(cp.stiffness_ratio) < stab.NEAR_CRITICAL):
            return None   # plain non-convergence: the tangent is not near singular there
        return finish(x_done, F_done, lam_done, 2, stab.critical_message(cp, reason), res)

    while pending:
        lam = pending[0]
        rejected = ""
        for use_ls, cap in modes:
            try:
                converged, xi, Fi, res, failure, rejected, comp = attempt(
                    lam, use_ls, cap, (lam_done, x_done, F_done, prev, comp_done))
            except _Singular as exc:
                return finish(x_done, F_done, lam_done, 2, str(exc), res)
            if converged or rejected:   # (a wandered step is halved at once, not retried)
                break
        watch_cut = rejected == "wandered"   # a cut of the watch (trust region / indefinite iterate)
        if watch_cut:
            rejected = ""
        if converged:
            prev = (lam_done, x_done, F_done)
            x_done, F_done, lam_done, comp_done = xi, Fi, lam, comp
            if lam not in watch_levels:   # sub-steps of the watch's certification are no snapshots
                snapshots.append((it_total, xi.copy()))
            pending.pop(0)
            cuts = 0
            continue
        exhausted = not adaptive or cuts >= max_cuts
        if watch and (rejected or (exhausted and lam_done > 0.0)):
            lam_before = lam_done
            out = critical_stop(lam, rejected)
            if out is not None:
                return out
            if rejected or lam_done > lam_before:
                continue
        if exhausted:
            status = 3 if adaptive else (2 if "singular" in failure or "diverged" in failure else 1)
            msg = (f"Newton failed at load factor {lam:.4g} after {cuts} step cuts: {failure}; "
                   f"last converged load factor {lam_done:.4g}")
            return finish(x_done, F_done, lam_done, status, msg, res)
        cuts += 1
        pending.insert(0, 0.5 * (lam_done + lam))
        if watch_cut:
            watch_levels.add(pending[0])
    return finish(x_done, F_done, lam_done, 0,
                  f"converged: relative residual {res:.2e} in {it_total} iterations", res)
