"""Arc-length path following through limit points (Riks / Crisfield), on the static engine's equations.

Solves R(q, λ) = λ p - f_int(q) = 0 on the free DoFs of a :class:`~.model.Model` from an equilibrium
state (x₀, frames₀, λ₀), for the load pattern p (6, n) — the load factor λ is an unknown and each step
has a fixed length Δl of the path in the scaled displacement space (translations [m], spins x Lc, Lc the
mean element length, so that both count alike):

    ‖Δq‖²_W = Δl²        (Crisfield's cylindrical constraint; the load term ψ = 0)

Predictor: Δq = Δλ K⁻¹p with the sign of Δλ that keeps the direction of the previous step (Feng et al.'s
criterion: (K⁻¹p)ᵀ W Δq_prev > 0), so the path turns at a limit point instead of reversing. Corrector:
full Newton; each iteration solves K δq_r = R and K δq_t = p and takes δλ from the quadratic of the
constraint, the root whose increment keeps the smallest angle with the current one. The tangent is the
engine's (``newton.assemble_tangent``), frames are updated by Λ <- exp(δw) Λ like the engine's Newton,
the residual is the model's (``Model.residual``). Δl adapts to the iterations (target 5); a step
that fails is halved. A limit point is where λ passes a maximum (or minimum) along the path: it is
reported with the parabola through the three states around it. Stability of the states on the path:
the number of eigenvalues of K on or left of zero (``stability.critical_count``: the symmetric part's
inertia when that settles it, else K's own eigenvalues, since the rod tangent keeps a skew part at
equilibrium) is recorded per step.

This is a separate solver beside the engine's load/bordered stepping (which stops at critical points on
purpose): it computes a snap-through load and the branch beyond it when asked to.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.modal import free_index
from bendact_cli.mechanics.solvers import newton
from bendact_cli.mechanics.solvers.stability import critical_count

__all__ = ["PathPoint", "ArcLengthResult", "arc_length"]


@dataclass
class PathPoint:
    """One converged state on the path: load factor lam, x (3, n), frames (3, 3, n), arc length s,
    iterations, negative eigenvalues of the tangent."""

    lam: float
    x: np.ndarray
    frames: np.ndarray
    s: float
    iterations: int
    negative: int


@dataclass
class ArcLengthResult:
    """points: the path from the start; limit_points: [(λ, s)] interpolated extrema of λ; success; message."""

    points: list
    limit_points: list = field(default_factory=list)
    success: bool = True
    message: str = ""

    @property
    def lam(self) -> np.ndarray:
        return np.array([p.lam for p in self.points])

    def displacement(self, node: int, dof: int) -> np.ndarray:
        """Translation ``dof`` (0..2) of ``node`` along the path relative to the start [m]."""
        return np.array([p.x[dof, node] - self.points[0].x[dof, node] for p in self.points])


def _solver(K):
    if sp.issparse(K):
        lu = spla.splu(sp.csc_matrix(K))
        return lu.solve
    lu = sla.lu_factor(K)
    return lambda b: sla.lu_solve(lu, b)


def arc_length(model, x0, frames0, load, *, lam0: float = 0.0, arc: float | None = None, max_steps: int = 60,
               lam_max: float | None = None, lam_min: float | None = None, tol: float = 1e-9,
               max_iterations: int = 20, target_iterations: int = 5, min_arc_fraction: float = 1e-4,
               stop_after_limits: int | None = None, watch: bool = True,
               max_arc: float | None = None, first_load_step: float | None = None) -> ArcLengthResult:
    """Follow the equilibrium path of ``model`` under λ ``load`` (6, n) [N, N m] from the equilibrium
    (x0, frames0) at λ = lam0 (module docstring).

    arc: first step length Δl [m] (default: the displacement of a load-factor step 0.1 from the start,
    capped by 2 % of the structure's size; ``first_load_step``: the arc of that load-factor step instead, uncapped);
    max_arc: the largest step (default 2 arc); stops after ``max_steps`` steps, when λ leaves
    [lam_min, lam_max], or after ``stop_after_limits`` limit points. tol: relative residual (out-of-balance
    force over max(|λ p|, largest nodal force)). watch: record the tangent's inertia per step."""
    load = np.asarray(load, float)
    m = model.with_loads(load)
    free = m.free_dofs()
    fidx = free_index(m)
    n = m.n_nodes
    comp = fidx % 6
    x = np.asarray(x0, float).copy()
    F = np.asarray(frames0, float).copy()
    Lc = float(m.characteristic_length()) if hasattr(m, "characteristic_length") else 1.0
    w = np.where(comp < 3, 1.0, Lc * Lc)          # constraint metric: spins scaled by Lc
    p = load.T.ravel()[fidx]
    if not np.any(p):
        raise DesignError("arc-length continuation needs a load pattern on free DoFs", key="loads")
    size = float(np.max(np.ptp(x, axis=1)))

    def residual(x, F, lam):
        return m.residual(x, F, lam).T.ravel()[fidx]

    def scale(x, F, lam):
        # the engine's measure: the largest element end force (moments over Lc) or the load
        _, (sf, sm) = m.internal_forces(x, F, return_scale=True)
        return max(abs(lam) * np.abs(p).max(), sf, sm / Lc, 1e-300)

    def update(x, F, dq):
        d = np.zeros(6 * n)
        d[fidx] = dq
        d = d.reshape(n, 6).T
        xn = x + d[:3]
        Fn = rot.rotate_frames(d[3:], F)
        return xn, Fn

    def tangent(x, F):
        K = newton.assemble_tangent(m, x, F)
        return K

    lam = float(lam0)
    r0 = residual(x, F, lam)
    # relative to the load pattern too: a stress-free start at λ = 0 has no force scale of its own
    if np.abs(r0).max() > 1e-6 * max(scale(x, F, lam), np.abs(p).max()):
        raise DesignError("arc-length continuation must start from an equilibrium state", key="initial_state")
    K = tangent(x, F)
    neg0 = critical_count(K) if watch else -1
    pts = [PathPoint(lam, x.copy(), F.copy(), 0.0, 0, neg0)]
    solve = _solver(K)
    qt = solve(p)
    if arc is None and first_load_step is not None:
        arc = float(first_load_step) * np.sqrt(qt @ (w * qt))
    elif arc is None:
        arc = min(0.1 * np.sqrt(qt @ (w * qt)), 0.02 * size)
    dl = float(arc)
    dl_min = min_arc_fraction * dl
    dl_max = 2.0 * dl if max_arc is None else float(max_arc)
    prev = qt.copy()                               # direction of the previous step
    s = 0.0
    limits = []
    message = "max_steps reached"
    success = True
    step = 0
    while step < max_steps:
        K = tangent(x, F)
        solve = _solver(K)
        qt = solve(p)
        nt = np.sqrt(qt @ (w * qt))
        sign = 1.0 if qt @ (w * prev) >= 0 else -1.0
        dlam = sign * dl / nt
        dq = dlam * qt
        xt, Ft = update(x, F, dq)
        lt = lam + dlam
        ok = False
        it = 0
        for it in range(1, max_iterations + 1):
            r = residual(xt, Ft, lt)
            if np.abs(r).max() <= tol * scale(xt, Ft, lt):
                ok = True
                break
            K = tangent(xt, Ft)
            try:
                solve = _solver(K)
            except (RuntimeError, np.linalg.LinAlgError):
                break
            qr, qt = solve(r), solve(p)
            # constraint ‖dq + qr + δλ qt‖²_W = dl²
            u = dq + qr
            a = qt @ (w * qt)
            b = 2.0 * (u @ (w * qt))
            c = u @ (w * u) - dl * dl
            disc = b * b - 4 * a * c
            if disc < 0:
                break
            roots = ((-b + np.sqrt(disc)) / (2 * a), (-b - np.sqrt(disc)) / (2 * a))
            cand = [u + rt * qt for rt in roots]
            k = int(np.argmax([cv @ (w * dq) for cv in cand]))
            dlam_c = roots[k]
            inc = qr + dlam_c * qt
            xt, Ft = update(xt, Ft, inc)
            dq = dq + inc
            lt = lt + dlam_c
        if not ok:
            dl *= 0.5
            if dl < dl_min:
                success, message = False, f"arc length cut below {dl_min:.3g} at λ = {lam:.6g}"
                break
            continue
        step += 1
        s += dl
        x, F, lam = xt, Ft, lt
        prev = dq
        neg = critical_count(tangent(x, F)) if watch else -1
        pts.append(PathPoint(lam, x.copy(), F.copy(), s, it, neg))
        if len(pts) >= 3:
            l0, l1, l2 = pts[-3].lam, pts[-2].lam, pts[-1].lam
            if (l1 - l0) * (l2 - l1) < 0:           # λ passed an extremum at the middle point
                ss = np.array([pts[-3].s, pts[-2].s, pts[-1].s])
                cc = np.polyfit(ss - ss[1], [l0, l1, l2], 2)
                s_star = -cc[1] / (2 * cc[0])
                limits.append((float(np.polyval(cc, s_star)), float(ss[1] + s_star)))
                if stop_after_limits is not None and len(limits) >= stop_after_limits:
                    message = f"stopped after {len(limits)} limit point(s)"
                    break
        if lam_max is not None and lam > lam_max:
            message = f"λ = {lam:.6g} > {lam_max:g}"
            break
        if lam_min is not None and lam < lam_min:
            message = f"λ = {lam:.6g} < {lam_min:g}"
            break
        # arc-length adaptation by the iteration count
        dl = min(dl * float(np.clip(np.sqrt(target_iterations / max(it, 1)), 0.5, 2.0)), dl_max)
    return ArcLengthResult(pts, limits, success, message)
