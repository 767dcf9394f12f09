"""Linear transient response about an equilibrium state: Newmark time stepping, Rayleigh damping, and the
sudden loss of a cable element.

Equations (free DoFs, the matrices of :mod:`bendact_cli.mechanics.modal`):

    M ü + C u̇ + K u = Δp(t),      u(0) = u̇(0) = 0,

u the displacement from the state, K its tangent stiffness, M its mass, C = a₀ M + a₁ K (Rayleigh:
damping ratio ζ at the two circular frequencies ω₁, ω₂, a₀ = 2ζ ω₁ω₂/(ω₁+ω₂), a₁ = 2ζ/(ω₁+ω₂)).
Newmark's average-acceleration method (β = 1/4, γ = 1/2: unconditionally stable, no numerical damping,
second order; Newmark 1959, e.g. Chopra, Dynamics of Structures, §5.4); the effective stiffness
K + γ/(β Δt) C + M/(β Δt²) is factorised once.

Sudden cable loss (:func:`cable_loss_response`): at equilibrium the external loads balance the internal
forces of all members, so removing one cable element leaves its end forces f_e unbalanced: the
structure without it is driven by the step Δp = f_e H(t) (the cable's pull released at once). Linear:
the response of the tangent of the remaining structure; valid while the displacements stay small and the
other tension-only members stay taut (the result reports the lowest tension they reach). The static
response of the same linear system is u_s = K⁻¹ Δp; a single-DOF system peaks at exactly 2 u_s undamped
(1 + exp(-ζπ/√(1-ζ²)) damped), the usual dynamic amplification factor 2 of sudden loss.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from bendact_cli.errors import DesignError
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.modal import (_TautOnly, expand_mode, free_index, mass_matrix, modal_analysis,
                                          stiffness_matrix)

#: the damaged structure is a mechanism when its lowest ω² is below this fraction of the intact one's
MECHANISM_FRACTION = 1e-6

__all__ = ["MECHANISM_FRACTION", "rayleigh_damping", "newmark", "TransientResult", "CableLossResult", "cable_loss_response"]


def rayleigh_damping(M, K, zeta: float, omega1: float, omega2: float):
    """C = a₀ M + a₁ K with damping ratio ``zeta`` at the circular frequencies ω₁, ω₂ [rad/s]."""
    if not (0.0 <= zeta < 1.0):
        raise DesignError(f"damping ratio must lie in [0, 1), got {zeta:g}", key="dynamics.damping_ratio")
    a0 = 2 * zeta * omega1 * omega2 / (omega1 + omega2)
    a1 = 2 * zeta / (omega1 + omega2)
    return (a0 * sp.csc_matrix(M) + a1 * sp.csc_matrix(K)).tocsc()


@dataclass
class TransientResult:
    """t (n_steps + 1,) [s]; u (nf, n_steps + 1) displacements of the recorded DoFs (all when ``record`` is
    None); peak (nf,) max |u| over time of every DoF; peak_time (nf,) [s]; energy (n_steps + 1,) [J] the
    strain + kinetic energy."""

    t: np.ndarray
    u: np.ndarray
    peak: np.ndarray
    peak_time: np.ndarray
    energy: np.ndarray


def newmark(M, C, K, load, dt: float, n_steps: int, *, beta: float = 0.25, gamma: float = 0.5,
            record=None) -> TransientResult:
    """Newmark integration of M ü + C u̇ + K u = p(t) from rest.

    M, C, K (nf, nf) (dense or sparse); load: (nf,) a step load applied at t = 0⁺ (constant), or a callable
    p(t) -> (nf,); dt [s]; record: indices of the DoFs whose history is kept (default all)."""
    M, C, K = (sp.csc_matrix(A) for A in (M, C, K))
    nf = K.shape[0]
    p = (lambda t: load) if not callable(load) else load
    a1 = 1.0 / (beta * dt * dt)
    a2 = gamma / (beta * dt)
    Keff = (K + a2 * C + a1 * M).tocsc()
    lu = spla.splu(Keff)
    u = np.zeros(nf)
    v = np.zeros(nf)
    p0 = np.asarray(p(0.0), float)
    # a step load acts from t = 0⁺: the initial acceleration solves M a = p - C v - K u (massless DoFs: 0)
    md = M.diagonal()
    a = np.zeros(nf)
    massed = md > 0
    if np.any(massed):
        Mm = M[massed][:, massed].tocsc()
        a[massed] = spla.spsolve(Mm, p0[massed]) if Mm.shape[0] > 1 else p0[massed] / Mm.toarray().ravel()
    rec = np.arange(nf) if record is None else np.asarray(record, int)
    hist = np.zeros((rec.size, n_steps + 1))
    peak = np.zeros(nf)
    peak_t = np.zeros(nf)
    energy = np.zeros(n_steps + 1)
    for k in range(1, n_steps + 1):            # a time loop (vectorised over the DoFs)
        t = k * dt
        rhs = (np.asarray(p(t), float) + M @ (a1 * u + v / (beta * dt) + (0.5 / beta - 1.0) * a)
               + C @ (a2 * u + (gamma / beta - 1.0) * v + dt * (0.5 * gamma / beta - 1.0) * a))
        un = lu.solve(rhs)
        an = a1 * (un - u) - v / (beta * dt) - (0.5 / beta - 1.0) * a
        vn = v + dt * ((1.0 - gamma) * a + gamma * an)
        u, v, a = un, vn, an
        hist[:, k] = u[rec]
        au = np.abs(u)
        grow = au > peak
        peak[grow] = au[grow]
        peak_t[grow] = t
        energy[k] = 0.5 * (u @ (K @ u) + v @ (M @ v))
    return TransientResult(np.arange(n_steps + 1) * dt, hist, peak, peak_t, energy)


@dataclass
class CableLossResult:
    """Linear sudden loss of one cable element.

    static (6, n) [m, rad] u_s = K⁻¹ Δp; dynamic_peak (6, n) max |u(t)| per DoF; amplification: dynamic peak
    translation over static peak translation [-] (the dynamic amplification factor, DAF); amplified_static
    (6, n): ``factor`` x static (the code-style static estimate); peak_node, peak_dof of the largest dynamic
    translation; min_tension [N] the lowest tension any other cable reaches (< 0: it would go slack: the linear
    response is no longer valid); periods (k,) [s] of the lowest modes of the damaged structure; transient:
    the TransientResult."""

    static: np.ndarray
    dynamic_peak: np.ndarray
    amplification: float
    amplified_static: np.ndarray
    peak_node: int
    peak_dof: int
    min_tension: float
    periods: np.ndarray
    transient: TransientResult


def cable_loss_response(model, x, frames, group: str, element: int, *, line_mass=None, nodal_mass=None,
                        lumping: str = "consistent", damping_ratio: float = 0.01, duration: float | None = None,
                        dt: float | None = None, factor: float = 2.0) -> CableLossResult:
    """Sudden loss of cable ``element`` of group ``group`` at the equilibrium state (x, frames) (module
    docstring). duration [s] (default 5 periods of the damaged structure's first mode), dt [s] (default
    1/100 of its period, for Newmark's O((ω Δt)²) period error of 4e-4); Rayleigh damping ζ at its first
    and second circular frequencies. Raises DesignError (key ``cable_loss.cable``) for an unknown cable."""
    g = next((g for g in model.groups if g.name == group), None)
    if not isinstance(g, Cable):
        raise DesignError(f"no cable group named {group!r}", key="cable_loss.cable")
    if not (0 <= int(element) < g.n_elements):
        raise DesignError(f"cable {group!r} has elements 0..{g.n_elements - 1}, not {element}", key="cable_loss.cable")
    xa, xb, Ra, Rb = model.element_states(x, frames, g)
    fe = g.end_forces(xa, xb)[:, int(element)]                  # (12,) the released pull on its two nodes
    n = model.n_nodes
    dp = np.zeros((6, n))
    a, b = g.nodes[:, int(element)]
    dp[:, a] += fe[:6]
    dp[:, b] += fe[6:]
    keep = np.ones(g.n_elements, bool)
    keep[int(element)] = False
    keep &= ~g.is_slack(xa, xb)
    groups = tuple(_TautOnly(g, keep) if gg is g else gg for gg in model.groups)
    damaged = model.with_groups(groups)
    K, _ = stiffness_matrix(damaged, x, frames, drop_slack=True)
    M = mass_matrix(damaged, x, frames, line_mass=line_mass, nodal_mass=nodal_mass, lumping=lumping)
    f = free_index(model)
    p = dp.T.ravel()[f]
    try:
        us = spla.spsolve(K.tocsc(), p)
    except RuntimeError as exc:
        raise DesignError(f"the structure without cable {group}[{element}] is a mechanism ({exc})",
                          key="cable_loss.cable") from exc
    modes = modal_analysis(damaged, x, frames, n_modes=2, line_mass=line_mass, nodal_mass=nodal_mass,
                           lumping=lumping)
    scale = float(np.abs(modal_analysis(model, x, frames, n_modes=1, line_mass=line_mass, nodal_mass=nodal_mass,
                                        lumping=lumping).omega2[0]))
    if not modes.omega2[0] > MECHANISM_FRACTION * scale:
        raise DesignError(f"without cable {group}[{element}] the structure is a mechanism or unstable (lowest "
                          f"ω² = {modes.omega2[0]:.3g} vs {scale:.3g} rad²/s² intact): no linear response",
                          key="cable_loss.cable")
    w = np.sqrt(modes.omega2)
    T1 = 2 * np.pi / w[0]
    dt = T1 / 100.0 if dt is None else float(dt)
    duration = 5.0 * T1 if duration is None else float(duration)
    C = rayleigh_damping(M, K, damping_ratio, w[0], w[1])
    tr = newmark(M, C, K, p, dt, int(np.ceil(duration / dt)))
    static = expand_mode(model, us)
    dyn = expand_mode(model, tr.peak)
    trans = np.abs(dyn[:3])
    k = int(np.argmax(trans))
    dof, node = divmod(k, n)
    amp = float(trans.max() / np.abs(static[:3]).max()) if np.abs(static[:3]).max() > 0 else float("nan")
    # the lowest tension of the other cables along the response (their tension + k_a Δ(length), linearised)
    min_t = np.inf
    hist = tr.u                                                      # (nf, steps + 1)
    full = np.zeros((6 * n, hist.shape[1]))
    full[f] = hist
    U = full.reshape(n, 6, -1)[:, :3]                                # (n, 3, steps + 1)
    for gg in model.groups:
        if not isinstance(gg, Cable):
            continue
        sa, sb, _, _ = model.element_states(x, frames, gg)
        N0 = gg.axial_force(sa, sb)
        L0 = np.where(gg.force_mode, np.nan, gg.rest_length)
        ka = np.where(np.isfinite(L0), gg.EA / np.where(np.isfinite(L0), L0, 1.0), 0.0)
        d = sb - sa
        e = d / np.linalg.norm(d, axis=0)
        dl = np.einsum("in,nit->nt", e, U[gg.nodes[1]] - U[gg.nodes[0]])      # (m, steps + 1)
        N = N0[:, None] + ka[:, None] * dl
        alive = np.ones(gg.n_elements, bool) if gg is not g else keep
        alive &= N0 > 0
        if np.any(alive):
            min_t = min(min_t, float(N[alive].min()))
    return CableLossResult(static, dyn, amp, factor * static, node, dof, min_t, 2 * np.pi / w, tr)
