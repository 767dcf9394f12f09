"""Dynamic relaxation for the geometrically exact rod model (thesis section 3.5, eqs. 39-48).

Two kinds of fictitious masses: the thesis's (``mass="lumped"``), where each node J is a rigid
body with mass m_J and spatial inertia i_J (eqs. 40-41, see ``dr_masses``), and a coupled mass
matrix proportional to the material stiffness (``mass="stiffness"``, the default; see below).
One step at load level λ (the held DoFs are set to their targets at step 0; loads are applied
in full):

* out-of-balance forces and moments ``f̃ = λ p - f_int`` (eq. 23) on the free DoFs;
* translations (eqs. 42a, 43), read in central-difference (leapfrog) form with ẋ the half-step
  velocity: ``v+ = ((1 - cΔt/2) v- + Δt f̃_n / m) / (1 + cΔt/2)``, ``x <- x + Δt v+``;
* rotations (eqs. 42b, 44, 45, 47): ``ω̇ = i⁻¹ (f̃_m - ω × i ω - c i ω)``,
  ``ω+ = T(Δt ω-) Δt ω̇ + exp(Δt ω-) ω-``, ``Λ <- exp(Δt ω+) Λ``;
* kinetic energies ``K_t = ½ Σ m |v|²``, ``K_r = ½ Σ ω·iω`` (eq. 48).

Damping: ``"kinetic"`` (default): no viscous damping; all velocities are reset to zero when the
total kinetic energy passes a peak (lumped masses: the state of the step where the decrease is
detected is kept, as in the thesis; coupled mass: the state of the peak, the minimum of the
potential energy along the last move found by a root search on its slope, see ``_peak_state``),
and also when the residual is below ``residual_tol`` while the structure still moves: the state is
then accepted only if, released from rest, the structure gains no kinetic energy (eq. 48). With
lumped masses an energy cycle lasts hundreds of steps; with the coupled masses it lasts a few, and
without that arrest the rod would coast through the equilibrium and stop one step past it.

``"viscous"``: mass-proportional damping ``c = viscous_damping`` [1/s] (eq. 39).

Why a root search and not the secant alone (issue 9): far from the equilibrium a step of the
coupled mass is a linear move of the spins, which stretches the rod to second order; the energy
along the move then grows like t⁴ and the secant of the end slopes puts the peak 5-10x too close
to the start of the move. On a 12 m tube pinned over 10 m (20-40 elements) the first step from
rest overshot the minimum along it 33-fold (slopes -766 J, +2.6e4 J), the second, cut to 3 % by
the rotation cap, ran back nearly along it, and the secant on that second move returned the state
to where the cycle began: a fixed point, i.e. a period-3 cycle at a relative residual of 0.4 until
the step limit (measured; with the root search: 17-34 steps at 10-200 elements, caps 0.2-1 rad).
The root search takes ~1-5 more residual evaluations per reset far from the equilibrium and none
near it (the secant is then exact and its residual is reused for the next step).

Stagnation: a run whose smallest residual has not halved over ``stall_resets`` resets stops with
status ``STATUS_STALLED`` and a message naming what to try (Newton, lumped masses, a closer start).
Known case: a rod whose geometric stiffness dwarfs its material stiffness (a cantilever pulled by
a large axial force, P L² / EI ~ 1e3): the coupled mass, built from the material stiffness only,
then moves only a fraction ~EI / (P L²) of the way per reset in the soft modes.

Lumped masses (``mass="lumped"``, eq. 40): ``M_J = mass_factor Δt²/2 Σ_e k_t`` with k_t = max(EA, GA2, GA3)/L0 (isotropic),
``i_J = β mass_factor Δt²/2 Σ_e Λr k_r Λrᵀ`` with k_r = diag(GJ/L0, EI2/L0 + GA3 L0/4,
EI3/L0 + GA2 L0/4) in the element's material axes (the element's ``nodal_stiffness``). The shear-rotation coupling term
GA L0/4 and ``mass_factor = 2`` (a Gershgorin bound of the element stiffness) make the explicit
scheme stable for any Δt; the thesis's eq. 40 (EI/L0 only, factor 1) is recovered with
``mass_factor=1`` but is then unstable for slender elements unless β is large. Because the
masses scale with Δt², the sequence of states does not depend on Δt (default 1 s).

Coupled masses (``mass="stiffness"``, the default, beyond the thesis): the mass matrix on the free
DoFs is ``M = mass_factor Δt²/2 K_m`` with K_m the assembled *material* stiffness of the rods at the
current state (``BeamGEM.material_stiffness``: ``Bᵀ C B / L0``, symmetric positive definite once the
supports remove the rigid-body motions; other element groups contribute their tangent, symmetrised),
factorised at the start and at every kinetic-damping reset. The step is the same central-difference
update ``v+ = ((1 - cΔt/2) v- + Δt M⁻¹ f̃) / (1 + cΔt/2)`` for translations and spins together (no
gyroscopic term: the fictitious dynamics only has to come to rest at the static equilibrium, which
does not depend on the masses). With lumped masses the step count of an explicit scheme grows with
the square root of the stiffness ratio of the structure (about (EA L²/EI)^½ for a bent rod: ~10⁴
steps for the thesis's elastica); with M ∝ K_m the slow bending modes and the stiff axial/shear
modes get the same fictitious frequency, and near the equilibrium, where M⁻¹ K_t ≈ 2/mass_factor
(the eigenvalues of K_m⁻¹ K_t lie in 0.98..1.02 at the §3.6.1 elastica: the geometric stiffness of
a bent rod is small against K_m), a step from rest is a Newton step with the material stiffness. Far from the equilibrium (e.g. the thesis's
straight rod squeezed by 7 %) the path stays a dynamic one, with the whole step scaled down to the
rotation cap. The reported kinetic energies are ½ vᵀ M v over the translational and the rotational
DoFs (diagonal blocks of M); the reset tests the total ½ vᵀ M v.

Convergence: relative residual (as in the Newton solver) <= ``residual_tol`` AND both kinetic
energies <= ``energy_tol`` [J] (default: 1e-12 times the largest kinetic energy of the run).
"""

from __future__ import annotations

import time
from typing import Callable

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import brentq

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.solvers.newton import _group_tangent, _measure, _Pattern, roundoff_floor
from bendact_cli.mechanics.solvers.result import SolverResult

__all__ = ["solve_dr", "dr_masses", "dr_stiffness_mass"]

MASS_KINDS = ("lumped", "stiffness")
#: default cap of the nodal rotation per step [rad] for each mass kind
AUTO_STEP_ROTATION = {"lumped": 0.05, "stiffness": 0.5}
#: default step limit for each mass kind. Coupled mass: measured counts 3-103 over the 392 bent
#: rods of tests/verification/test_dr_family.py, 701 for the thesis's straight-start elastica at
#: 1000 elements (the farthest start tried); lumped masses: 1.3e4-6.6e4 for the thesis cases
#: (``benchmarks/RESULTS.md``)
DEFAULT_MAX_STEPS = {"lumped": 200_000, "stiffness": 5_000}
#: default stagnation window [kinetic-damping resets] for each mass kind (None: no detection).
#: Coupled mass: the family converges with 50 (a window of 10 would stop 21 of its members, 20
#: none of the slowest measured); lumped masses: their residual stays flat over hundreds of resets
#: on the way to convergence (2094 resets in the §3.6.2 form-finding run)
DEFAULT_STALL_RESETS = {"lumped": None, "stiffness": 50}
#: the smallest residual must fall at least by this factor over the window
STALL_PROGRESS = 0.5
#: root search of the peak state: at most this many residual evaluations per reset, and the
#: tolerance on the slope of the energy along the move relative to its end slopes
PEAK_MAX_EVALS = 6
PEAK_RTOL = 0.25
#: status of a run stopped by the stagnation detection (0 converged, 1 step limit, 2 diverged)
STATUS_STALLED = 4


def dr_masses(model, x, F, dt: float = 1.0, beta: float = 1.0, mass_factor: float = 2.0):
    """Fictitious nodal masses (n,) [kg], spatial inertias (3, 3, n) [kg m^2] and the inverses
    of the inertias at state (x, F) (eqs. 40-41).

    m_J = mass_factor Δt²/2 Σ_e k_t and i_J = β mass_factor Δt²/2 Σ_e K_r over the elements at
    node J, with the groups' ``dr_stiffness(xa, xb, Ra, Rb) -> (k_t (n_el,), K_r (3, 3, n_el))``
    when they have it (beams: elastic stiffness in the element's midpoint axes plus a geometric
    part from the current forces), otherwise from ``nodal_stiffness()`` (max translational row,
    isotropic). The thesis pushes I_J forward with the nodal frame Λ_J (eq. 41); the element frames
    are used here because a nodal frame far from its elements' (e.g. the initial spherical
    interpolation) would put the small torsional inertia on a stiff bending axis and make the
    explicit scheme unstable. Nodes whose rotations are all held get the identity inertia."""
    n = model.n_nodes
    kt = np.zeros(n)
    S = np.zeros((9, n))
    eye = np.eye(3).reshape(9, 1)
    for g in model.groups:
        nodes = np.asarray(g.nodes)
        if nodes.shape[1] == 0:
            continue
        if hasattr(g, "dr_stiffness"):
            kte, Kre = g.dr_stiffness(*model.element_states(x, F, g))
            kti = ktj = np.asarray(kte, float)
            Si = Sj = np.asarray(Kre, float).reshape(9, -1)
        else:
            k = np.asarray(g.nodal_stiffness(), float)
            kti, ktj = k[0:3].max(axis=0), k[6:9].max(axis=0)
            Si = eye * k[3:6].max(axis=0)
            Sj = eye * k[9:12].max(axis=0)
        kt += np.bincount(nodes[0], weights=kti, minlength=n) + np.bincount(nodes[1], weights=ktj, minlength=n)
        if g.uses_rotations:
            for comp in range(9):
                S[comp] += (np.bincount(nodes[0], weights=Si[comp], minlength=n)
                            + np.bincount(nodes[1], weights=Sj[comp], minlength=n))
    scale = mass_factor * 0.5 * dt * dt
    mass = np.where(kt > 0, scale * kt, 1.0)
    S = S.reshape(3, 3, n) * (beta * scale)
    all_held = np.all(model.held_dofs()[3:], axis=0)
    S[:, :, all_held] = np.eye(3)[:, :, None]
    tr = np.einsum("iin->n", S)
    if np.any(tr <= 0):
        node = int(np.flatnonzero(tr <= 0)[0])
        raise DesignError(f"node {node} has free rotations but no rotational stiffness", key=f"nodes[{node}]")
    Sinv = np.moveaxis(np.linalg.inv(np.moveaxis(S, 2, 0)), 0, 2)
    return mass, S, Sinv


def dr_stiffness_mass(model, x, F, pattern=None, dt: float = 1.0, mass_factor: float = 2.0):
    """Coupled DR mass matrix on the free DoFs at state (x (3, n), F (3, 3, n)) (``mass="stiffness"``).

    Returns ``M`` — (nf, nf) dense array, or CSC sparse matrix above ``DENSE_LIMIT`` free DoFs —
    ``M = mass_factor Δt²/2 K_m`` [kg, kg m, kg m²] with K_m assembled from the groups'
    ``material_stiffness`` (12, 12, n_el) where they have one, otherwise from their tangent
    (symmetrised). DoF order as in the Newton solver (node-major, u then spins)."""
    pattern = _Pattern(model, model.free_dofs()) if pattern is None else pattern
    nf = pattern.nf
    vals = []
    for g, sel, _, _, _ in pattern.groups:
        states = model.element_states(x, F, g)
        if hasattr(g, "material_stiffness"):
            Ke = np.asarray(g.material_stiffness(*states), float)
        else:
            Ke = _group_tangent(g, *states)
            Ke = 0.5 * (Ke + Ke.transpose(1, 0, 2))
        vals.append(Ke.ravel()[sel])
    v = mass_factor * 0.5 * dt * dt * (np.concatenate(vals) if vals else np.zeros(0))
    if pattern.dense:
        r = np.concatenate([g[2] for g in pattern.groups]) if vals else np.zeros(0, int)
        c = np.concatenate([g[3] for g in pattern.groups]) if vals else np.zeros(0, int)
        return np.bincount(r * nf + c, weights=v, minlength=nf * nf).reshape(nf, nf)
    return pattern.csc(v)


class _LumpedMass:
    """Nodal masses and spatial inertias (eqs. 40-41) and the velocity update of eqs. 42-45."""

    def __init__(self, model, dt, beta, mass_factor, c):
        self.model, self.dt, self.beta, self.mass_factor, self.c = model, dt, beta, mass_factor, c

    def update(self, x, F):
        self.mass, self.inertia, self.inertia_inv = dr_masses(self.model, x, F, self.dt, self.beta,
                                                              self.mass_factor)
        self.b_t = self.dt / (self.mass * (1.0 + 0.5 * self.c * self.dt))

    def velocities(self, v, w, r, free_t, free_r):
        dt, c = self.dt, self.c
        v = (1.0 - 0.5 * c * dt) / (1.0 + 0.5 * c * dt) * v + self.b_t * r[:3]
        v[~free_t] = 0.0
        iw = np.einsum("ijn,jn->in", self.inertia, w)
        rhs = r[3:] - rot._cross(w, iw) - c * iw
        wdot = np.einsum("ijn,jn->in", self.inertia_inv, rhs)
        # eq. 44: ω+ = T(Δω) Δω̇ + exp(Δω^) ω, with exp(Δω^) ω = ω exactly since Δω = ω Δt ∥ ω
        w = rot.t_operator_apply(w * dt, wdot * dt) + w
        w[~free_r] = 0.0
        return v, w

    def energies(self, v, w):
        return (0.5 * float(np.sum(self.mass * np.sum(v * v, axis=0))),
                0.5 * float(np.einsum("in,ijn,jn->", w, self.inertia, w)))


class _StiffnessMass:
    """Coupled mass ``mass_factor Δt²/2 K_m`` (see ``dr_stiffness_mass``), factorised."""

    def __init__(self, model, dt, mass_factor, c):
        self.model, self.dt, self.mass_factor, self.c = model, dt, mass_factor, c
        self.pattern = _Pattern(model, model.free_dofs())
        flat = np.zeros((6, model.n_nodes), bool)
        flat[:3] = True
        self.is_t = self.pattern.reduce(flat)

    def update(self, x, F):
        M = dr_stiffness_mass(self.model, x, F, self.pattern, self.dt, self.mass_factor)
        self.M = M
        self.solve = _spd_solver(M, self.pattern.dense)

    def velocities(self, v, w, r, free_t, free_r):
        dt, c, pat = self.dt, self.c, self.pattern
        q = pat.reduce(np.concatenate([v, w]))
        q = ((1.0 - 0.5 * c * dt) * q + dt * self.solve(pat.reduce(r))) / (1.0 + 0.5 * c * dt)
        full = pat.expand(q)
        return full[:3], full[3:]

    def energies(self, v, w):
        q = self.pattern.reduce(np.concatenate([v, w]))
        qt = np.where(self.is_t, q, 0.0)     # the diagonal blocks without slicing M
        qr = q - qt
        Mqt, Mqr = self.M @ qt, self.M @ qr
        self.total = 0.5 * float(q @ (Mqt + Mqr))
        return 0.5 * float(qt @ Mqt), 0.5 * float(qr @ Mqr)


def _spd_solver(M, dense: bool):
    """Solve function of the symmetric positive definite matrix M (Cholesky; sparse: LDLᵀ-like
    LU without pivoting, positive pivots checked). A matrix that is not positive definite (a
    free DoF without stiffness, a compressed non-beam member) is shifted by a growing fraction
    of its diagonal until it is; a zero diagonal is a mechanism and raises DesignError."""
    diag = np.asarray(M.diagonal() if not dense else np.diag(M), float)
    if diag.size and (not np.all(np.isfinite(diag)) or np.any(diag <= 0)):
        k = int(np.flatnonzero(~(diag > 0))[0]) if np.any(~(diag > 0)) else 0
        raise DesignError(f"the stiffness mass has no stiffness on free DoF {k} (a mechanism); hold more DoFs "
                          "or use mass: lumped", key="solver.dr.mass")
    for shift in (0.0, 1e-12, 1e-9, 1e-6, 1e-4, 1e-2, 1.0):
        if dense:
            try:
                cho = sla.cho_factor(M + shift * np.diag(diag) if shift else M, check_finite=False)
            except np.linalg.LinAlgError:
                continue
            return lambda b, cho=cho: sla.cho_solve(cho, b, check_finite=False)
        A = (M + shift * sp.diags(diag)).tocsc() if shift else M.tocsc()
        try:
            lu = spla.splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True})
        except RuntimeError:
            continue
        if np.all(lu.U.diagonal() > 0):
            return lu.solve
    raise DesignError("the stiffness mass is not positive definite (a mechanism?); use mass: lumped",
                      key="solver.dr.mass")


def _peak_state(x, F, r, r_prev, last_move, residual=None, max_evals: int = PEAK_MAX_EVALS,
                rtol: float = PEAK_RTOL):
    """State of the kinetic-energy peak on the last move (coupled masses).

    The peak is where the potential energy is least along the move d = (Δt v, Δt w) from the
    previous state to (x, F): with the directional derivatives g(0) = -r_prev·d < 0 before and
    g(1) = -r·d > 0 after the move (virtual work of the out-of-balance forces and moments on the
    translations and spins), the root of g(t) on (0, 1). The first guess is the secant
    g0 / (g0 - g1), exact for a quadratic energy. Far from the equilibrium the energy along a move
    is not quadratic: a linear move of the spins stretches the rod to second order, so the axial
    energy grows like t⁴ and the secant falls 5-10x short of the minimum (measured on a pinned
    rod, L/c = 1.6: secant 0.03-0.07, minimum 0.3-0.4 of the move). With ``residual(x, F) ->
    (relative residual, r (6, n))`` given, the root is refined by Brent's method until
    |g(t)| <= rtol min(|g0|, g1) or about ``max_evals`` residual evaluations (the best one is kept).

    Returns ``(x, F, measured)``; ``measured`` is ``(relative residual, r)`` at the returned
    state when it was evaluated (the caller reuses it), else None. With lumped masses an energy
    cycle lasts hundreds of steps and the current state is kept (the thesis's reset); here a cycle
    lasts a few steps and keeping the state one step past the peak would overshoot by up to a
    whole step."""
    dx, dw = last_move

    def g_of(rr):
        return -float(np.sum(rr[:3] * dx) + np.sum(rr[3:] * dw))

    def state(t):   # the state at the fraction t of the move, reached back from its end
        return x - (1.0 - t) * dx, rot.rotate_frames(-(1.0 - t) * dw, F)

    g0, g1 = g_of(r_prev), g_of(r)
    if not (g0 < 0.0 < g1):
        return x, F, None
    t = g0 / (g0 - g1)
    if residual is None:
        xt, Ft = state(t)
        return xt, Ft, None
    tol = rtol * min(-g0, g1)
    best = []          # (|g|, t, x, F, measured) of the best evaluated fraction

    def g_at(t):
        if t <= 0.0 or t >= 1.0:          # the ends are known: no evaluation
            return g0 if t <= 0.0 else g1
        xt, Ft = state(t)
        measured = residual(xt, Ft)
        gt = g_of(measured[1])
        if not best or abs(gt) < best[0][0]:
            best[:] = [(abs(gt), t, xt, Ft, measured)]
        if not np.isfinite(gt) or abs(gt) <= tol:
            raise _PeakFound
        return gt

    try:
        # Brent's method on (0, 1): its first step is the secant (exact for a quadratic
        # energy), then interpolation where it works and bisection where it stalls
        brentq(g_at, 0.0, 1.0, maxiter=max_evals, disp=False)
    except _PeakFound:
        pass
    _, _, xt, Ft, measured = best[0]
    return xt, Ft, measured


class _PeakFound(Exception):
    """The peak search reached its tolerance (stops ``brentq`` early)."""


def solve_dr(model, x0=None, frames0=None, *, dt: float = 1.0, beta: float = 10.0, mass_factor: float = 2.0,
             mass: str = "stiffness", damping: str = "kinetic", viscous_damping: float | None = None,
             max_steps: int | None = None, energy_tol: float | None = None, residual_tol: float = 1e-6,
             load_factor: float = 1.0,
             snapshot_steps=(), record_energy: bool = False, history_every: int = 1,
             inertia_update_every: int = 50, max_step_rotation: float | None | str = "auto",
             stall_resets: int | None | str = "auto",
             progress: Callable[[int, float, float], None] | None = None,
             **unknown) -> SolverResult:
    """Static equilibrium by dynamic relaxation (eqs. 39-48), see the module docstring.

    Parameters
    ----------
    model: Model
    x0, frames0: initial state (3, n), (3, 3, n); default the model's positions/frames.
    dt: time step [s] (the fictitious masses scale with dt², so the path does not depend on it).
    beta: factor on the rotational inertias (eq. 40b). Default 10: with 1 the rotations of nearly
        inextensible rods run ahead of the translations and DR can drift to a wrong state
        (section 3.6.3) or an inverted branch (3.6.1 from the straight rod); 10 is robust and at
        most ~1.5x slower.
    mass_factor: safety factor on the masses (2 = stable, see the module docstring).
    mass: "stiffness" (default: coupled mass proportional to the material stiffness, see the
        module docstring; ``beta`` is not used) or "lumped" (the thesis's eqs. 40-41: nodal masses
        and inertias).
    damping: "kinetic" (default, velocity reset at kinetic-energy peaks) or "viscous".
    viscous_damping: c [1/s] for "viscous" (default 0.02/dt).
    max_steps: step limit (status 1 when reached); None (default): ``DEFAULT_MAX_STEPS[mass]``.
    energy_tol: kinetic-energy limit [J] of eq. 48 (default 1e-12 x the peak kinetic energy).
    residual_tol: relative residual limit.
    load_factor: λ applied to the nodal loads.
    snapshot_steps: steps at which the positions are stored in ``snapshots`` (0 = initial state).
    record_energy: also record the strain energy in the history (one more kernel call per step).
    history_every: record the history every k steps (the last step is always recorded).
    max_step_rotation: cap [rad] of the nodal rotation per step (and of the translation per step,
        times the mean element length): keeps the first steps from a far-off initial geometry in
        the range where the explicit scheme is stable; inactive near equilibrium. None: no cap;
        "auto" (default): 0.05 with lumped masses, 0.5 with the coupled mass (whose steps are
        scaled as a whole, so the cap acts as a trust region on a Newton-like step).
    inertia_update_every: with viscous damping, recompute the masses and inertias every k steps
        (with kinetic damping they are recomputed at every velocity reset).
    stall_resets: stagnation window k: stop early (status ``STATUS_STALLED``, message naming what
        to try) when the smallest relative residual of the run has not fallen by the factor
        ``STALL_PROGRESS`` over the last k kinetic-damping resets. None: never; "auto" (default):
        ``DEFAULT_STALL_RESETS[mass]``. Kinetic damping only.
    progress: optional ``progress(step, residual, kinetic_energy)`` called after every step
        (relative residual, total kinetic energy [J]); for a progress display, keep it cheap.
    """
    if unknown:
        raise TypeError(f"solve_dr: unknown option(s) {', '.join(sorted(unknown))}")
    if mass not in MASS_KINDS:
        raise DesignError(f"mass must be one of {', '.join(MASS_KINDS)}, got {mass!r}", key="mass")
    if max_step_rotation == "auto":
        max_step_rotation = AUTO_STEP_ROTATION[mass]
    if max_steps is None:
        max_steps = DEFAULT_MAX_STEPS[mass]
    if stall_resets == "auto":
        stall_resets = DEFAULT_STALL_RESETS[mass]
    if stall_resets is not None and not int(stall_resets) >= 1:
        raise DesignError(f"stall_resets must be a positive number of resets, got {stall_resets!r}",
                          key="stall_resets")
    if damping not in ("kinetic", "viscous"):
        raise DesignError(f"damping must be 'kinetic' or 'viscous', got {damping!r}", key="damping")
    if not dt > 0 or not beta > 0 or not mass_factor > 0:
        raise DesignError("dt, beta and mass_factor must be positive", key="solver")
    t0 = time.perf_counter()
    x = np.array(model.positions if x0 is None else x0, dtype=float, copy=True)
    F = np.array(model.frames if frames0 is None else frames0, dtype=float, copy=True)
    x = model.target_positions(x)
    F = model.target_frames(F)
    held = model.held_dofs()
    free = ~held
    free_t = free[:3]
    free_r = free[3:]
    c = 0.0
    if damping == "viscous":
        c = float(viscous_damping) if viscous_damping is not None else 0.02 / dt
    masses = (_LumpedMass(model, dt, beta, mass_factor, c) if mass == "lumped"
              else _StiffnessMass(model, dt, mass_factor, c))
    masses.update(x, F)
    v = np.zeros_like(x)
    w = np.zeros_like(x)
    loads = model.nodal_loads
    Lc = model.characteristic_length()
    floor = roundoff_floor(model, x)
    snap = set(int(s) for s in snapshot_steps)
    snapshots = [(0, x.copy())] if 0 in snap else []
    hist = {k: [] for k in ("step", "kinetic_translational", "kinetic_rotational", "residual_norm",
                            "curve_length", "strain_energy", "load_factor")}
    ke_prev = 0.0
    ke_peak = 0.0
    status, message = 1, f"dynamic relaxation did not converge in {max_steps} steps"
    res = np.inf
    step = 0
    resets = 0
    moving = False
    r_prev, last_move = None, None
    res_best = np.inf
    best_at_reset = []          # smallest residual of the run at each kinetic-damping reset
    stalled = False
    measured = None             # (residual, r) of the current state when already evaluated
    n_evals = 0                 # residual evaluations of the peak searches beyond the steps

    def residual_at(xs, Fs):
        nonlocal n_evals
        n_evals += 1
        return _measure(model, xs, Fs, loads, load_factor, free, Lc, floor)

    for step in range(1, max_steps + 1):
        if measured is None:
            res, r = _measure(model, x, F, loads, load_factor, free, Lc, floor)
        else:
            (res, r), measured = measured, None
            n_evals -= 1        # this evaluation stands for the step's own
        res_best = min(res_best, res)
        if damping == "kinetic" and moving and res <= residual_tol:
            # in balance but still moving: arrest here (a kinetic-damping reset); the state is
            # accepted if the structure, released from rest, then stays at rest (eq. 48)
            v[:] = 0.0
            w[:] = 0.0
            ke_prev = 0.0
            resets += 1
            masses.update(x, F)
        # --- velocities (eqs. 42-45; coupled: v+ from M⁻¹ f̃ for all free DoFs at once)
        v, w = masses.velocities(v, w, r, free_t, free_r)
        if max_step_rotation is not None:   # limit the transient: spin per step <= cap (rad)
            wn = np.sqrt(np.einsum("in,in->n", w, w)) * dt
            vn = np.sqrt(np.einsum("in,in->n", v, v)) * dt
            cap_w = np.minimum(1.0, max_step_rotation / np.maximum(wn, 1e-300))
            cap_v = np.minimum(1.0, max_step_rotation * Lc / np.maximum(vn, 1e-300))
            if mass == "stiffness":   # one factor for all nodes: keeps the coupled step's direction
                cap_w = cap_v = min(cap_w.min(initial=1.0), cap_v.min(initial=1.0))
            w = w * cap_w
            v = v * cap_v
        # --- kinetic energies (eq. 48) at the new velocities
        ke_t, ke_r = masses.energies(v, w)
        ke = getattr(masses, "total", ke_t + ke_r)
        ke_peak = max(ke_peak, ke)
        e_tol = energy_tol if energy_tol is not None else 1e-12 * ke_peak
        converged = res <= residual_tol and ke_t <= e_tol and ke_r <= e_tol
        finite = np.isfinite(res) and np.isfinite(ke)
        # --- position and frame update (eqs. 43a, 47)
        if converged or not finite:
            pass
        elif damping == "kinetic" and ke < ke_prev:
            # peak passed: restart from rest near the peak
            if mass == "stiffness":
                x, F, measured = _peak_state(x, F, r, r_prev, last_move, residual_at)
            v[:] = 0.0
            w[:] = 0.0
            ke_prev = 0.0
            resets += 1
            moving = False
            masses.update(x, F)
            best_at_reset.append(res_best)
            k = stall_resets
            stalled = (k is not None and len(best_at_reset) > k
                       and not best_at_reset[-1] <= STALL_PROGRESS * best_at_reset[-1 - k])
        else:
            last_move = (dt * v, dt * w)
            r_prev = r
            x = x + dt * v
            F = rot.rotate_frames(dt * w, F)
            ke_prev = ke
            moving = True
            if damping == "viscous" and step % inertia_update_every == 0:
                masses.update(x, F)
        if step % history_every == 0 or converged or step == max_steps:
            hist["step"].append(step)
            hist["kinetic_translational"].append(ke_t)
            hist["kinetic_rotational"].append(ke_r)
            hist["residual_norm"].append(res)
            hist["curve_length"].append(model.curve_length(x))
            hist["strain_energy"].append(model.strain_energy(x, F) if record_energy else np.nan)
            hist["load_factor"].append(load_factor)
        if step in snap:
            snapshots.append((step, x.copy()))
        if progress is not None:
            progress(step, float(res), float(ke))
        if not finite:
            status, message = 2, f"dynamic relaxation diverged at step {step}"
            break
        if converged:
            status, message = 0, (f"converged in {step} steps ({resets} kinetic-damping resets"
                                  + (f", {n_evals} more residual evaluations in the peak searches" if n_evals else "")
                                  + f"): relative residual {res:.2e}, kinetic energy {ke:.2e} J")
            break
        if stalled:
            status, message = STATUS_STALLED, (
                f"dynamic relaxation stalled at step {step}: the smallest relative residual "
                f"({res_best:.2e}) fell by less than {1 / STALL_PROGRESS:.0f}x over the last {stall_resets} "
                f"kinetic-damping resets; try solver.method: newton, "
                + ("solver.dr.mass: lumped, " if mass == "stiffness" else "")
                + "or a start closer to the answer (e.g. geometry: nodes_csv of an earlier run)")
            break
    # re-orthonormalise frames exactly (they stay orthonormal to round-off, this removes drift)
    u, _, vt = np.linalg.svd(np.moveaxis(F, 2, 0))
    F = np.moveaxis(u @ vt, 0, 2)
    res_final, _ = _measure(model, x, F, loads, load_factor, free, Lc, floor)
    return SolverResult(x=x, frames=F, success=status == 0, status=status, message=message, iterations=step,
                        history={k: np.asarray(vv) for k, vv in hist.items()},
                        reactions=model.reactions(x, F, load_factor), snapshots=snapshots,
                        load_factor=load_factor, residual=res_final, solver="dr",
                        wall_time=time.perf_counter() - t0)
