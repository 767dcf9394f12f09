"""Two-node geometrically exact (Reissner-Simo) rod element of thesis section 3.4.

Kinematics at the element midpoint (one-point quadrature), for nodes i, j with frames Λi, Λj:

* relative rotation ``exp(Θ^) = Λiᵀ Λj`` (eq. 30), reference rotation ``Λr = Λi exp(Θ^/2)`` (eq. 31);
* curvature ``K = Θ / L0`` (eq. 35, Ψ = Θ/2), ``Kd = K - K0`` (eq. 36 / 6b);
* translational strain ``Γd = Λrᵀ (xj - xi)/L0 - Γ0`` with Γ0 = e1 for a straight, unsheared
  reference (eq. 38 / 6a);
* stress resultants (material) ``N = C_Γ Γd``, ``M = C_K Kd`` (eqs. 19-20), spatial ``n = Λr N``,
  ``m = Λr M`` (eq. 21).

End forces from the discretised internal virtual work (eqs. 26-29) with linear shape functions,
Jacobian L0/2 and one Gauss point (weight 2): with d = xj - xi,

    δW = n·(δxj - δxi) + m·(δωj - δωi) + ½ (n × d)·(δωi + δωj)

so the internal end forces (12, n_el) = [f_i, m_i, f_j, m_j] are
``f_i = -n, m_i = -m + ½ n×d, f_j = n, m_j = m + ½ n×d`` (moment balance: d×n + n×d = 0).
Residual convention: ``residual = f_external - f_internal``.

Everything is vectorised over elements (entity axis last).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import _assembly_kernel
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements import _rod_kernel
from bendact_cli.mechanics.model import BeamSection

__all__ = ["BeamGEM"]


def _einsum_tm(R, v):
    """Rᵀ v for (3, 3, n) x (3, n)."""
    return np.einsum("kin,kn->in", R, v)


def _einsum_m(R, v):
    """R v for (3, 3, n) x (3, n)."""
    return np.einsum("ikn,kn->in", R, v)


_STIFFNESSES = ("EA", "GA2", "GA3", "GJ", "EI2", "EI3")


def _section_constants(section: BeamSection, n: int):
    """C_Γ = (EA, GA2, GA3) and C_K = (GJ, EI2, EI3), each (3, n) [N, N m²], of ``section``.

    Scalar stiffnesses (the usual case) are checked once, as one array; anything else (per-element
    arrays, or a value that fails the check) goes through ``BeamSection.arrays``, which broadcasts
    and raises the DesignError naming the key."""
    values = [getattr(section, k) for k in _STIFFNESSES]
    if all(isinstance(v, (float, int)) and not isinstance(v, bool) for v in values):
        c = np.array(values, dtype=float)
        if c.min() > 0.0 and c.max() < np.inf:
            C = np.repeat(c[:, None], n, axis=1)
            return C[0:3].copy(), C[3:6].copy()
    s = section.arrays(n)
    return np.array([s["EA"], s["GA2"], s["GA3"]]), np.array([s["GJ"], s["EI2"], s["EI3"]])


def _copy_state(xa, xb, Ra, Rb):
    return xa.copy(), xb.copy(), Ra.copy(), Rb.copy()


@dataclass(frozen=True, eq=False)
class BeamGEM:
    """Reissner-Simo two-node elements (ElementGroup).

    Parameters
    ----------
    nodes: (2, n_el) int, node indices i, j
    section: BeamSection (scalars or (n_el,) arrays)
    rest_length: (n_el,) or scalar target (unstressed) length L0 of each element [m]
    rest_curvature: (3, n_el) material curvature K0 of the reference [1/m] (eq. 6b), default 0
    rest_strain: (3, n_el) material Γ0 of the reference (eq. 6a), default e1 = (1, 0, 0)
    name: group name for outputs
    """

    nodes: np.ndarray
    section: BeamSection
    rest_length: np.ndarray
    rest_curvature: np.ndarray | None = None
    rest_strain: np.ndarray | None = None
    name: str = "rod"
    uses_rotations: bool = field(default=True, init=False)
    #: end_forces accepts a batch of whole copies of the elements (vectorised numerical tangent)
    batch_tiling = True

    def __post_init__(self):
        nodes = np.asarray(self.nodes, dtype=int)
        if nodes.ndim != 2 or nodes.shape[0] != 2:
            raise DesignError(f"beam nodes must have shape (2, n_el), got {nodes.shape}", key=self.name)
        n = nodes.shape[1]
        # checks as one reduction each (ndarray methods: the np.all / np.any wrappers cost more than
        # the arithmetic on the tens of elements of a design model); NaN fails both comparisons
        if n and (nodes[0] == nodes[1]).any():
            raise DesignError("a beam element joins a node to itself", key=self.name)
        L0 = np.broadcast_to(np.asarray(self.rest_length, dtype=float), (n,)).copy()
        if n and not (L0.min() > 0.0 and L0.max() < np.inf):
            raise DesignError(f"rest (target) element lengths must be positive, got min {L0.min():g} m",
                              key=f"{self.name}.rest_length")
        K0 = (np.zeros((3, n)) if self.rest_curvature is None
              else np.broadcast_to(np.asarray(self.rest_curvature, float).reshape(3, -1), (3, n)).copy())
        G0 = (np.repeat(np.array([[1.0], [0.0], [0.0]]), n, axis=1) if self.rest_strain is None
              else np.broadcast_to(np.asarray(self.rest_strain, float).reshape(3, -1), (3, n)).copy())
        CG, CK = _section_constants(self.section, n)
        object.__setattr__(self, "nodes", nodes)
        object.__setattr__(self, "rest_length", L0)
        object.__setattr__(self, "rest_curvature", K0)
        object.__setattr__(self, "rest_strain", G0)
        object.__setattr__(self, "_CG", CG)
        object.__setattr__(self, "_CK", CK)
        object.__setattr__(self, "_tiles", {})
        object.__setattr__(self, "_memo", [None])   # NumPy path, one slot: (reference, state, None, strains)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def stress_free(cls, nodes, section: BeamSection, x, frames, name: str = "rod",
                    length_factor: float = 1.0) -> "BeamGEM":
        """Elements whose reference is the given configuration (x (3, n), frames (3, 3, n)):
        L0 = chord * ``length_factor``, K0 = Θ/L0 and Γ0 = Λrᵀ d / L0, so the configuration is
        exactly stress free when length_factor = 1 (initially curved rods, e.g. section 3.6.2)."""
        nodes = np.asarray(nodes, dtype=int)
        xa, xb = x[:, nodes[0]], x[:, nodes[1]]
        Ra, Rb = frames[:, :, nodes[0]], frames[:, :, nodes[1]]
        d = xb - xa
        L0 = np.sqrt(np.einsum("in,in->n", d, d)) * length_factor
        theta = rot.logm_so3(rot.compose(rot.transpose(Ra), Rb))
        Rr = rot.compose(Ra, rot.expm_so3(0.5 * theta))
        return cls(nodes=nodes, section=section, rest_length=L0, rest_curvature=theta / L0,
                   rest_strain=_einsum_tm(Rr, d) / L0 if length_factor == 1.0 else None, name=name)

    @classmethod
    def chain(cls, first_node: int, n_elements: int, section: BeamSection, rest_length,
              name: str = "rod", rest_curvature=None) -> "BeamGEM":
        """Elements (k, k+1) for k = first_node .. first_node + n_elements - 1."""
        k = np.arange(first_node, first_node + int(n_elements))
        return cls(nodes=np.array([k, k + 1]), section=section, rest_length=rest_length,
                   rest_curvature=rest_curvature, name=name)

    @property
    def n_elements(self) -> int:
        return self.nodes.shape[1]

    # ------------------------------------------------------------------ kernel
    def _tile(self, reps: int):
        """Constants tiled for a batch of ``reps`` perturbed copies (numerical tangents)."""
        if reps == 1:
            return self.rest_length, self.rest_curvature, self.rest_strain, self._CG, self._CK
        if reps not in self._tiles:
            self._tiles[reps] = (np.tile(self.rest_length, reps), np.tile(self.rest_curvature, reps),
                                 np.tile(self.rest_strain, reps), np.tile(self._CG, reps),
                                 np.tile(self._CK, reps))
        return self._tiles[reps]

    def _assembly_args(self):
        """The reference arrays of the compiled assembly pass (``_rod_kernel._assemble``, the same
        loop as :meth:`end_forces` / :meth:`tangent`): (L0, K0, Γ0, C_Γ, C_K)."""
        return self.rest_length, self.rest_curvature, self.rest_strain, self._CG, self._CK

    def _strains(self, xa, xb, Ra, Rb):
        reps = xa.shape[1] // max(self.n_elements, 1) if self.n_elements else 1
        L0, K0, G0, CG, CK = self._tile(reps)
        theta, half = rot.log_and_half(np.einsum("kin,kjn->ijn", Ra, Rb))
        Rr = np.einsum("ikn,kjn->ijn", Ra, half)
        d = xb - xa
        gamma = _einsum_tm(Rr, d) / L0 - G0
        kappa = theta / L0 - K0
        return d, Rr, gamma, kappa, CG, CK, L0

    def end_forces(self, xa, xb, Ra, Rb) -> np.ndarray:
        """Internal end forces (12, n_el) [N, N m] for xa, xb (3, n_el) and Ra, Rb (3, 3, n_el).

        The batch may also be a whole multiple of n_el (copies of the elements, used by the
        vectorised numerical tangent).

        NumPy path fused with :meth:`tangent`: the Newton loop evaluates the residual at an iterate
        and then the tangent at the same state, so a one-entry memo keeps the NumPy strains for a
        following ``tangent`` call with identical element states (compared exactly). The compiled
        kernel computes the forces only and keeps no memo (its tangent is recomputed)."""
        fn = _rod_kernel.kernel()
        if fn is not None:
            # forces only: the compiled tangent is recomputed by ``tangent`` (microseconds), cheaper
            # than keeping copies of the state and comparing them; post-processing reads and
            # line-search residuals then pay neither
            L0, K0, G0, CG, CK = self._tile(xa.shape[1] // max(self.n_elements, 1) if self.n_elements else 1)
            return _rod_kernel.rod_forces_tangent(fn, xa, xb, Ra, Rb, L0, K0, G0, CG, CK, False)[0]
        if xa.shape[1] != self.n_elements:        # a tiled batch (numerical tangent): forces only
            return self._forces(self._strains(xa, xb, Ra, Rb))
        f, _ = self.end_forces_and_tangent(xa, xb, Ra, Rb, _lazy=True)
        return f

    def end_forces_and_tangent(self, xa, xb, Ra, Rb, _lazy: bool = False):
        """(end forces (12, n_el), tangent (12, 12, n_el)) at one state, sharing the strains.

        With ``_lazy`` (what :meth:`end_forces` uses on the NumPy path) the NumPy path only keeps the
        strains for a later :meth:`tangent` and returns None as the tangent; the compiled kernel
        computes both and keeps no memo (``tangent`` recomputes: microseconds there)."""
        fn = _rod_kernel.kernel()
        if fn is not None:
            return _rod_kernel.rod_forces_tangent(fn, xa, xb, Ra, Rb, self.rest_length, self.rest_curvature,
                                                  self.rest_strain, self._CG, self._CK, True)
        st = self._strains(xa, xb, Ra, Rb)
        f = self._forces(st)
        if _lazy:
            self._memo[0] = (self._reference(), _copy_state(xa, xb, Ra, Rb), None, st)
            return f, None
        return f, self._tangent_from(Ra, st)

    def _reference(self):
        # the reference arrays themselves (compared by identity: stages replace them with
        # object.__setattr__, never edit them in place; holding them keeps their ids unique)
        return (self.rest_length, self.rest_curvature, self.rest_strain, self._CG, self._CK)

    def _recall(self, xa, xb, Ra, Rb):
        """The memo entry of :meth:`end_forces` if it was taken at exactly this state (and the same
        reference), else None; an entry is used once (the slot is emptied)."""
        entry = self._memo[0]        # one read: the slot is swapped whole, never edited (threads)
        if entry is None:
            return None
        ref, (a, b, A, B), _, _ = entry
        if not all(r is c for r, c in zip(ref, self._reference())):
            return None
        if (a.shape == xa.shape and np.array_equal(a, xa) and np.array_equal(b, xb)
                and np.array_equal(A, Ra) and np.array_equal(B, Rb)):
            if self._memo[0] is entry:
                self._memo[0] = None
            return entry
        return None

    def _forces(self, st):
        d, Rr, gamma, kappa, CG, CK, _ = st
        n = _einsum_m(Rr, CG * gamma)
        m = _einsum_m(Rr, CK * kappa)
        h = 0.5 * rot._cross(n, d)
        out = np.empty((12, d.shape[1]))
        out[0:3] = -n
        out[3:6] = h - m
        out[6:9] = n
        out[9:12] = h + m
        return out

    def tangent(self, xa, xb, Ra, Rb) -> np.ndarray:
        """Consistent (analytic) tangent (12, 12, n_el) of ``end_forces`` with respect to the
        element DoFs q = [u_i, w_i, u_j, w_j] (translations [m] and spatial spins [rad] applied as
        ``Λ <- exp(w^) Λ``, eq. 47), material and geometric parts; the same derivative the Newton
        solver otherwise takes by central differences (``newton.element_tangent_fd``).

        Linearisation of the midpoint kinematics (Δw = w_j - w_i, J = T of eq. 34, the left
        differential of exp, and J⁻¹ its inverse):

        * relative rotation ``exp(Θ^) = Λiᵀ Λj`` is perturbed on the left by ``Λiᵀ Δw``, so
          ``δΘ = J⁻¹(Θ) Λiᵀ Δw`` and ``δK = δΘ / L0``;
        * the reference frame ``Λr = Λi exp(Θ^/2)`` turns by the spatial spin
          ``δωr = w_i + ½ Λi J(Θ/2) δΘ = (1 - P) w_i + P w_j`` with ``P = ½ Λi J(Θ/2) J⁻¹(Θ) Λiᵀ``;
        * ``δΓ = Λrᵀ (δd + d^ δωr) / L0`` with d = xj - xi;
        * ``δn = -n^ δωr + Λr C_Γ δΓ``, ``δm = -m^ δωr + Λr C_K δK`` (spatial resultants),
          ``δ(½ n×d) = ½ (-d^ δn + n^ δd)``.

        The result is not symmetric away from equilibrium (spatial spins are not additive
        coordinates); at an equilibrium its symmetric part governs stability.
        """
        fn = _rod_kernel.kernel()
        if fn is not None:                  # a fresh array per call: the caller may keep (or modify) it
            return _rod_kernel.rod_forces_tangent(fn, xa, xb, Ra, Rb, self.rest_length, self.rest_curvature,
                                                  self.rest_strain, self._CG, self._CK, True)[1]
        entry = self._recall(xa, xb, Ra, Rb)
        if entry is not None:               # single use: the caller may keep (or modify) the array
            _, state, K, strains = entry
            return K if K is not None else self._tangent_from(state[2], strains)
        return self._tangent_from(Ra, self._strains(xa, xb, Ra, Rb))

    def _tangent_from(self, Ra, strains) -> np.ndarray:
        """NumPy tangent (12, 12, n_el) at frames Ra of the i ends and the strains of :meth:`_strains`."""
        d, Rr, gamma, kappa, CG, CK, L0 = strains
        theta = (kappa + self.rest_curvature) * L0        # Θ, recovered rather than a second log
        n = _einsum_m(Rr, CG * gamma)
        m = _einsum_m(Rr, CK * kappa)
        # element-major stacks (n_el, 3, 3): matmul on stacks is much cheaper than einsum here
        st = lambda A: A.transpose(2, 0, 1)  # noqa: E731  (a view, cheaper than np.moveaxis)
        Ra_, Rr_ = st(Ra), st(Rr)
        RaT = np.swapaxes(Ra_, 1, 2)
        Jinv = st(rot.t_operator_inverse(theta))
        JinvRaT = Jinv @ RaT
        P = 0.5 * (Ra_ @ (st(rot.t_operator(0.5 * theta)) @ JinvRaT))
        IP = np.eye(3) - P
        D, Nh, Mh = st(rot.hat(d)), st(rot.hat(n)), st(rot.hat(m))
        Cn = (Rr_ * (CG / L0).T[:, None, :]) @ np.swapaxes(Rr_, 1, 2)   # ∂n/∂d = Λr C_Γ Λrᵀ / L0
        Cm = (Rr_ * (CK / L0).T[:, None, :]) @ JinvRaT                  # Λr C_K J⁻¹ Λiᵀ / L0
        G = Cn @ D - Nh                                                   # ∂n/∂ωr
        dn_wi, dn_wj = G @ IP, G @ P
        dm_wi = -(Mh @ IP) - Cm
        dm_wj = -(Mh @ P) + Cm
        DCn = D @ Cn
        dh_ui = 0.5 * (DCn - Nh)                  # ½ (-d^ ∂n/∂u_i - n^), ∂n/∂u_i = -Cn
        dh_uj = -0.5 * (DCn - Nh)
        dh_wi = -0.5 * (D @ dn_wi)
        dh_wj = -0.5 * (D @ dn_wj)
        K = np.empty((d.shape[1], 12, 12))
        K[:, 0:3, 0:3], K[:, 6:9, 0:3] = Cn, -Cn
        K[:, 0:3, 6:9], K[:, 6:9, 6:9] = -Cn, Cn
        K[:, 0:3, 3:6], K[:, 6:9, 3:6] = -dn_wi, dn_wi
        K[:, 0:3, 9:12], K[:, 6:9, 9:12] = -dn_wj, dn_wj
        K[:, 3:6, 0:3], K[:, 9:12, 0:3] = dh_ui, dh_ui
        K[:, 3:6, 6:9], K[:, 9:12, 6:9] = dh_uj, dh_uj
        K[:, 3:6, 3:6], K[:, 9:12, 3:6] = dh_wi - dm_wi, dh_wi + dm_wi
        K[:, 3:6, 9:12], K[:, 9:12, 9:12] = dh_wj - dm_wj, dh_wj + dm_wj
        return K.transpose(1, 2, 0)

    def energy(self, xa, xb, Ra, Rb) -> np.ndarray:
        """Strain energy per element (n_el,) [J]: L0/2 (Γd·C_Γ Γd + Kd·C_K Kd)."""
        _, _, gamma, kappa, CG, CK, L0 = self._strains(xa, xb, Ra, Rb)
        return 0.5 * L0 * (np.sum(CG * gamma * gamma, axis=0) + np.sum(CK * kappa * kappa, axis=0))

    def section_resultants(self, xa, xb, Ra, Rb) -> dict[str, np.ndarray]:
        """Gauss-point (midpoint) results, each (3, n_el), material components:
        ``strain`` Γd (axial strain, shear strains 2, 3), ``curvature`` Kd (twist rate, K2, K3) [1/m],
        ``force`` N (N1 axial, V2, V3) [N], ``moment`` M (T, M2, M3) [N m]; also ``midpoint`` (3, n_el)
        [m] and ``frame`` Λr (3, 3, n_el)."""
        fn = _rod_kernel.kernel()
        if fn is not None and xa.shape[1] == self.n_elements:
            # the compiled loop's strains and frames (the same arithmetic as ``_strains``, bitwise)
            _, gamma, kappa, Rr = _rod_kernel.rod_forces_strains(
                fn, xa, xb, Ra, Rb, self.rest_length, self.rest_curvature, self.rest_strain, self._CG, self._CK)
            CG, CK = self._CG, self._CK
        else:
            _, Rr, gamma, kappa, CG, CK, _ = self._strains(xa, xb, Ra, Rb)
        return {"strain": gamma, "curvature": kappa, "force": CG * gamma, "moment": CK * kappa,
                "midpoint": 0.5 * (xa + xb), "frame": Rr}

    def nodal_stiffness(self) -> np.ndarray:
        """Diagonal stiffness estimates (12, n_el) for the DR masses (eq. 40).

        Translational rows: (EA, GA2, GA3)/L0 [N/m] (directions of the element axes; the DR solver
        uses their maximum, isotropically). Rotational rows, in the material axes (a1, a2, a3):
        (GJ/L0, EI2/L0 + GA3 L0/4, EI3/L0 + GA2 L0/4) [N m/rad] — eq. 40b's EI/L0 plus the
        shear-rotation coupling of the element (the n×d/2 terms of eq. 29), which dominates for
        slender elements and must be included for the explicit scheme to be stable.
        """
        L0 = self.rest_length
        CG, CK = self._CG, self._CK
        t = CG / L0
        r = np.array([CK[0] / L0, CK[1] / L0 + CG[2] * L0 / 4.0, CK[2] / L0 + CG[1] * L0 / 4.0])
        return np.concatenate([t, r, t, r], axis=0)

    def material_stiffness(self, xa, xb, Ra, Rb) -> np.ndarray:
        """Material (elastic) stiffness (12, 12, n_el) [N/m, N, N m/rad] at the current state:
        ``K_m = Bᵀ diag(C_Γ, C_K) B / L0``, symmetric positive semi-definite by construction.

        Bᵀ (12, 6, n_el) is the linear map of eq. 29 from the material resultants (N, M) to the
        end forces: ``f_i = -Λr N``, ``m_i = -Λr M - ½ d^ Λr N``, ``f_j = Λr N``,
        ``m_j = Λr M - ½ d^ Λr N`` (d = xj - xi), so that ``end_forces = Bᵀ C (Γd, Kd)``. K_m omits
        the geometric (stress) part of the tangent and the T(Θ) factors of the exact curvature
        variation; it is the rod's stiffness as if unstressed in its current shape and serves as
        the coupled dynamic-relaxation mass (``solve_dr(mass="stiffness")``), where a matrix that
        stays positive definite in compressed, buckling states is what matters."""
        d, Rr, _, _, CG, CK, L0 = self._strains(xa, xb, Ra, Rb)
        m = xa.shape[1]
        half_dRr = 0.5 * np.einsum("ikn,kjn->ijn", rot.hat(d), Rr)
        BT = np.zeros((12, 6, m))
        BT[0:3, 0:3] = -Rr
        BT[3:6, 0:3] = -half_dRr
        BT[3:6, 3:6] = -Rr
        BT[6:9, 0:3] = Rr
        BT[9:12, 0:3] = -half_dRr
        BT[9:12, 3:6] = Rr
        C = np.concatenate([CG, CK], axis=0) / L0
        return np.einsum("ian,an,jan->ijn", BT, C, BT)

    def dr_stiffness(self, xa, xb, Ra, Rb):
        """Stiffness estimates for the dynamic-relaxation masses at the current state.

        Returns (k_t (n_el,) [N/m], K_r (3, 3, n_el) [N m/rad]) for each end node:
        k_t = max(EA, GA2, GA3)/L0 + |n|/L0 (elastic + geometric), K_r = Λr diag(k_r) Λrᵀ +
        (|n| L0/2 + |m|) 1 with k_r the rotational rows of ``nodal_stiffness`` (elastic, material
        axes of the element) and the isotropic geometric part from the current stress resultants."""
        d, Rr, gamma, kappa, CG, CK, L0 = self._strains(xa, xb, Ra, Rb)
        N = CG * gamma
        M = CK * kappa
        nN = np.sqrt(np.sum(N * N, axis=0))
        nM = np.sqrt(np.sum(M * M, axis=0))
        kt = CG.max(axis=0) / L0 + nN / L0
        kr = self.nodal_stiffness()[3:6]
        Kr = np.einsum("ikn,kn,jkn->ijn", Rr, kr, Rr) + (0.5 * nN * L0 + nM) * np.eye(3)[:, :, None]
        return kt, Kr


_assembly_kernel.register(BeamGEM, _assembly_kernel.ROD, BeamGEM._assembly_args)
