"""Modal analysis of an equilibrium state: eigenfrequencies, mode shapes, modal mass participation.

Small free vibrations about an equilibrium state (x, frames) of a :class:`~.model.Model` solve

    K φ = ω² M φ           on the free DoFs (node-major, rows ux, uy, uz, wx, wy, wz),

with K the *tangent* stiffness of the state (``newton.assemble_tangent``: material + geometric stiffness
of the prestress, the same matrix the static engine iterates with), symmetrised ``(K + Kᵀ)/2`` (the
rod tangent is symmetric at equilibrium only up to the out-of-balance forces), and M the mass matrix
assembled here. A prestressed (activated) bending-active state therefore vibrates with the stiffness
its prestress gives it: a compressed rod is softer, a taut cable stiffer (geometric stiffness T/L).

Modelling choices (tested in tests/verification/test_modal_closed_forms.py):

* **Mass of two-node elements** (rods, struts, cables): translational line mass μ [kg/m] times the
  current chord length L, *consistent* with the linear interpolation of the elements
  (μ L / 6 [[2, 1], [1, 2]] ⊗ I₃) or *lumped* (μ L / 2 at each end). Rods default to their
  ``section.mass_per_length``; any group's μ can be given by name (``line_mass``).
* **Rotary inertia of rod sections** (``rotary_inertia=True``): per unit length the tensor
  Λr diag(μ (I₂ + I₃)/A, μ I₂/A, μ I₃/A) Λrᵀ (polar, about a2, about a3; Λr the element's midpoint
  frame), with I₂/A = EI₂/EA and I₃/A = EI₃/EA (a homogeneous section), consistent or lumped like the
  translations. It makes M positive definite on the rotation DoFs and is negligible for slender rods.
* **Point masses** ``nodal_mass`` (n,) [kg] (joints, deck attachments, added deck mass lumped to the
  nodes by the caller): translational, isotropic.
* **Tension-only cables**: a slack length-mode cable (``Cable.is_slack``) contributes no stiffness (the
  static engine keeps a tiny tangent there only to stay regular); its mass still counts. A jack
  (force-mode element) contributes its geometric stiffness T/L only (it holds its force).
* DoFs without mass are condensed out exactly (they follow the massed DoFs statically); DoFs with
  neither stiffness nor mass (a node carried only by slack cables, a rotation nothing resists) are held
  and counted in ``ModalResult.held_singular``.

Eigen-solution: the lowest ``n_modes`` eigenpairs, by ``scipy.sparse.linalg.eigsh`` in shift-invert mode
about σ = ``shift`` (default 0: the eigenvalues nearest zero, negative ones included — an unstable
state has ω² < 0) for systems above ``DENSE_LIMIT`` DoFs, else by dense ``scipy.linalg.eigh``. Modes
are mass normalised (φᵀ M φ = 1 kg m²... i.e. unit generalised mass).

Classification (:func:`classify_modes`): shares of the modal kinetic energy φᵀ M φ carried by the
vertical, lateral and longitudinal translations, by the rotary inertia, by the cables' mass
("cable-local" when > ½), and the torsional share (the part of the translational energy that is a rigid
rotation of each cross-section station about the span axis); plus the effective modal masses per
direction (Γ_d² with Γ_d = φᵀ M r_d, r_d the rigid-body translation d: the classical modal mass
participation, which is zero for antisymmetric modes — hence the energy shares for the label).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.solvers import newton

__all__ = ["LUMPINGS", "DENSE_LIMIT", "ModalResult", "mass_matrix", "stiffness_matrix", "modal_analysis",
           "classify_modes", "mode_labels", "free_index", "expand_mode"]

LUMPINGS = ("consistent", "lumped")
#: at most this many (massed) free DoFs: dense eigh; above: sparse eigsh shift-invert
DENSE_LIMIT = 600
#: a DoF whose stiffness diagonal and mass diagonal are both below these fractions of the largest is held
_SINGULAR_FRACTION = 1e-13
#: cable-local when the cables' mass carries more than this share of the modal kinetic energy
CABLE_LOCAL_SHARE = 0.5
#: torsional when the station rotations carry more than this share
TORSION_SHARE = 0.5


def free_index(model) -> np.ndarray:
    """Flat indices (nf,) of the free DoFs in the node-major (6 k + dof) numbering that
    ``newton.assemble_tangent`` uses (free = ``model.free_dofs()``)."""
    return np.flatnonzero(model.free_dofs().T.ravel())


def expand_mode(model, phi) -> np.ndarray:
    """Free-DoF vector(s) phi (nf,) or (nf, k) -> nodal (6, n) or (6, n, k) arrays (zero where held)."""
    phi = np.asarray(phi, float)
    n = model.n_nodes
    k = 1 if phi.ndim == 1 else phi.shape[1]
    full = np.zeros((6 * n, k))
    full[free_index(model)] = phi.reshape(phi.shape[0], k)
    out = full.reshape(n, 6, k).transpose(1, 0, 2)
    return out[:, :, 0] if phi.ndim == 1 else out


# ====================================================================== stiffness
class _TautOnly:
    """A cable group whose slack elements carry no tangent stiffness (ElementGroup protocol)."""

    uses_rotations = False

    def __init__(self, cable: Cable, taut: np.ndarray):
        self.cable, self.taut = cable, np.asarray(taut, bool)
        self.name, self.nodes = cable.name, cable.nodes

    def end_forces(self, xa, xb, Ra=None, Rb=None):
        return self.cable.end_forces(xa, xb)

    def tangent(self, xa, xb, Ra=None, Rb=None):
        return self.cable.tangent(xa, xb) * self.taut

    def nodal_stiffness(self):
        return self.cable.nodal_stiffness()

    def energy(self, xa, xb, Ra=None, Rb=None):
        return self.cable.energy(xa, xb)


def _without_slack(model, x, frames):
    groups, slack = [], 0
    for g in model.groups:
        if isinstance(g, Cable) and g.n_elements:
            s = g.is_slack(*model.element_states(x, frames, g)[:2])
            if np.any(s):
                slack += int(s.sum())
                g = _TautOnly(g, ~s)
        groups.append(g)
    return (model.with_groups(tuple(groups)) if slack else model), slack


def stiffness_matrix(model, x, frames, *, drop_slack: bool = True):
    """Symmetrised tangent stiffness (nf, nf) on the free DoFs [N/m, N/rad, N m/rad] (scipy CSC),
    from ``newton.assemble_tangent`` (slack cables without stiffness when ``drop_slack``).
    Returns (K, number of slack cable elements)."""
    m, slack = _without_slack(model, x, frames) if drop_slack else (model, 0)
    K = newton.assemble_tangent(m, x, frames)
    K = sp.csc_matrix(K)
    return ((K + K.T) * 0.5).tocsc(), slack


# ====================================================================== mass
def _pair_blocks(w, lumping):
    """(2, 2, n_el) interpolation weights of a two-node element times w (n_el,)."""
    if lumping == "consistent":
        B = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6.0
    else:
        B = np.array([[0.5, 0.0], [0.0, 0.5]])
    return B[:, :, None] * w[None, None, :]


def group_line_mass(group, line_mass) -> np.ndarray:
    """Line mass (n_el,) [kg/m] of a group: ``line_mass[group.name]`` if given, else a rod's
    ``section.mass_per_length``, else 0."""
    m = group.nodes.shape[1]
    if line_mass and group.name in line_mass:
        mu = line_mass[group.name]
    else:
        mu = getattr(getattr(group, "section", None), "mass_per_length", 0.0)
    mu = np.broadcast_to(np.asarray(mu, float), (m,)).copy()
    if not np.all(np.isfinite(mu)) or np.any(mu < 0):
        raise DesignError(f"line mass of {group.name!r} must be >= 0 kg/m", key=f"dynamics.line_mass.{group.name}")
    return mu


def _rotary_tensor(group, mu, xa, xb, Ra, Rb):
    """Rotary inertia per length (3, 3, n_el) [kg m] of rod sections in spatial axes."""
    CG, CK = getattr(group, "_CG", None), getattr(group, "_CK", None)
    if CG is None or CK is None:
        return None
    r2 = CK[1] / CG[0]                            # I2 / A = EI2 / EA (homogeneous section)
    r3 = CK[2] / CG[0]
    diag = np.array([mu * (r2 + r3), mu * r2, mu * r3])                 # (3, n_el)
    theta = rot.logm_so3(np.einsum("kin,kjn->ijn", Ra, Rb))
    Rr = np.einsum("ikn,kjn->ijn", Ra, rot.expm_so3(0.5 * theta))
    return np.einsum("ikn,kn,jkn->ijn", Rr, diag, Rr)


def mass_matrix(model, x, frames, *, line_mass=None, nodal_mass=None, lumping: str = "consistent",
                rotary_inertia: bool = True, groups=None, full: bool = False):
    """Mass matrix on the free DoFs (nf, nf) [kg, kg m, kg m²] (scipy CSC; ``full``: (6n, 6n)).

    line_mass: {group name: kg/m scalar or (n_el,)} (rods default to ``section.mass_per_length``);
    nodal_mass: (n,) [kg] translational point masses; lumping: "consistent" | "lumped";
    groups: restrict to these group names (e.g. the cables, for energy shares; point masses are then
    left out unless ``None`` is among them). See the module docstring."""
    if lumping not in LUMPINGS:
        raise DesignError(f"mass lumping must be one of {', '.join(LUMPINGS)}, got {lumping!r}", key="dynamics.mass")
    n = model.n_nodes
    rows, cols, vals = [], [], []
    eye = np.eye(3)
    for g in model.groups:
        if g.nodes.shape[1] == 0 or (groups is not None and g.name not in groups):
            continue
        mu = group_line_mass(g, line_mass)
        xa, xb, Ra, Rb = model.element_states(x, frames, g)
        L = np.linalg.norm(xb - xa, axis=0)
        nodes = np.asarray(g.nodes, int)
        blocks = []                               # (dof offset, (3, 3, n_el) tensor per unit weight, weights)
        if np.any(mu > 0):
            blocks.append((0, np.broadcast_to(eye[:, :, None], (3, 3, nodes.shape[1])), mu * L))
            if rotary_inertia and g.uses_rotations:
                J = _rotary_tensor(g, mu, xa, xb, Ra, Rb)
                if J is not None:
                    blocks.append((3, J, L))
        for off, T, w in blocks:
            P = _pair_blocks(w, lumping)          # (2, 2, m)
            for a in range(2):
                for b in range(2):
                    if lumping == "lumped" and a != b:
                        continue
                    ra = 6 * nodes[a][None, None, :] + off + np.arange(3)[:, None, None]
                    cb = 6 * nodes[b][None, None, :] + off + np.arange(3)[None, :, None]
                    v = T * P[a, b][None, None, :]
                    rows.append(np.broadcast_to(ra, v.shape).ravel())
                    cols.append(np.broadcast_to(cb, v.shape).ravel())
                    vals.append(v.ravel())
    if nodal_mass is not None and (groups is None or None in groups):
        nm = np.broadcast_to(np.asarray(nodal_mass, float), (n,))
        if not np.all(np.isfinite(nm)) or np.any(nm < 0):
            raise DesignError("point masses must be >= 0 kg", key="dynamics.nodal_mass")
        idx = 6 * np.arange(n)[None, :] + np.arange(3)[:, None]
        rows.append(idx.ravel())
        cols.append(idx.ravel())
        vals.append(np.broadcast_to(nm, (3, n)).ravel())
    r = np.concatenate(rows) if rows else np.zeros(0, int)
    c = np.concatenate(cols) if cols else np.zeros(0, int)
    v = np.concatenate(vals) if vals else np.zeros(0)
    M = sp.csc_matrix((v, (r, c)), shape=(6 * n, 6 * n))
    if full:
        return M
    f = free_index(model)
    return M[f][:, f].tocsc()


# ====================================================================== result
@dataclass
class ModalResult:
    """Lowest modes of a state.

    omega2 (k,) [rad²/s²] (ascending; < 0: the state is unstable in that mode), frequency (k,) [Hz]
    (NaN where ω² < 0), shapes (6, n, k) nodal mode shapes (mass normalised, φᵀMφ = 1), phi (nf, k)
    the same on the free DoFs; K, M (nf, nf) the matrices; total_mass (3,) [kg] translational mass on
    the free DoFs per global direction; participation (6, k) Γ_d = φᵀ M r_d (translations x, y, z,
    rotations about x, y, z through the centre of mass); effective_mass (6, k) = Γ_d² [kg, kg m²];
    held_singular: DoFs held because they had neither stiffness nor mass; slack_cables: slack cable
    elements without stiffness; method "dense" | "eigsh"; lumping; shares / labels: see
    :func:`classify_modes` (filled by :func:`modal_analysis` when ``axes`` are given)."""

    omega2: np.ndarray
    frequency: np.ndarray
    shapes: np.ndarray
    phi: np.ndarray
    K: object
    M: object
    total_mass: np.ndarray
    participation: np.ndarray
    effective_mass: np.ndarray
    centre: np.ndarray
    held_singular: int = 0
    slack_cables: int = 0
    method: str = ""
    lumping: str = "consistent"
    shares: dict = field(default_factory=dict)
    labels: list = field(default_factory=list)

    @property
    def n_modes(self) -> int:
        return self.omega2.size

    @property
    def period(self) -> np.ndarray:
        """(k,) [s]."""
        with np.errstate(divide="ignore", invalid="ignore"):
            return 1.0 / self.frequency

    def modal_mass(self, direction: int = 1, dofs=None) -> np.ndarray:
        """Modal mass m* = φᵀMφ / max|φ_d|² (k,) [kg] for the shape scaled to a unit peak of the
        translation ``direction`` (0, 1, 2) over the nodes ``dofs`` (default all): the mass of the
        single-DOF oscillator of the mode (Sétra 2006 §2.4; HiVoSS 2008 §4.3)."""
        u = self.shapes[direction]
        if dofs is not None:
            u = u[np.asarray(dofs, int)]
        peak = np.max(np.abs(u), axis=0)
        with np.errstate(divide="ignore"):
            return np.where(peak > 0, 1.0 / peak**2, np.inf)


def _rigid_vectors(model, x, centre):
    """(nf, 6) rigid-body modes on the free DoFs: translations x, y, z and rotations about the axes
    through ``centre``."""
    n = model.n_nodes
    R = np.zeros((6, n, 6))
    for d in range(3):
        R[d, :, d] = 1.0
        e = np.zeros(3)
        e[d] = 1.0
        R[0:3, :, 3 + d] = np.cross(e[:, None], x - centre[:, None], axis=0)
        R[3 + d, :, 3 + d] = 1.0
    return R.transpose(1, 0, 2).reshape(6 * n, 6)[free_index(model)]


def _solve_dense(K, M, k, shift):
    Kd, Md = K.toarray(), M.toarray()
    md = np.diag(Md)
    massed = md > _SINGULAR_FRACTION * max(md.max(), 1e-300)
    a, b = np.flatnonzero(massed), np.flatnonzero(~massed)
    Kaa = Kd[np.ix_(a, a)]
    if b.size:
        # exact static condensation of the massless DoFs: they follow the massed ones
        Kbb, Kba = Kd[np.ix_(b, b)], Kd[np.ix_(b, a)]
        X = np.linalg.solve(Kbb, Kba)
        Kaa = Kaa - Kd[np.ix_(a, b)] @ X
    k = min(k, a.size)
    w, va = sla.eigh(0.5 * (Kaa + Kaa.T), Md[np.ix_(a, a)], subset_by_index=[0, k - 1])
    phi = np.zeros((K.shape[0], k))
    phi[a] = va
    if b.size:
        phi[b] = -X @ va
    return w, phi


def _solve_sparse(K, M, k, shift):
    w, phi = spla.eigsh(K.tocsc(), k=k, M=M.tocsc(), sigma=shift, which="LM", mode="normal")
    return w, phi


def modal_analysis(model, x, frames, *, n_modes: int = 6, line_mass=None, nodal_mass=None,
                   lumping: str = "consistent", rotary_inertia: bool = True, shift: float = 0.0,
                   dense: bool | None = None, axes=None) -> ModalResult:
    """Lowest ``n_modes`` free-vibration modes of the equilibrium state (x (3, n) [m], frames (3, 3, n)).

    Parameters: see :func:`mass_matrix` for the mass; shift σ [rad²/s²] of the shift-invert;
    ``dense`` forces (True) / forbids (False) the dense solver (default: by size, DENSE_LIMIT);
    ``axes = (span_axis, vertical_axis)`` (global axis indices, e.g. (0, 1) for a planar x-y arch) to
    classify the modes (:func:`classify_modes`).
    Raises DesignError (key ``dynamics.mass``) when the structure has no mass, or ``dynamics.modes`` when
    more modes are asked than there are massed DoFs.
    """
    x = np.asarray(x, float)
    frames = np.asarray(frames, float)
    if int(n_modes) < 1:
        raise DesignError("the number of modes must be >= 1", key="dynamics.modes")
    K, slack = stiffness_matrix(model, x, frames)
    M = mass_matrix(model, x, frames, line_mass=line_mass, nodal_mass=nodal_mass, lumping=lumping,
                    rotary_inertia=rotary_inertia)
    kd, md = np.abs(K.diagonal()), M.diagonal()
    if md.size == 0 or md.max() <= 0:
        raise DesignError("the structure has no mass: give the rods' mass per length, line masses or point "
                          "masses for a modal analysis", key="dynamics.mass")
    dead = (kd <= _SINGULAR_FRACTION * kd.max()) & (md <= _SINGULAR_FRACTION * md.max())
    keep = np.flatnonzero(~dead)
    Kk, Mk = K[keep][:, keep].tocsc(), M[keep][:, keep].tocsc()
    n_massed = int(np.count_nonzero(Mk.diagonal() > _SINGULAR_FRACTION * md.max()))
    if int(n_modes) > n_massed - (0 if (dense or n_massed <= DENSE_LIMIT) else 1):
        raise DesignError(f"{n_modes} modes asked, but the model has only {n_massed} DoFs with mass",
                          key="dynamics.modes")
    use_dense = (n_massed <= DENSE_LIMIT) if dense is None else bool(dense)
    try:
        if use_dense:
            w, pk = _solve_dense(Kk, Mk, int(n_modes), shift)
            method = "dense"
        else:
            w, pk = _solve_sparse(Kk, Mk, int(n_modes), shift)
            method = "eigsh"
    except (np.linalg.LinAlgError, RuntimeError, spla.ArpackNoConvergence) as exc:
        raise DesignError(f"modal analysis failed: {exc} (is the state a mechanism?)", key="dynamics") from exc
    order = np.argsort(w)
    w, pk = w[order], pk[:, order]
    phi = np.zeros((K.shape[0], w.size))
    phi[keep] = pk
    gm = np.einsum("ik,ik->k", phi, M @ phi)
    phi = phi / np.sqrt(gm)[None, :]
    # sign convention: the largest translation of each mode positive (reproducible plots / tables)
    big = np.argmax(np.abs(phi), axis=0)
    phi *= np.sign(phi[big, np.arange(w.size)])[None, :]
    # centre of mass (translational mass on the free DoFs)
    Mfull = mass_matrix(model, x, frames, line_mass=line_mass, nodal_mass=nodal_mass, lumping="lumped",
                        rotary_inertia=False, full=True)
    node_mass = Mfull.diagonal().reshape(-1, 6)[:, 0]
    centre = (x @ node_mass) / node_mass.sum() if node_mass.sum() > 0 else x.mean(axis=1)
    Rv = _rigid_vectors(model, x, centre)
    gamma = (M @ phi).T @ Rv                                  # (k, 6)
    total = np.einsum("id,id->d", Rv[:, :3], M @ Rv[:, :3])
    with np.errstate(invalid="ignore"):
        f = np.where(w >= 0, np.sqrt(np.maximum(w, 0.0)) / (2 * np.pi), np.nan)
    res = ModalResult(omega2=w, frequency=f, shapes=expand_mode(model, phi), phi=phi, K=K, M=M,
                      total_mass=total, participation=gamma.T, effective_mass=(gamma**2).T, centre=centre,
                      held_singular=int(dead.sum()), slack_cables=slack, method=method, lumping=lumping)
    if axes is not None:
        res.shares = classify_modes(model, x, frames, res, axes, line_mass=line_mass, nodal_mass=nodal_mass,
                                    lumping=lumping, rotary_inertia=rotary_inertia)
        res.labels = mode_labels(res.shares)
    return res


# ====================================================================== classification
def classify_modes(model, x, frames, res: ModalResult, axes, *, line_mass=None, nodal_mass=None,
                   lumping="consistent", rotary_inertia=True, stations: int = 24) -> dict:
    """Shares (k,) of each mode's kinetic energy φᵀMφ (= 1): "vertical", "lateral", "longitudinal"
    (translations along the vertical, lateral = vertical × span, and span axes), "rotary" (rotary
    inertia), "cable" (the cables' own mass), "torsional" (the translational energy of the rigid rotation
    of each cross-section station about the span axis: the nodes are binned in ``stations`` slices along
    the span; in each, the mass-weighted rotation θ = Σ m (s × r)·u / Σ m |s × r|² about the slice's
    centre of mass, energy θ² Σ m |s × r|², with the point (lumped) masses of the nodes), plus the rotary
    energy of the spins about the span axis (a rod twisting about its own axis).

    axes: (span_axis, vertical_axis) global indices. A planar model (lateral held) has no torsion."""
    span, vert = int(axes[0]), int(axes[1])
    lat = 3 - span - vert
    phi, M = res.phi, res.M
    fidx = free_index(model)
    comp = fidx % 6
    shares = {}
    Mphi = M @ phi
    for name, d in (("longitudinal", span), ("vertical", vert), ("lateral", lat)):
        sel = comp == d
        shares[name] = np.einsum("ik,ik->k", phi[sel], Mphi[sel])
    rotsel = comp >= 3
    shares["rotary"] = np.einsum("ik,ik->k", phi[rotsel], Mphi[rotsel])
    cables = tuple(g.name for g in model.groups if isinstance(g, Cable))
    if cables:
        Mc = mass_matrix(model, x, frames, line_mass=line_mass, lumping=lumping, rotary_inertia=rotary_inertia,
                         groups=cables)
        shares["cable"] = np.einsum("ik,ik->k", phi, Mc @ phi)
    else:
        shares["cable"] = np.zeros(res.n_modes)
    # torsion: station rigid rotations about the span axis (lumped nodal masses)
    Ml = mass_matrix(model, x, frames, line_mass=line_mass, nodal_mass=nodal_mass, lumping="lumped",
                     rotary_inertia=False, full=True)
    m = Ml.diagonal().reshape(-1, 6)[:, 0]                    # (n,)
    u = res.shapes[:3]                                         # (3, n, k)
    s_coord = x[span]
    lo, hi = s_coord.min(), s_coord.max()
    nb = max(1, int(stations))
    b = np.minimum(((s_coord - lo) / max(hi - lo, 1e-300) * nb).astype(int), nb - 1)
    msum = np.bincount(b, weights=m, minlength=nb)
    cl = np.bincount(b, weights=m * x[lat], minlength=nb) / np.where(msum > 0, msum, 1.0)
    cv = np.bincount(b, weights=m * x[vert], minlength=nb) / np.where(msum > 0, msum, 1.0)
    rl, rv = x[lat] - cl[b], x[vert] - cv[b]
    # s × r for s = e_span, r = rl e_lat + rv e_vert: with (span, vert, lat) right-handed
    # (e_lat = e_vert × e_span), s × e_lat = -e_vert... use the general cross product
    es = np.zeros(3); es[span] = 1.0
    r = np.zeros((3, x.shape[1])); r[lat] = rl; r[vert] = rv
    t = np.cross(es[:, None], r, axis=0)                       # (3, n)
    inertia = np.bincount(b, weights=m * np.einsum("in,in->n", t, t), minlength=nb)  # (nb,)
    num = np.stack([np.bincount(b, weights=m * np.einsum("in,in->n", t, u[:, :, j]), minlength=nb)
                    for j in range(res.n_modes)], axis=1)      # (nb, k)
    with np.errstate(invalid="ignore", divide="ignore"):
        tors = np.where(inertia[:, None] > 0, num**2 / np.where(inertia > 0, inertia, 1.0)[:, None], 0.0)
    total_lumped = np.einsum("ink,n,ink->k", u, m, u)
    # express against the lumped translational energy (same nodes, same masses)
    station = np.where(total_lumped > 0, tors.sum(axis=0) / np.where(total_lumped > 0, total_lumped, 1),
                       0.0) * (shares["vertical"] + shares["lateral"] + shares["longitudinal"])
    # plus the rotary inertia of the spins about the span axis (a rod twisting about itself)
    spin = comp == 3 + span
    shares["torsional"] = station + np.einsum("ik,ik->k", phi[spin], (M[spin][:, spin] @ phi[spin]))
    return shares


def mode_labels(shares: dict) -> list:
    """One label per mode: "cable-local" (cable share > CABLE_LOCAL_SHARE), "torsional" (torsional share
    > TORSION_SHARE), else the largest of "vertical", "lateral", "longitudinal" (ties: vertical first)."""
    k = shares["vertical"].size
    out = []
    for j in range(k):
        if shares["cable"][j] > CABLE_LOCAL_SHARE:
            out.append("cable-local")
        elif shares["torsional"][j] > TORSION_SHARE:
            out.append("torsional")
        else:
            trip = [("vertical", shares["vertical"][j]), ("lateral", shares["lateral"][j]),
                    ("longitudinal", shares["longitudinal"][j])]
            out.append(max(trip, key=lambda t: t[1])[0])
    return out
