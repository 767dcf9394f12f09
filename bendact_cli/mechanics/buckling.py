"""Linear buckling of a loaded state: the critical load multiplier αcr and its mode.

Form used (the *two-tangent* form of a linear buckling analysis): the tangent stiffness on the free
DoFs is taken as linear in the load multiplier α between a reference state 0 (e.g. the unloaded or the
erected, prestressed state) and the loaded state 1 (α = 1):

    K(α) ≈ K₀ + α (K₁ - K₀ + K_L),          K₀ = K_T(x₀),  K₁ = K_T(x₁)

(K_T from ``newton.assemble_tangent``, the static engine's tangent, symmetrised; K_L an optional load
stiffness -∂f_ext/∂u of the loads of state 1, e.g. a follower pressure, :func:`follower_pressure_stiffness`).
The critical multiplier is the smallest positive α with K(α) φ = 0, the generalised eigenproblem

    K₀ φ = α (-ΔK) φ,       ΔK = K₁ - K₀ + K_L,

solved as (-ΔK) φ = ν K₀ φ with ν = 1/α (K₀ must be positive definite: the reference state stable).
For a perfect column (straight, prebuckling state without bending) ΔK is exactly α-linear (it is the
geometric stiffness of the axial force, plus the negligible change of the material stiffness with the
axial strain), and αcr is the classical K_material + α K_geometric eigenvalue. For a state whose
stiffness changes nonlinearly with the load (an arch that bends before it buckles) the result depends
on how far state 1 is from state 0: it is the linear buckling estimate *at that load level*; the
nonlinear path itself is watched by the stability checks of the static engine.

αcr multiplies the *load increment* from state 0 to state 1 (for a tied arch: the live load of a load
case, with the prestress of the erected state kept; the cables respond elastically as locked members).

EN 1993-1-1 5.2.1(3): a first-order analysis may be used when αcr ≥ 10 (elastic analysis); below it
second-order effects are significant (the engine's analysis is geometrically nonlinear, so they are
included) — see :data:`SECOND_ORDER_LIMIT`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.modal import expand_mode, free_index, stiffness_matrix

__all__ = ["SECOND_ORDER_LIMIT", "BucklingResult", "linear_buckling", "follower_pressure_stiffness"]

#: EN 1993-1-1 5.2.1(3) eq. (5.1): elastic global analysis may be first order when αcr >= 10
SECOND_ORDER_LIMIT = 10.0
#: dense eigen-solution up to this many free DoFs
DENSE_LIMIT = 600


@dataclass
class BucklingResult:
    """alpha (k,) the lowest positive critical load multipliers (ascending; inf when none: the load
    increment stiffens every mode); shapes (6, n, k) nodal buckling modes (unit max translation), phi
    (nf, k); second_order_needed: alpha[0] < SECOND_ORDER_LIMIT (EN 1993-1-1 5.2.1); method."""

    alpha: np.ndarray
    shapes: np.ndarray
    phi: np.ndarray
    method: str

    @property
    def alpha_cr(self) -> float:
        return float(self.alpha[0]) if self.alpha.size else float("inf")

    @property
    def second_order_needed(self) -> bool:
        return self.alpha_cr < SECOND_ORDER_LIMIT


def follower_pressure_stiffness(model, nodes, p, normal=(0.0, 0.0, 1.0)):
    """Load stiffness K_L = -∂f_ext/∂u (nf, nf) [N/m] (scipy CSC) of a follower line pressure p [N/m]
    (positive: towards the side of d × n, d = x_b - x_a) on the segments ``nodes`` (2, m) of a chain
    in the plane normal to ``normal``: each segment carries f_a = f_b = (p/2) d × n (its resultant p|d|
    normal to the segment, turning with it). ∂f_a/∂x_b = -(p/2) n̂, ∂f_a/∂x_a = +(p/2) n̂ (same for f_b)."""
    nodes = np.asarray(nodes, int).reshape(2, -1)
    nvec = np.asarray(normal, float)
    nh = rot.hat(nvec / np.linalg.norm(nvec))                 # n̂ v = n × v;  d × n = -n̂ d
    pm = np.broadcast_to(np.asarray(p, float), (nodes.shape[1],))
    n = model.n_nodes
    rows, cols, vals = [], [], []
    for fa in (0, 1):                  # node receiving the force
        for xb, sign in ((1, -1.0), (0, 1.0)):     # derivative w.r.t. x_b (-n̂) and x_a (+n̂)
            blk = sign * 0.5 * pm[None, None, :] * nh[:, :, None]            # ∂f/∂x (3, 3, m)
            r = 6 * nodes[fa][None, None, :] + np.arange(3)[:, None, None]
            c = 6 * nodes[xb][None, None, :] + np.arange(3)[None, :, None]
            rows.append(np.broadcast_to(r, blk.shape).ravel())
            cols.append(np.broadcast_to(c, blk.shape).ravel())
            vals.append(-blk.ravel())                                          # K_L = -∂f/∂u
    KL = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(6 * n, 6 * n))
    f = free_index(model)
    return KL[f][:, f].tocsc()


def linear_buckling(model, reference, loaded, *, n_modes: int = 1, load_stiffness=None,
                    dense: bool | None = None, model_reference=None) -> BucklingResult:
    """Critical load multipliers of the load increment from ``reference`` to ``loaded`` (module docstring).

    model: the Model of the loaded state (its free DoFs define the problem); reference, loaded:
    (x (3, n), frames (3, 3, n)) states; model_reference: the reference state's Model if it differs
    (e.g. other loads; same members and supports); load_stiffness: optional K_L (nf, nf) of the loads of
    ``loaded``. Raises DesignError (key ``buckling``) when the reference state is not stable."""
    m0 = model if model_reference is None else model_reference
    K0, _ = stiffness_matrix(m0, *reference)
    K1, _ = stiffness_matrix(model, *loaded)
    dK = K1 - K0
    if load_stiffness is not None:
        KL = sp.csc_matrix(load_stiffness)
        dK = dK + 0.5 * (KL + KL.T)
    nf = K0.shape[0]
    k = max(1, min(int(n_modes), nf - 1))
    use_dense = (nf <= DENSE_LIMIT) if dense is None else bool(dense)
    A = (-dK).tocsc()
    try:
        if use_dense:
            nu, V = sla.eigh(A.toarray(), K0.toarray())
            method = "dense"
        else:
            # largest ν of A φ = ν K0 φ: shift-invert of K0 φ = α A φ about α ~ 0 is not available with an
            # indefinite A, so ARPACK runs on A with the K0 inner product (K0 factorised once)
            lu = spla.splu(K0.tocsc())
            op = spla.LinearOperator((nf, nf), matvec=lambda v: lu.solve(A @ v), dtype=float)
            nu, V = spla.eigs(op, k=min(k + 4, nf - 2), which="LR")
            nu, V = nu.real, V.real
            method = "arpack"
    except (np.linalg.LinAlgError, RuntimeError) as exc:
        raise DesignError(f"linear buckling: the reference state is not stable ({exc})", key="buckling") from exc
    pos = nu > 1e-12 * max(np.abs(nu).max(), 1e-300)
    order = np.argsort(-nu[pos])[:k]
    nu_p, V_p = nu[pos][order], V[:, pos][:, order]
    alpha = 1.0 / nu_p
    if alpha.size == 0:
        return BucklingResult(np.array([np.inf]), np.zeros((6, model.n_nodes, 0)), np.zeros((nf, 0)),
                              method)
    shapes = expand_mode(model, V_p)
    peak = np.max(np.abs(shapes[:3]).reshape(-1, V_p.shape[1]), axis=0)
    peak = np.where(peak > 0, peak, np.max(np.abs(V_p), axis=0))
    V_p = V_p / peak[None, :]
    big = np.argmax(np.abs(V_p), axis=0)
    V_p = V_p * np.sign(V_p[big, np.arange(V_p.shape[1])])[None, :]
    return BucklingResult(alpha, expand_mode(model, V_p), V_p, method)
