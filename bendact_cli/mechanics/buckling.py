"""Linear buckling of a loaded state: the critical load multiplier αcr and its mode.

Form used (a linear buckling analysis *at the loaded state*, stress-linearised): at the geometry of the
loaded state 1 the tangent stiffness on the free DoFs is split into its material part and the geometric
stiffness of the stresses, which is linear in the stresses; the stresses are then extrapolated
linearly in the load multiplier α from the reference state 0 (α = 0: e.g. the unloaded state, or the
erected, prestressed state of a tied arch) through state 1 (α = 1):

    K(α) = K_T(x₁) + (α - 1) [K_G(x₁; σ₁ - σ₀) + K_L]

with K_T the static engine's tangent (``newton.assemble_tangent``, symmetrised), K_G(x₁; Δσ) the
geometric stiffness of the stress increment Δσ = σ₁ - σ₀ at the loaded geometry, and K_L an optional
load stiffness -∂f_ext/∂u of the loads of state 1 (a follower pressure: :func:`follower_pressure_stiffness`;
dead loads have none). The critical multiplier is the smallest α > 1 with K(α) φ = 0:

    K_T(x₁) φ = μ (-K_G - K_L) φ,   α = 1 + μ,

solved as (-K_G - K_L) φ = ν K_T(x₁) φ, ν = 1/μ (K_T(x₁) must be positive definite: the loaded state
stable, which the static engine's stability watch ensures along the path). αcr multiplies the *load
increment* from state 0 (for a tied arch: the live load of a load case, with the prestress of the
erected state kept; the locked cables respond elastically).

Stress increments per element kind: rods (Reissner-Simo) the change of the material resultants
(N₁, V₂, V₃, T, M₂, M₃) between the states — K_G is the rod tangent at x₁ of a copy of the rod whose
reference (rest strain, rest curvature) makes those its stresses there, minus the tangent of a stress-free
copy; struts and cables ΔN/L (I - e eᵀ) (a cable's tension increment, whatever its sign); penalty joints
and other groups: none (their link forces are reactions of a constraint, not a stress state).

Why not the difference of two tangents, K₀ + α (K₁ - K₀)? That linearisation also extrapolates the
*rotation* of the material stiffness between the two geometries: a stiff member (EA/L) turning by δθ
adds an indefinite term of order EA/L · δθ, which predicts spurious instability at α ~ √(k_soft/k_stiff)/δθ
(for the Table 24 tied arch at 1.3 x ULS while the nonlinear path stays stable to ~14 x). The
stress-linearised form is free of it; for a perfect column (no prebuckling rotation) both coincide with
the classical K_material + α K_geometric eigenvalue.

EN 1993-1-1 5.2.1(3): a first-order analysis may be used when αcr ≥ 10 (elastic analysis); below it
second-order effects are significant (the engine's analysis is geometrically nonlinear, so they are
included) — see :data:`SECOND_ORDER_LIMIT`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.truss import axial_tangent, chord
from bendact_cli.mechanics.modal import expand_mode, free_index, stiffness_matrix
from bendact_cli.mechanics.solvers import newton

__all__ = ["SECOND_ORDER_LIMIT", "BucklingResult", "linear_buckling", "geometric_stiffness_increment", "imperfect_model",
           "follower_pressure_stiffness"]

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


class _FixedTangent:
    """An element group whose tangent is a precomputed (12, 12, m) array (assembly helper)."""

    def __init__(self, group, Ke):
        self.name, self.nodes, self.uses_rotations, self.Ke = group.name, group.nodes, group.uses_rotations, Ke

    def end_forces(self, xa, xb, Ra=None, Rb=None):
        return np.zeros((12, xa.shape[1]))

    def tangent(self, xa, xb, Ra=None, Rb=None):
        return self.Ke

    def nodal_stiffness(self):
        return np.ones((12, self.nodes.shape[1]))

    def energy(self, xa, xb, Ra=None, Rb=None):
        return np.zeros(xa.shape[1])


def _group_geometric_increment(group, s0, s1):
    """K_G(x₁; σ₁ - σ₀) (12, 12, m) of one group between element states s0, s1 = (xa, xb, Ra, Rb), or None."""
    if hasattr(group, "section_resultants") and hasattr(group, "rest_strain") and hasattr(group, "tangent"):
        r0, r1 = group.section_resultants(*s0), group.section_resultants(*s1)
        c = group.section.arrays(group.nodes.shape[1])
        CG = np.array([c["EA"], c["GA2"], c["GA3"]])
        CK = np.array([c["GJ"], c["EI2"], c["EI3"]])
        dN, dM = r1["force"] - r0["force"], r1["moment"] - r0["moment"]
        # a copy whose reference makes its stresses at x₁ exactly ΔN, ΔM; and one stress free at x₁
        base_g, base_k = group.rest_strain + r1["strain"], group.rest_curvature + r1["curvature"]
        g_d = replace(group, rest_strain=base_g - dN / CG, rest_curvature=base_k - dM / CK)
        g_0 = replace(group, rest_strain=base_g, rest_curvature=base_k)
        return np.asarray(g_d.tangent(*s1)) - np.asarray(g_0.tangent(*s1))
    if not group.uses_rotations and hasattr(group, "axial_force"):
        dN = group.axial_force(s1[0], s1[1]) - group.axial_force(s0[0], s0[1])
        L, e = chord(s1[0], s1[1])
        return axial_tangent(np.zeros_like(dN), dN, L, e)
    return None


def geometric_stiffness_increment(model, reference, loaded):
    """K_G(x₁; σ₁ - σ₀) (nf, nf) [N/m ...] (scipy CSC, symmetrised): the geometric stiffness at the loaded
    geometry of the stress change from ``reference`` to ``loaded`` ((x, frames) states); see the module
    docstring for the element kinds."""
    groups = []
    for g in model.groups:
        if g.nodes.shape[1] == 0:
            continue
        Ke = _group_geometric_increment(g, model.element_states(*reference, g), model.element_states(*loaded, g))
        if Ke is None:
            Ke = np.zeros((12, 12, g.nodes.shape[1]))
        groups.append(_FixedTangent(g, Ke))
    KG = sp.csc_matrix(newton.assemble_tangent(model.with_groups(tuple(groups)), *loaded))
    return ((KG + KG.T) * 0.5).tocsc()


def linear_buckling(model, reference, loaded, *, n_modes: int = 1, load_stiffness=None,
                    dense: bool | None = None) -> BucklingResult:
    """Critical load multipliers of the load increment from ``reference`` to ``loaded`` (module docstring).

    model: the Model of the loaded state (its members and free DoFs; the reference state must be a state
    of the same members); reference, loaded: (x (3, n), frames (3, 3, n)) states; load_stiffness:
    optional K_L (nf, nf) of the loads of ``loaded``. Raises DesignError (key ``buckling``) when the loaded
    state is not stable (K_T not positive definite)."""
    K1, _ = stiffness_matrix(model, *loaded)
    KG = geometric_stiffness_increment(model, reference, loaded)
    if load_stiffness is not None:
        KL = sp.csc_matrix(load_stiffness)
        KL = 0.5 * (KL + KL.T)
        K1 = (K1 + KL).tocsc()
        KG = (KG + KL).tocsc()
    nf = K1.shape[0]
    k = max(1, min(int(n_modes), nf - 1))
    use_dense = (nf <= DENSE_LIMIT) if dense is None else bool(dense)
    A = (-KG).tocsc()
    try:
        if use_dense:
            # only the largest ν are needed (the smallest α > 1)
            top = min(nf, k + 2)
            nu, V = sla.eigh(A.toarray(), K1.toarray(), subset_by_index=[nf - top, nf - 1])
            method = "dense"
        else:
            # largest ν of A φ = ν K1 φ: ARPACK on K1⁻¹ A (K1 factorised once)
            lu = spla.splu(K1.tocsc())
            op = spla.LinearOperator((nf, nf), matvec=lambda v: lu.solve(A @ v), dtype=float)
            nu, V = spla.eigs(op, k=min(k + 4, nf - 2), which="LR")
            nu, V = nu.real, V.real
            method = "arpack"
    except (np.linalg.LinAlgError, RuntimeError) as exc:
        raise DesignError(f"linear buckling: the loaded state is not stable ({exc})", key="buckling") from exc
    pos = nu > 1e-12 * max(np.abs(nu).max(), 1e-300)
    order = np.argsort(-nu[pos])[:k]
    nu_p, V_p = nu[pos][order], V[:, pos][:, order]
    alpha = 1.0 + 1.0 / nu_p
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


def imperfect_model(model, x, frames, mode, amplitude: float):
    """A structure *built* with a geometric imperfection: the state (x, frames) displaced by ``amplitude`` x
    ``mode`` (6, n) (a buckling mode scaled to a unit peak translation: ``amplitude`` [m] is the peak
    imperfection, e.g. L/300), with every member's reference changed so that it carries, in the displaced
    configuration, the stresses it carried in (x, frames): rods keep their material strains and curvatures
    (rest strain and curvature shifted), struts and length-mode cables their axial force (rest length
    L_imp / (1 + N/EA); slack cables stay as slack), jacks their force; penalty joints are re-made stress free
    in the displaced state (their forces are constraint reactions). The displaced state is then an
    equilibrium up to the rotation of the forces with the geometry (re-equilibrate it with the static
    engine before loading). Returns (model', x_imp, frames_imp)."""
    from bendact_cli.mechanics.elements.cable import Cable
    from bendact_cli.mechanics.elements.truss import Truss

    mode = np.asarray(mode, float)
    x_imp = x + amplitude * mode[:3]
    F_imp = rot.rotate_frames(amplitude * mode[3:], frames)
    groups = []
    for g in model.groups:
        if g.nodes.shape[1] == 0:
            groups.append(g)
            continue
        s0 = model.element_states(x, frames, g)
        s1 = model.element_states(x_imp, F_imp, g)
        if hasattr(g, "section_resultants") and hasattr(g, "rest_strain"):
            r0, r1 = g.section_resultants(*s0), g.section_resultants(*s1)
            g = replace(g, rest_strain=g.rest_strain + r1["strain"] - r0["strain"],
                        rest_curvature=g.rest_curvature + r1["curvature"] - r0["curvature"])
        elif isinstance(g, Cable):
            L_act, _ = chord(s0[0], s0[1])
            L_imp, _ = chord(s1[0], s1[1])
            N = g.axial_force(s0[0], s0[1])
            L0 = np.where(N > 0, L_imp / (1.0 + N / g.EA), g.rest_length * L_imp / L_act)
            g = replace(g, rest_length=np.where(g.force_mode, g.rest_length, L0))
        elif isinstance(g, Truss):
            N = g.axial_force(s0[0], s0[1])
            L_imp, _ = chord(s1[0], s1[1])
            g = replace(g, rest_length=L_imp / (1.0 + N / g.EA))
        elif hasattr(g, "from_state") and hasattr(g, "k_t"):
            g = type(g).from_state(g.nodes, x_imp, F_imp, g.k_t, g.k_r, name=g.name)
        groups.append(g)
    return model.with_groups(tuple(groups)), x_imp, F_imp
