"""Dynamic relaxation for the geometrically exact rod model (thesis section 3.5, eqs. 39-48).

Each node J is a fictitious rigid body with mass m_J and spatial inertia i_J (eqs. 40-41, see
``dr_inertias``).
One step at load level λ (the held DoFs are set to their targets at step 0; loads are applied
in full):

* out-of-balance forces and moments ``f̃ = λ p - f_int`` (eq. 23) on the free DoFs;
* translations (eqs. 42a, 43), read in central-difference (leapfrog) form with ẋ the half-step
  velocity: ``v+ = ((1 - cΔt/2) v- + Δt f̃_n / m) / (1 + cΔt/2)``, ``x <- x + Δt v+``;
* rotations (eqs. 42b, 44, 45, 47): ``ω̇ = i⁻¹ (f̃_m - ω × i ω - c i ω)``,
  ``ω+ = T(Δt ω-) Δt ω̇ + exp(Δt ω-) ω-``, ``Λ <- exp(Δt ω+) Λ``;
* kinetic energies ``K_t = ½ Σ m |v|²``, ``K_r = ½ Σ ω·iω`` (eq. 48).

Damping: ``"kinetic"`` (default): no viscous damping; all velocities are reset to zero when the
total kinetic energy passes a peak (the state of the step where the decrease is detected is kept).
``"viscous"``: mass-proportional damping ``c = viscous_damping`` [1/s] (eq. 39).

Masses (eq. 40): ``M_J = mass_factor Δt²/2 Σ_e k_t`` with k_t = max(EA, GA2, GA3)/L0 (isotropic),
``i_J = β mass_factor Δt²/2 Σ_e Λr k_r Λrᵀ`` with k_r = diag(GJ/L0, EI2/L0 + GA3 L0/4,
EI3/L0 + GA2 L0/4) in the element's material axes (the element's ``nodal_stiffness``). The shear-rotation coupling term
GA L0/4 and ``mass_factor = 2`` (a Gershgorin bound of the element stiffness) make the explicit
scheme stable for any Δt; the thesis's eq. 40 (EI/L0 only, factor 1) is recovered with
``mass_factor=1`` but is then unstable for slender elements unless β is large. Because the
masses scale with Δt², the sequence of states does not depend on Δt (default 1 s).

Convergence: relative residual (as in the Newton solver) <= ``residual_tol`` AND both kinetic
energies <= ``energy_tol`` [J] (default: 1e-12 times the largest kinetic energy of the run).
"""

from __future__ import annotations

import time

import numpy as np

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.solvers.newton import _measure, roundoff_floor
from bendact_cli.mechanics.solvers.result import SolverResult

__all__ = ["solve_dr", "dr_masses"]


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


def solve_dr(model, x0=None, frames0=None, *, dt: float = 1.0, beta: float = 10.0, mass_factor: float = 2.0,
             damping: str = "kinetic", viscous_damping: float | None = None, max_steps: int = 200_000,
             energy_tol: float | None = None, residual_tol: float = 1e-6, load_factor: float = 1.0,
             snapshot_steps=(), record_energy: bool = False, history_every: int = 1,
             inertia_update_every: int = 50, max_step_rotation: float | None = 0.05,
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
    damping: "kinetic" (default, velocity reset at kinetic-energy peaks) or "viscous".
    viscous_damping: c [1/s] for "viscous" (default 0.02/dt).
    max_steps: step limit (status 1 when reached).
    energy_tol: kinetic-energy limit [J] of eq. 48 (default 1e-12 x the peak kinetic energy).
    residual_tol: relative residual limit.
    load_factor: λ applied to the nodal loads.
    snapshot_steps: steps at which the positions are stored in ``snapshots`` (0 = initial state).
    record_energy: also record the strain energy in the history (one more kernel call per step).
    history_every: record the history every k steps (the last step is always recorded).
    max_step_rotation: cap [rad] of the nodal rotation per step (and of the translation per step,
        times the mean element length): keeps the first steps from a far-off initial geometry in
        the range where the explicit scheme is stable; inactive near equilibrium. None: no cap.
    inertia_update_every: with viscous damping, recompute the masses and inertias every k steps
        (with kinetic damping they are recomputed at every velocity reset).
    """
    if unknown:
        raise TypeError(f"solve_dr: unknown option(s) {', '.join(sorted(unknown))}")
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
    mass, inertia, inertia_inv = dr_masses(model, x, F, dt, beta, mass_factor)
    c = 0.0
    if damping == "viscous":
        c = float(viscous_damping) if viscous_damping is not None else 0.02 / dt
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
    a_t = (1.0 - 0.5 * c * dt) / (1.0 + 0.5 * c * dt)
    b_t = dt / (mass * (1.0 + 0.5 * c * dt))
    for step in range(1, max_steps + 1):
        res, r = _measure(model, x, F, loads, load_factor, free, Lc, floor)
        # --- translations (eqs. 42a, 43)
        v = a_t * v + b_t * r[:3]
        v[~free_t] = 0.0
        # --- rotations (eqs. 42b, 44, 45)
        iw = np.einsum("ijn,jn->in", inertia, w)
        rhs = r[3:] - rot._cross(w, iw) - c * iw
        wdot = np.einsum("ijn,jn->in", inertia_inv, rhs)
        dw = w * dt
        # eq. 44: ω+ = T(Δω) Δω̇ + exp(Δω^) ω, with exp(Δω^) ω = ω exactly since Δω = ω Δt ∥ ω
        w_new = rot.t_operator_apply(dw, wdot * dt) + w
        w_new[~free_r] = 0.0
        w = w_new
        if max_step_rotation is not None:   # limit the transient: spin per step <= cap (rad)
            wn = np.sqrt(np.einsum("in,in->n", w, w)) * dt
            w = w * np.minimum(1.0, max_step_rotation / np.maximum(wn, 1e-300))
            vn = np.sqrt(np.einsum("in,in->n", v, v)) * dt
            v = v * np.minimum(1.0, max_step_rotation * Lc / np.maximum(vn, 1e-300))
        # --- kinetic energies (eq. 48) at the new velocities
        ke_t = 0.5 * float(np.sum(mass * np.sum(v * v, axis=0)))
        ke_r = 0.5 * float(np.einsum("in,ijn,jn->", w, inertia, w))
        ke = ke_t + ke_r
        ke_peak = max(ke_peak, ke)
        # --- position and frame update (eqs. 43a, 47)
        if damping == "kinetic" and ke < ke_prev and resets < max_steps:
            # peak passed: stay at the current state (near the peak) and restart from rest
            v[:] = 0.0
            w[:] = 0.0
            ke_prev = 0.0
            resets += 1
            mass, inertia, inertia_inv = dr_masses(model, x, F, dt, beta, mass_factor)
            b_t = dt / (mass * (1.0 + 0.5 * c * dt))
        else:
            x = x + dt * v
            F = np.einsum("ijn,jkn->ikn", rot.expm_so3(dt * w), F)
            ke_prev = ke
            if damping == "viscous" and step % inertia_update_every == 0:
                mass, inertia, inertia_inv = dr_masses(model, x, F, dt, beta, mass_factor)
            b_t = dt / (mass * (1.0 + 0.5 * c * dt))
        e_tol = energy_tol if energy_tol is not None else 1e-12 * ke_peak
        converged = res <= residual_tol and ke_t <= e_tol and ke_r <= e_tol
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
        if not np.isfinite(res) or not np.isfinite(ke):
            status, message = 2, f"dynamic relaxation diverged at step {step}"
            break
        if converged:
            status, message = 0, (f"converged in {step} steps ({resets} kinetic-damping resets): relative "
                                  f"residual {res:.2e}, kinetic energy {ke:.2e} J")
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
