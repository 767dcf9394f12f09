"""Tied-arch shapes from closed-form elastica segments (thesis ch. 4, sections 4.3-4.5).

Between deviators the activated rod is a segment of an inflexional elastica whose line of
thrust is the axis of the corresponding cable segment (section 4.1).  With ``n`` elastica
sections (``n - 1`` deviators) the self-stress state follows from the force polygon
(eqs. 65, 70-71), tangent compatibility (eq. 72) and moment equilibrium (eq. 68).

Entry points
------------
* :func:`generate_arch` -- one call for every method: a full :class:`ArchParameters`
  (direct method, section 4.4 steps 1-9) or an :class:`ArchProblem` (symmetric variants,
  perpendicular deviators, constrained problems of section 4.5 solved as root finding).
  Returns an :class:`ArchDesign` (segment data + sampled geometry and section forces).
* :func:`scale_design` -- the scaling of section 4.4 (by critical length or span, and by
  EI or T0).

Conventions (chosen so that the thesis's Tables 12-21 are reproduced; see README)
-------------------------------------------------------------------------------
* Global frame: x from the first rod end A towards the last rod end B, y up; after
  generation the structure is rotated so that the chord A-B is the x-axis (A at the origin).
  The arch lies above its cables.
* Node angles ``theta_prev[j] = theta^{i-1}_i`` and ``theta_next[j] = theta^i_i``
  (node ``i = j + 1``) are measured from the direction of the cable to the rod tangent,
  counter-clockwise positive.  Along an arch section they *decrease*.  In Love's
  variables (eq. 51, whose ``theta`` is clockwise) this is ``theta_Love = -theta``.
* Cable ``i`` has the direction angle ``gamma_i = gamma_{i-1} - phi_i``, so that tangent
  continuity ``gamma_{i-1} + theta^{i-1}_i = gamma_i + theta^i_i`` is eq. 72.
* Every node lies on the arch side of both its cable lines: ``omega`` takes the principal
  branch ``omega = -asin(sin(theta/2)/k)`` (``cos omega >= 0``).  Eq. 68 only fixes ``k_i^2``;
  this choice makes the *signed* moments ``M = -2 sqrt(T EI) k cos(omega)`` of both sides
  equal (moment continuity, eq. 66).  The other branch (``cos omega < 0`` on both sides) is
  also moment-continuous but puts the node below both cables; it is not generated.
* Sense reversal (step 4): a section must have ``theta^i_i > theta^i_{i+1}``; otherwise its
  end ``omega`` would precede its start.  The thesis adds 2 pi; here ``sense_reversal="wrap"``
  adds ``2 pi`` to the end ``omega`` (the section then runs over one more full wave) and
  ``"error"`` rejects the configuration.
* ``alpha_i`` is the angle (counter-clockwise) from the direction of cable ``i-1`` to the
  deviator axis.  ``Q_i`` is the thesis's signed deviator force (eq. 71b):
  ``T^{i-1} d_{i-1} - T^i d_i = Q_i u(alpha_i)`` is the force the deviator applies to the
  cable node.  The physical axial force (tension positive) is reported separately.
* Section forces: ``N`` tension positive, ``V`` with the normal = tangent turned +90 deg,
  ``M = EI kappa`` with ``kappa`` the counter-clockwise curvature (an arch has ``M < 0``).

Units: any consistent set (SI when scaled).  The customary non-dimensional setting is
``T0 = 1``, ``EI_i = 1/pi^2`` so that ``lc_0 = 1``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Sequence

import numpy as np
from scipy import optimize

from bendact_cli.errors import ConvergenceError, DesignError
from bendact_cli.mechanics import elastica as el

__all__ = [
    "ArchParameters",
    "ArchProblem",
    "ArchDesign",
    "SelfStress",
    "Scale",
    "force_polygon",
    "solve_self_stress",
    "expand_symmetric",
    "generate_arch",
    "scale_design",
    "independent_counts",
    "CONSTRAINT_KINDS",
    "design_to_document",
    "variable_status",
    "check_geometry",
    "GeometryReport",
    "GeometryDefect",
    "rod_polyline",
]

_SIN_BETA_TOL = 1e-12
_MIN_SECTION_OMEGA = 1e-12


# ----------------------------------------------------------------------------------------------
# Data types
# ----------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ArchParameters:
    """The 4n - 1 prescribed values of the direct method (Table 11), full length.

    phi, alpha, theta_prev: (n-1,) [rad] per intermediate node i = 1..n-1 (index i-1);
    k0 [-] elastica parameter of section 0 (``sin(theta0/2)``, theta0 = rod-cable angle at A);
    EI: (n,) flexural stiffness per section [N m^2]; T0 [N] force in cable 0.
    """

    phi: np.ndarray
    alpha: np.ndarray
    theta_prev: np.ndarray
    k0: float
    EI: np.ndarray
    T0: float = 1.0
    sense_reversal: str = "wrap"

    def __post_init__(self):
        for name in ("phi", "alpha", "theta_prev", "EI"):
            object.__setattr__(self, name, np.atleast_1d(np.asarray(getattr(self, name), dtype=float)))
        object.__setattr__(self, "k0", float(self.k0))
        object.__setattr__(self, "T0", float(self.T0))

    @property
    def n_sections(self) -> int:
        return len(self.EI)


@dataclass(frozen=True)
class SelfStress:
    """Steps 1-7 of the direct method (all per section (n,) or per node (n-1,)).

    T (n,) cable / elastica compressive force; Q (n-1,) signed deviator force (eq. 71b);
    beta (n-1,) [rad] (eq. 65); theta_next (n-1,) theta^i_i [rad] (eq. 72); k (n,);
    critical_length (n,) lc_i = pi sqrt(EI_i/T_i); omega_start, omega_end (n,) Love's
    variable at both ends of every section; wrapped (n,) bool: sense reversal added 2 pi.
    """

    T: np.ndarray
    Q: np.ndarray
    beta: np.ndarray
    theta_next: np.ndarray
    k: np.ndarray
    critical_length: np.ndarray
    omega_start: np.ndarray
    omega_end: np.ndarray
    wrapped: np.ndarray


@dataclass(frozen=True)
class Scale:
    """Scaling of section 4.4: ``length_by`` in {None, "critical_length", "span"} with
    ``length`` [m]; ``force_by`` in {None, "EI", "T0"} with ``force_value`` [N m^2 or N]."""

    length_by: str | None = None
    length: float | None = None
    force_by: str | None = None
    force_value: float | None = None

    def __post_init__(self):
        if self.length_by not in (None, "critical_length", "span"):
            raise DesignError(f"unknown length scale {self.length_by!r}; allowed: critical_length, span",
                              key="scale")
        if self.force_by not in (None, "EI", "T0"):
            raise DesignError(f"unknown force scale {self.force_by!r}; allowed: EI, T0", key="scale")
        if self.length_by is not None and not (self.length and self.length > 0):
            raise DesignError("the scale length must be > 0", key=f"scale.{self.length_by}")
        if self.force_by is not None and not (self.force_value and self.force_value > 0):
            raise DesignError("the scale value must be > 0", key=f"scale.{self.force_by}")


CONSTRAINT_KINDS = {
    "perpendicular_deviators": "eq. 73: theta^{i-1}_i = pi/2 + alpha_i at every node (alpha is computed)",
    "equal_stiffness": "EI_i = EI_0 for every section (EI is computed from EI_0)",
    "equal_section_lengths": "s_i = s_0 for every section (eqs. 80-82)",
    "equal_projected_spacing": "equal spacing of rod joints projected on the chord (eq. 86)",
    "rise_to_span": "rise / span of the rod = value",
    "span": "span [m after scaling] = value",
    "rise": "rise [m after scaling] = value",
}
_IMPLICIT = ("equal_section_lengths", "equal_projected_spacing", "rise_to_span", "span", "rise")


@dataclass(frozen=True)
class ArchProblem:
    """A (possibly symmetric, possibly constrained) tied-arch problem.

    ``symmetry`` in {"none", "even", "odd"}: with symmetry only the independent values are
    given (Tables 14 and 17): phi (n/2 | (n-1)/2), alpha (n/2 - 1 | (n-1)/2),
    theta_prev (n/2 - 1 | (n-1)/2), EI (n/2 | (n+1)/2); the rest follows from eqs. 74-76.
    Without symmetry the lengths are those of :class:`ArchParameters`.

    ``values`` maps "phi", "alpha", "theta_prev", "EI" to float arrays and "k0", "T0" to
    floats; NaN marks an unknown.  ``alpha`` may be None with the constraint
    ``perpendicular_deviators``; ``EI`` may hold only EI_0 with ``equal_stiffness``.
    ``constraints``: list of (kind, value-or-None).  ``guesses`` / ``brackets``: per unknown
    name (e.g. "theta_prev[0]") an initial value / a (lo, hi) search interval.
    ``length_factor``: physical length per model length, used by the ``span`` / ``rise``
    constraints; or ``scale_critical_length`` [m]: the physical lc_0 (the factor is then
    ``scale_critical_length / lc_0`` of the current iterate, so EI_0 or T0 may be unknown).
    """

    n_sections: int
    symmetry: str = "none"
    values: dict = field(default_factory=dict)
    constraints: tuple = ()
    guesses: dict = field(default_factory=dict)
    brackets: dict = field(default_factory=dict)
    sense_reversal: str = "wrap"
    length_factor: float = 1.0
    scale_critical_length: float | None = None
    xtol: float = 1e-14


@dataclass(frozen=True)
class ArchDesign:
    """A generated tied arch (result of :func:`generate_arch`).

    Per section (n,): T [N], k [-], EI [N m^2], critical_length [m], omega_start, omega_end [-],
    section_length [m], cable_angle [rad] (direction of cable i, counter-clockwise from x),
    wrapped (bool).  Per node (n-1,): phi, alpha, beta, theta_prev, theta_next [rad], Q [N]
    (signed, eq. 71b), deviator_length [m], deviator_force [N] (axial, tension positive),
    moment_left / moment_right [N m] (M at the node from sections i-1 and i).
    rod_nodes (2, n+1): A, R_1..R_{n-1}, B [m]; cable_nodes (2, n+1): A, C_1..C_{n-1}, B [m].
    Samples (n_pts,) along the rod: section (int), s, x, y [m], theta [rad] (tangent angle,
    counter-clockwise from x), kappa [1/m], N, V [N], M [N m], omega [-]; every section is
    sampled with ``points_per_segment`` points including both ends (joints appear twice:
    N and V jump there).  Scalars: span, rise, rise_to_span, rod_length, cable_sag [m].
    ``length_scale``, ``force_scale``: factors applied by :func:`scale_design` (1 if unscaled).
    ``success``, ``status`` (0 ok), ``message``; ``solver``: root-finding report (constrained).
    """

    params: ArchParameters
    T: np.ndarray
    Q: np.ndarray
    phi: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    theta_prev: np.ndarray
    theta_next: np.ndarray
    k: np.ndarray
    EI: np.ndarray
    critical_length: np.ndarray
    omega_start: np.ndarray
    omega_end: np.ndarray
    wrapped: np.ndarray
    section_length: np.ndarray
    cable_angle: np.ndarray
    rod_nodes: np.ndarray
    cable_nodes: np.ndarray
    deviator_length: np.ndarray
    deviator_force: np.ndarray
    moment_left: np.ndarray
    moment_right: np.ndarray
    samples: dict
    span: float
    rise: float
    rise_to_span: float
    rod_length: float
    cable_sag: float
    length_scale: float = 1.0
    force_scale: float = 1.0
    success: bool = True
    status: int = 0
    message: str = "direct solution"
    solver: dict = field(default_factory=dict)
    problem: ArchProblem | None = None
    warnings: tuple = ()

    @property
    def n_sections(self) -> int:
        return len(self.T)

    @property
    def T0(self) -> float:
        return float(self.T[0])


# ----------------------------------------------------------------------------------------------
# Steps 1-7: force polygon, compatibility, moment equilibrium
# ----------------------------------------------------------------------------------------------

def force_polygon(phi, alpha, T0=1.0):
    """Steps 1-3: ``beta = pi - alpha - phi`` (eq. 65), ``T^i = T^{i-1} sin(alpha_i)/sin(beta_i)``
    (eq. 71a) and ``Q_i = T^{i-1} sin(phi_i)/sin(beta_i)`` (eq. 71b).

    phi, alpha: (n-1,) [rad]; T0 [N].  Returns T (n,), Q (n-1,), beta (n-1,).
    Raises DesignError for sin(beta) = 0, phi = 0 (parallel cables) or a non-positive T.
    """
    phi = np.atleast_1d(np.asarray(phi, dtype=float))
    alpha = np.atleast_1d(np.asarray(alpha, dtype=float))
    if T0 <= 0 or not math.isfinite(T0):
        raise DesignError(f"must be > 0 (got {T0:g})", key="T0")
    beta = np.pi - alpha - phi
    sb = np.sin(beta)
    for j in range(len(phi)):
        if abs(math.sin(phi[j])) < _SIN_BETA_TOL:
            raise DesignError("sin(phi) = 0: consecutive cables are parallel, there is no cable node",
                              key=f"phi[{j}]")
        if abs(sb[j]) < _SIN_BETA_TOL:
            raise DesignError(f"sin(beta) = 0 at node {j + 1} (beta = pi - alpha - phi = "
                              f"{np.degrees(beta[j]):.6g} deg): the deviator is parallel to cable "
                              f"{j + 1}, the force polygon does not close", key=f"alpha[{j}]")
    ratio = np.sin(alpha) / sb
    T = T0 * np.concatenate([[1.0], np.cumprod(ratio)])
    for j in range(len(phi)):
        if not T[j + 1] > 0:
            raise DesignError(f"gives a non-positive cable force T^{j + 1} = {T[j + 1]:.6g} "
                              f"(sin(alpha) and sin(beta) of opposite sign): a cable cannot push",
                              key=f"alpha[{j}]")
    Q = T[:-1] * np.sin(phi) / sb
    return T, Q, beta


def solve_self_stress(params: ArchParameters) -> SelfStress:
    """Steps 1-7 of section 4.4 for a full :class:`ArchParameters` (any n >= 2)."""
    n = params.n_sections
    if n < 2:
        raise DesignError(f"need at least 2 elastica sections (got {n})", key="n_sections")
    for name, size in (("phi", n - 1), ("alpha", n - 1), ("theta_prev", n - 1)):
        arr = getattr(params, name)
        if arr.shape != (size,):
            raise DesignError(f"expected {size} values (one per intermediate node), got {arr.size}",
                              key=name)
        if not np.all(np.isfinite(arr)):
            raise DesignError("all values must be finite", key=name)
    EI = params.EI
    for i, v in enumerate(EI):
        if not (v > 0 and math.isfinite(v)):
            raise DesignError(f"flexural stiffness must be > 0 (got {v:g})", key=f"EI[{i}]")
    if not (0.0 < params.k0 < 1.0):
        raise DesignError(f"elastica parameter must be in (0, 1) (got {params.k0:g}); "
                          "k0 = sin(theta0/2) with 0 < theta0 < 180 deg", key="k0")
    if params.sense_reversal not in ("wrap", "error"):
        raise DesignError("allowed: wrap, error", key="sense_reversal")

    T, Q, beta = force_polygon(params.phi, params.alpha, params.T0)
    theta_prev = params.theta_prev
    theta_next = theta_prev + params.phi                                   # eq. 72
    k = np.empty(n)
    k[0] = params.k0
    s2 = lambda a: np.sin(a / 2.0) ** 2  # noqa: E731
    for i in range(1, n):                                                   # eq. 68, node i
        j = i - 1
        if s2(theta_prev[j]) > k[i - 1] ** 2 * (1 + 1e-12):
            raise DesignError(
                f"no real elastica: |sin(theta/2)| = {abs(math.sin(theta_prev[j] / 2)):.6g} exceeds "
                f"k{i - 1} = {k[i - 1]:.6g} at the end of section {i - 1} (|theta| must stay below the "
                f"inflexion angle {np.degrees(el.inflexion_angle(k[i - 1])):.6g} deg)",
                key=f"theta_prev[{j}]")
        ratio = (T[i - 1] * EI[i - 1]) / (T[i] * EI[i])
        k2 = s2(theta_next[j]) + ratio * (k[i - 1] ** 2 - s2(theta_prev[j]))
        if not k2 < 1.0:
            raise DesignError(f"moment equilibrium (eq. 68) gives k{i}^2 = {k2:.6g} >= 1: no "
                              f"inflexional elastica for section {i}", key=f"theta_prev[{j}]")
        k[i] = math.sqrt(max(k2, 0.0))
        if k[i] == 0.0:
            raise DesignError(f"section {i} is straight (k = 0)", key=f"theta_prev[{j}]")
    lc = el.critical_length(EI, T)
    om_start = np.empty(n)
    om_end = np.empty(n)
    om_start[0] = -np.pi / 2
    om_end[-1] = np.pi / 2
    # Love's theta is clockwise: theta_Love = -theta (principal branch, cos(omega) >= 0)
    om_end[:-1] = el.omega_of_theta(-theta_prev, k[:-1], 0, key="theta_prev")
    om_start[1:] = el.omega_of_theta(-theta_next, k[1:], 0, key="theta_prev")
    wrapped = om_end <= om_start + _MIN_SECTION_OMEGA
    for i in np.flatnonzero(wrapped):
        key = f"theta_prev[{i}]" if i < n - 1 else f"theta_prev[{i - 1}]"
        if params.sense_reversal == "error" or (i == n - 1) or (i == 0):
            raise DesignError(
                f"sense reversal in section {i}: theta at its start must exceed theta at its end "
                f"(the rod would have to run backwards along its elastica)", key=key)
    om_end = np.where(wrapped, om_end + 2 * np.pi, om_end)
    return SelfStress(T=T, Q=Q, beta=beta, theta_next=theta_next, k=k, critical_length=lc,
                      omega_start=om_start, omega_end=om_end, wrapped=wrapped)


# ----------------------------------------------------------------------------------------------
# Steps 8-9: placement, cables, deviators
# ----------------------------------------------------------------------------------------------

def _rot(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s], [s, c]])


def _build_design(params: ArchParameters, ss: SelfStress, points_per_segment: int) -> ArchDesign:
    n = params.n_sections
    T, k, EI, lc = ss.T, ss.k, params.EI, ss.critical_length
    gamma = np.concatenate([[0.0], -np.cumsum(params.phi)])            # cable directions
    m = int(points_per_segment)
    if m < 2:
        raise DesignError("must be >= 2", key="output.points_per_segment")
    # local coordinates at both section ends and the samples, (n, m)
    lengths = el.arc_length(ss.omega_end, k, lc) - el.arc_length(ss.omega_start, k, lc)
    frac = np.linspace(0.0, 1.0, m)
    s_loc = (el.arc_length(ss.omega_start, k, lc)[:, None] + lengths[:, None] * frac[None, :])
    om = el.omega_of_arc_length(s_loc, k[:, None], lc[:, None])
    om[:, 0], om[:, -1] = ss.omega_start, ss.omega_end
    xl, yl = el.coordinates(om, k[:, None], lc[:, None])
    # placement: rotate each section by gamma_i, chain the start points
    cg, sg = np.cos(gamma)[:, None], np.sin(gamma)[:, None]
    dx = xl - xl[:, :1]
    dy = yl - yl[:, :1]
    gx = cg * dx - sg * dy
    gy = sg * dx + cg * dy
    end = np.stack([gx[:, -1], gy[:, -1]])                              # (2, n) section chords
    starts = np.concatenate([np.zeros((2, 1)), np.cumsum(end, axis=1)], axis=1)   # (2, n+1)
    px = gx + starts[0, :-1, None]
    py = gy + starts[1, :-1, None]
    # cable lines: origin = local inflexion origin of section i, direction gamma_i
    ox = starts[0, :-1] - (np.cos(gamma) * xl[:, 0] - np.sin(gamma) * yl[:, 0])
    oy = starts[1, :-1] - (np.sin(gamma) * xl[:, 0] + np.cos(gamma) * yl[:, 0])
    d = np.stack([np.cos(gamma), np.sin(gamma)])                        # (2, n)
    # intersections of cable lines i-1 and i: O_{i-1} + a d_{i-1} = O_i + b d_i
    a11, a12 = d[0, :-1], -d[0, 1:]
    a21, a22 = d[1, :-1], -d[1, 1:]
    r1, r2 = ox[1:] - ox[:-1], oy[1:] - oy[:-1]
    det = a11 * a22 - a12 * a21                                          # = -sin(phi) != 0
    a = (r1 * a22 - a12 * r2) / det
    cx = ox[:-1] + a * d[0, :-1]
    cy = oy[:-1] + a * d[1, :-1]
    rod_nodes = starts
    cable_nodes = np.concatenate([starts[:, :1], np.stack([cx, cy]), starts[:, -1:]], axis=1)
    # rotate so that the chord A-B is the x-axis
    chord = rod_nodes[:, -1] - rod_nodes[:, 0]
    span = float(np.hypot(*chord))
    if not span > 1e-12 * float(np.sum(lengths)):
        raise DesignError("the two rod ends coincide (zero span)", key="theta_prev")
    rot = -math.atan2(chord[1], chord[0])
    R = _rot(rot)
    rod_nodes = R @ rod_nodes
    cable_nodes = R @ cable_nodes
    X = R[0, 0] * px + R[0, 1] * py
    Y = R[1, 0] * px + R[1, 1] * py
    gamma = gamma + rot
    d = np.stack([np.cos(gamma), np.sin(gamma)])
    # section forces along the rod
    N, V, M = el.section_forces(om, k[:, None], T[:, None], lc[:, None])
    kappa = M / EI[:, None]
    theta_love = el.theta_of_omega(om, k[:, None])
    tangent = gamma[:, None] - theta_love
    s_glob = np.concatenate([[0.0], np.cumsum(lengths)])[:-1, None] + lengths[:, None] * frac
    samples = {
        "section": np.repeat(np.arange(n), m),
        "s": s_glob.ravel(), "x": X.ravel(), "y": Y.ravel(), "theta": tangent.ravel(),
        "kappa": kappa.ravel(), "N": N.ravel(), "V": V.ravel(), "M": M.ravel(), "omega": om.ravel(),
    }
    # deviators: rod node R_i -> cable node C_i; force on the cable node D = T^{i-1} d_{i-1} - T^i d_i
    R_i = rod_nodes[:, 1:-1]
    C_i = cable_nodes[:, 1:-1]
    vec = C_i - R_i
    dev_len = np.hypot(vec[0], vec[1])
    D = T[:-1] * d[:, :-1] - T[1:] * d[:, 1:]
    with np.errstate(invalid="ignore", divide="ignore"):
        unit = np.where(dev_len > 0, vec / np.where(dev_len > 0, dev_len, 1.0), 0.0)
    dev_force = -np.sum(D * unit, axis=0)          # pushes the cable node away -> compression < 0
    moment_left = M[:-1, -1]
    moment_right = M[1:, 0]
    rise = _exact_rise(k, lc, ss.omega_start, ss.omega_end, gamma, rod_nodes, float(np.max(Y)))
    sag = float(max(0.0, -np.min(cable_nodes[1])))
    return ArchDesign(
        params=params, T=T, Q=ss.Q, phi=params.phi.copy(), alpha=params.alpha.copy(), beta=ss.beta,
        theta_prev=params.theta_prev.copy(), theta_next=ss.theta_next, k=k, EI=EI.copy(),
        critical_length=lc, omega_start=ss.omega_start, omega_end=ss.omega_end, wrapped=ss.wrapped,
        section_length=lengths, cable_angle=gamma, rod_nodes=rod_nodes, cable_nodes=cable_nodes,
        deviator_length=dev_len, deviator_force=dev_force, moment_left=moment_left,
        moment_right=moment_right, samples=samples, span=span, rise=rise, rise_to_span=rise / span,
        rod_length=float(np.sum(lengths)), cable_sag=sag,
    )


def _exact_rise(k, lc, om_start, om_end, gamma, rod_nodes, sampled_max):
    """Highest point of the rod above the chord, exact: in every section the candidates are its
    ends and the points where the tangent is parallel to the chord, ``theta_Love(omega) = gamma``."""
    best = max(sampled_max, float(np.max(rod_nodes[1])))
    for i in range(len(k)):
        # tangent angle gamma - theta_Love = 0 (mod 2 pi)  <=>  sin(omega) = sin(gamma/2) / k
        g = math.remainder(gamma[i], 2 * np.pi)
        r = math.sin(g / 2) / k[i]
        if abs(r) > 1:
            continue
        a = math.asin(r)
        j0 = math.floor((om_start[i] - np.pi) / (2 * np.pi))
        j1 = math.ceil((om_end[i] + np.pi) / (2 * np.pi))
        cands = [w for j in range(j0, j1 + 1) for w in (a + 2 * np.pi * j, np.pi - a + 2 * np.pi * j)
                 if om_start[i] <= w <= om_end[i]]
        if not cands:
            continue
        w = np.array(cands)
        xl, yl = el.coordinates(np.concatenate([[om_start[i]], w]), k[i], lc[i])
        c, sn = math.cos(gamma[i]), math.sin(gamma[i])
        y = rod_nodes[1, i] + sn * (xl[1:] - xl[0]) + c * (yl[1:] - yl[0])
        best = max(best, float(np.max(y)))
    return best


def _direct(params: ArchParameters, points_per_segment: int = 101) -> ArchDesign:
    return _build_design(params, solve_self_stress(params), points_per_segment)


# Physical ranges of the angles (thesis section 4.3.1 definitions; see README "Angle ranges").
# phi, theta^{i-1}_i, theta^i_i: angles between two directions met at a node, (-pi, pi) (an inflexional
# elastica even has |theta| < its theta0 < pi).  The formulas see theta only through sin(theta/2), so a
# theta outside (-pi, pi) is either theta + 4 pi m (the identical design) or theta + 2 pi (2 m + 1): the
# other sign of sin(theta/2) on both sides of the node, i.e. a rod whose drawn tangent jumps at the joint.
# alpha is a direction (only sin(alpha), sin(beta) enter): any value in (-2 pi, 2 pi) as given (the
# thesis's Table 12 prints 275 deg = -85 deg); a solved alpha is reported in (-pi, pi].
ANGLE_RANGES = {"phi": (-math.pi, math.pi), "theta_prev": (-math.pi, math.pi),
                "theta_next": (-math.pi, math.pi), "alpha": (-2 * math.pi, 2 * math.pi)}


def angle_range_error(params: ArchParameters) -> tuple[str, str] | None:
    """(key, one-line reason) of the first angle of ``params`` outside :data:`ANGLE_RANGES`
    (open intervals), or None.  theta_next = theta_prev + phi (eq. 72) is named by theta_prev[j]."""
    for name in ("phi", "alpha", "theta_prev", "theta_next"):
        if name == "theta_next" and params.theta_prev.shape != params.phi.shape:
            continue                            # wrong counts: solve_self_stress names the key
        arr = params.theta_prev + params.phi if name == "theta_next" else getattr(params, name)
        lo, hi = ANGLE_RANGES[name]
        bad = np.flatnonzero(np.isfinite(arr) & ~((arr > lo) & (arr < hi)))   # NaN: named later
        if bad.size:
            j = int(bad[0])
            what = ("theta^i_i = theta_prev + phi (eq. 72)" if name == "theta_next" else name)
            key = f"theta_prev[{j}]" if name == "theta_next" else f"{name}[{j}]"
            return key, (f"{what} at node {j + 1} = {math.degrees(arr[j]):.6g} deg lies outside its physical "
                         f"range ({math.degrees(lo):g}, {math.degrees(hi):g}) deg")
    return None


def _check_angle_ranges(params: ArchParameters) -> None:
    err = angle_range_error(params)
    if err is not None:
        raise DesignError(err[1], key=err[0])


def _reduce_angles(lay: "_Layout", z) -> np.ndarray:
    """The unknowns z with every angle reduced to the equivalent giving the identical design:
    alpha by 2 pi into (-pi, pi], phi and theta_prev by 4 pi into [-2 pi, 2 pi] (sin(theta/2) has period
    4 pi; a 2 pi shift is another design and is left for the range check to set aside)."""
    z = np.array(z, dtype=float)
    for j, (name, _) in enumerate(lay.unknowns):
        if name == "alpha":
            z[j] = math.remainder(z[j], 2 * math.pi)
            if z[j] == -math.pi:
                z[j] = math.pi
        elif name in ("phi", "theta_prev"):
            z[j] = math.remainder(z[j], 4 * math.pi)
    return z


# ----------------------------------------------------------------------------------------------
# The drawn geometry: every result is checked (cable sense, equilibrium, crossings, arch over cables)
# ----------------------------------------------------------------------------------------------

GEOMETRY_EQUILIBRIUM_TOL = 1e-8     # nodal residual of the drawn polygon / T0
_GEOMETRY_LENGTH_TOL = 1e-9         # lengths relative to span + rod length
_CHECK_POINTS_PER_PI = 64           # rod samples per pi of Love's omega (independent of the output)
_CONTACT_LENGTH = 1e-6              # a deviator shorter than this (relative) is a rod-cable contact
_KINK_TOL = 1e-9                    # tangent jump at a joint [rad] (round-off ~1e-15)


@dataclass(frozen=True)
class GeometryDefect:
    """One reason why a drawn design cannot exist.

    ``kind`` in {"cable_sense", "deviator_length", "nodal_equilibrium", "rod_kink", "rod_cable_crossing",
    "rod_self_crossing", "deviator_crossing", "rod_below_cables"}; ``key`` names the entity
    (``cable[i]`` segment i from cable node i to i+1, ``section[i]`` of the rod, ``joint[i]`` /
    ``deviator[i]`` at node i = 1..n-1);
    ``message`` is the one-line explanation; ``point`` [x, y] where it happens (or None)."""

    kind: str
    key: str
    message: str
    point: tuple | None = None


@dataclass(frozen=True)
class GeometryReport:
    """Result of :func:`check_geometry`.

    ``defects``: tuple of :class:`GeometryDefect` (empty: the design can be built), in the order
    cable sense, deviator length, nodal equilibrium, rod kink, rod-cable, rod-rod, deviator crossings, rod
    over cables (the first one is the refusal message).
    ``warnings``: one-line notes on drawable but unusual designs (wrapped sections, a rod dipping
    below the chord).  ``cable_length`` (n,) [m]: signed length of each cable segment along its
    force direction (negative: it runs backwards).  ``nodal_residual`` (n-1,) [-]: |sum of the drawn
    cable and deviator forces| at each cable node / T0.  ``loop_area`` [m^2]: signed area of the
    loop rod A->B, cables B->A (negative: the rod lies above its cables)."""

    defects: tuple
    warnings: tuple
    cable_length: np.ndarray
    nodal_residual: np.ndarray
    loop_area: float

    @property
    def ok(self) -> bool:
        return not self.defects


def rod_polyline(design: ArchDesign, points_per_pi: int = _CHECK_POINTS_PER_PI):
    """The placed rod resampled from its closed form, uniformly in Love's omega.

    Every section gets the same number m of points, ``points_per_pi`` per pi of the widest
    section's omega range (at least 17), both ends included.  Returns x, y (n, m) [m]."""
    k, lc = design.k, design.critical_length
    om_s, om_e = design.omega_start, design.omega_end
    m = max(17, int(math.ceil(points_per_pi * float(np.max(om_e - om_s)) / np.pi)) + 1)
    om = om_s[:, None] + (om_e - om_s)[:, None] * np.linspace(0.0, 1.0, m)[None, :]
    xl, yl = el.coordinates(om, k[:, None], lc[:, None])
    dx, dy = xl - xl[:, :1], yl - yl[:, :1]
    c, s = np.cos(design.cable_angle)[:, None], np.sin(design.cable_angle)[:, None]
    x = design.rod_nodes[0, :-1, None] + c * dx - s * dy
    y = design.rod_nodes[1, :-1, None] + s * dx + c * dy
    # the joints exactly (the chained placement and this resampling differ by round-off only)
    x[:, -1], y[:, -1] = design.rod_nodes[0, 1:], design.rod_nodes[1, 1:]
    return x, y


def _segment_hits(p0, p1, q0, q1, eps=1e-12):
    """Intersections of segments p0-p1 with q0-q1 (touching counts), broadcast over trailing axes.

    p0, p1, q0, q1: (2, ...) mutually broadcastable.  Returns ``hit`` (...) bool and the
    intersection point ``xy`` (2, ...) (for collinear overlaps: a point of the overlap; NaN where
    there is no hit).  Only pairs whose bounding boxes overlap are intersected."""
    p0, p1, q0, q1 = (np.asarray(v, dtype=float) for v in (p0, p1, q0, q1))
    shape = np.broadcast_shapes(p0.shape, p1.shape, q0.shape, q1.shape)
    pad = eps * (1.0 + max(float(np.max(np.abs(v))) for v in (p0, p1, q0, q1)))
    box = np.all((np.minimum(p0, p1) <= np.maximum(q0, q1) + pad)
                 & (np.minimum(q0, q1) <= np.maximum(p0, p1) + pad), axis=0)
    box = np.broadcast_to(box, shape[1:])
    hit = np.zeros(shape[1:], dtype=bool)
    xy = np.full(shape, np.nan)
    if not np.any(box):
        return hit, xy
    P0, P1, Q0, Q1 = (np.broadcast_to(v, shape)[:, box] for v in (p0, p1, q0, q1))   # (2, candidates)
    r = P1 - P0
    s = Q1 - Q0
    w = Q0 - P0
    den = r[0] * s[1] - r[1] * s[0]
    tn = w[0] * s[1] - w[1] * s[0]
    un = w[0] * r[1] - w[1] * r[0]
    rr = r[0] ** 2 + r[1] ** 2
    ss = s[0] ** 2 + s[1] ** 2
    par = np.abs(den) <= 1e-13 * np.sqrt(rr * ss)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = np.where(par, 0.0, tn / np.where(par, 1.0, den))
        u = np.where(par, 0.0, un / np.where(par, 1.0, den))
        h = ~par & (t >= -eps) & (t <= 1 + eps) & (u >= -eps) & (u <= 1 + eps)
        # collinear segments: overlap of the projections of q on p
        col = par & (np.abs(tn) <= 1e-13 * np.sqrt(ss) * np.sqrt(w[0] ** 2 + w[1] ** 2 + rr)) & (rr > 0)
        rs = np.where(rr > 0, rr, 1.0)
        lo = np.maximum(np.minimum((w[0] * r[0] + w[1] * r[1]) / rs,
                                   ((Q1[0] - P0[0]) * r[0] + (Q1[1] - P0[1]) * r[1]) / rs), 0.0)
        hi = np.minimum(np.maximum((w[0] * r[0] + w[1] * r[1]) / rs,
                                   ((Q1[0] - P0[0]) * r[0] + (Q1[1] - P0[1]) * r[1]) / rs), 1.0)
        ovl = col & (lo <= hi + eps)
        t = np.where(ovl, lo, t)
    h |= ovl
    hit[box] = h
    pts = P0 + np.clip(t, 0.0, 1.0) * r
    xy[:, box] = np.where(h, pts, np.nan)
    return hit, xy


def _fmt_point(xy):
    return f"({xy[0]:.6g}, {xy[1]:.6g})"


def check_geometry(design: ArchDesign, points_per_pi: int = _CHECK_POINTS_PER_PI) -> GeometryReport:
    """Check that the drawn design can exist (pure; vectorised over all segment pairs).

    * cable sense: every cable segment i runs from cable node i to node i+1 in the direction
      of its force polygon's cable force, ``(C_{i+1} - C_i) . d_i >= 0``;
    * every deviator has a length (> 1e-6 of span + rod length; shorter: the rod touches the cable);
    * nodal equilibrium of the drawn polygon: at every cable node the cable forces along the
      drawn segments plus the deviator force along the drawn deviator sum to zero
      (< ``GEOMETRY_EQUILIBRIUM_TOL`` T0);
    * the drawn rod's tangent is continuous at every joint (< 1e-9 rad);
    * no crossings (touching counts): the rod (resampled from its closed form, ``points_per_pi``
      points per pi of omega) with the cable polyline away from the rod ends A and B; the rod with
      itself; deviators with each other and with the rod and the cables away from their own ends;
    * the rod lies above its cables: the loop rod A->B, cables B->A runs clockwise.

    Warnings (drawable, but worth a look): a wrapped section (thesis step 4, one more elastica
    wave, the rod crosses its line of thrust twice more) that stays clear of its cables; a rod that
    dips below the chord A-B.
    """
    n = design.n_sections
    T = design.T
    L = design.span + design.rod_length
    tol = _GEOMETRY_LENGTH_TOL * L
    cn, rn = design.cable_nodes, design.rod_nodes
    d = np.stack([np.cos(design.cable_angle), np.sin(design.cable_angle)])      # (2, n)
    defects: list[GeometryDefect] = []
    warns: list[str] = []

    # cable segments in their sense: signed length along the force polygon's direction
    seg = np.diff(cn, axis=1)                                                   # (2, n)
    seg_len = np.hypot(seg[0], seg[1])
    along = np.sum(seg * d, axis=0)
    # nodal equilibrium of the drawn polygon at the cable nodes 1..n-1
    with np.errstate(invalid="ignore", divide="ignore"):
        u_seg = np.where(seg_len > tol, seg / np.where(seg_len > tol, seg_len, 1.0), d)
        dev = rn[:, 1:-1] - cn[:, 1:-1]                                         # cable node -> rod node
        dev_len = np.hypot(dev[0], dev[1])
        u_dev = np.where(dev_len > tol, dev / np.where(dev_len > tol, dev_len, 1.0), 0.0)
    # cable i-1 pulls node i back towards node i-1, cable i pulls it on towards node i+1;
    # a deviator in tension (> 0) pulls the cable node towards the rod node
    # a deviator of zero length (rod node on the cable node: the rod itself takes the polygon's force
    # there) has no drawn direction; the crossing tests below judge that contact
    D = T[:-1] * d[:, :-1] - T[1:] * d[:, 1:]
    contact = dev_len <= _CONTACT_LENGTH * L
    dev_term = np.where(contact, D, design.deviator_force * u_dev)
    resid = -T[:-1] * u_seg[:, :-1] + T[1:] * u_seg[:, 1:] + dev_term
    nodal = np.hypot(resid[0], resid[1]) / design.T0 if n > 1 else np.zeros(0)
    for i in np.flatnonzero(along < -tol):
        own = [j for j in (i - 1, i) if 0 <= j < n - 1]        # its cable nodes C_i, C_{i+1} (not A, B)
        jw = max(own, key=lambda j: nodal[j]) if own else None
        worst = "" if jw is None else f" (the drawn cable leaves {nodal[jw]:.3g} T0 unbalanced at C{jw + 1})"
        defects.append(GeometryDefect(
            "cable_sense", f"cable[{i}]",
            f"cable segment {i} runs backwards: its end node {_node_name(i + 1, n, 'C')} lies "
            f"{-along[i]:.6g} behind its start node {_node_name(i, n, 'C')} along the direction of its "
            f"force in the force polygon{worst}",
            tuple(cn[:, i])))
    for j in np.flatnonzero(contact):
        defects.append(GeometryDefect(
            "deviator_length", f"deviator[{j + 1}]",
            f"deviator {j + 1} has (almost) no length ({dev_len[j]:.3g}): the rod touches its cable at "
            f"joint {j + 1}", tuple(cn[:, j + 1])))
    for j in np.flatnonzero(nodal > GEOMETRY_EQUILIBRIUM_TOL):
        defects.append(GeometryDefect(
            "nodal_equilibrium", f"joint[{j + 1}]",
            f"the drawn cable polygon is not in equilibrium at cable node C{j + 1}: the cable and "
            f"deviator forces along the drawn members leave {nodal[j]:.3g} T0 unbalanced",
            tuple(cn[:, j + 1])))
    # tangent continuity of the drawn rod at the joints (eq. 72 as drawn, from Love's omega at both
    # sides): node angles outside (-pi, pi) put sin(theta/2) on the other branch and the rod kinks
    tan_end = design.cable_angle[:-1] - el.theta_of_omega(design.omega_end[:-1], design.k[:-1])
    tan_start = design.cable_angle[1:] - el.theta_of_omega(design.omega_start[1:], design.k[1:])
    kink = np.abs(np.remainder(tan_start - tan_end + np.pi, 2 * np.pi) - np.pi)
    for j in np.flatnonzero(kink > _KINK_TOL):
        defects.append(GeometryDefect(
            "rod_kink", f"joint[{j + 1}]",
            f"the drawn rod kinks by {np.degrees(kink[j]):.6g} deg at joint {j + 1} (its tangent is not "
            "continuous: a node angle lies outside (-180, 180) deg)", tuple(rn[:, j + 1])))

    # the rod, resampled; as one polyline of n (m - 1) segments (section i: rows i)
    X, Y = rod_polyline(design, points_per_pi)
    m = X.shape[1]
    r0 = np.stack([X[:, :-1], Y[:, :-1]])                                       # (2, n, m-1)
    r1 = np.stack([X[:, 1:], Y[:, 1:]])
    R0 = r0.reshape(2, -1)
    R1 = r1.reshape(2, -1)
    rsec = np.repeat(np.arange(n), m - 1)
    ends = rn[:, [0, -1]]                                                        # A, B

    def near(xy, pts):
        """(...) bool: xy (2, ...) within tol of any of pts (2, p)."""
        dd = np.hypot(xy[0][..., None] - pts[0], xy[1][..., None] - pts[1])
        return np.any(dd <= tol, axis=-1)

    # rod with the cables (away from the shared ends A and B)
    hit, xy = _segment_hits(R0[:, :, None], R1[:, :, None], cn[:, None, :-1], cn[:, None, 1:])
    hit &= ~near(xy, ends)
    ha, hc = np.nonzero(hit)
    for i in np.unique(rsec[ha]):
        first = int(np.flatnonzero(rsec[ha] == i)[0])
        a, c = ha[first], hc[first]
        wrapped = (" (wrapped by the sense reversal of step 4: it runs over one more elastica wave; "
                   "sense_reversal: error refuses such sections)" if design.wrapped[i] else "")
        defects.append(GeometryDefect(
            "rod_cable_crossing", f"section[{i}]",
            f"section {i} of the rod{wrapped} crosses cable segment {int(c)} at {_fmt_point(xy[:, a, c])}: "
            "the arch must lie above its cables", tuple(xy[:, a, c])))

    # the rod with itself: section pairs whose bounding boxes overlap, non-adjacent segments
    lo_x, hi_x = X.min(axis=1), X.max(axis=1)
    lo_y, hi_y = Y.min(axis=1), Y.max(axis=1)
    I, J = np.nonzero(np.triu((lo_x[:, None] <= hi_x[None, :] + tol) & (lo_x[None, :] <= hi_x[:, None] + tol)
                              & (lo_y[:, None] <= hi_y[None, :] + tol) & (lo_y[None, :] <= hi_y[:, None] + tol)))
    if I.size:
        hit, xy = _segment_hits(r0[:, I, :, None], r1[:, I, :, None], r0[:, J, None, :], r1[:, J, None, :])
        ia = np.arange(m - 1)
        gap = (J - I)[:, None, None] * (m - 1) + ia[None, None, :] - ia[None, :, None]   # b - a in the polyline
        hit &= gap > 1
        for p, a, b in zip(*np.nonzero(hit)):
            i, j = int(I[p]), int(J[p])
            defects.append(GeometryDefect(
                "rod_self_crossing", f"section[{j}]",
                f"the rod crosses itself: section {j} crosses section {i} at {_fmt_point(xy[:, p, a, b])}",
                tuple(xy[:, p, a, b])))
            break

    # deviators R_j -> C_j (node j = 1..n-1)
    D0, D1 = rn[:, 1:-1], cn[:, 1:-1]
    if n > 2:
        hit, xy = _segment_hits(D0[:, :, None], D1[:, :, None], D0[:, None, :], D1[:, None, :])
        jj = np.arange(n - 1)
        at_both_cable_ends = (np.hypot(xy[0] - D1[0][:, None], xy[1] - D1[1][:, None]) <= tol) & \
                             (np.hypot(xy[0] - D1[0][None, :], xy[1] - D1[1][None, :]) <= tol)
        hit &= (jj[None, :] > jj[:, None]) & ~at_both_cable_ends
        for a, b in zip(*np.nonzero(hit)):
            defects.append(GeometryDefect(
                "deviator_crossing", f"deviator[{b + 1}]",
                f"deviator {b + 1} crosses deviator {a + 1} at {_fmt_point(xy[:, a, b])}", tuple(xy[:, a, b])))
    if n > 1:
        # with the rod, away from the deviator's own rod node
        hit, xy = _segment_hits(D0[:, :, None], D1[:, :, None], R0[:, None, :], R1[:, None, :])
        hit &= np.hypot(xy[0] - D0[0][:, None], xy[1] - D0[1][:, None]) > tol
        for j in np.unique(np.nonzero(hit)[0]):
            a = int(np.flatnonzero(hit[j])[0])
            defects.append(GeometryDefect(
                "deviator_crossing", f"deviator[{j + 1}]",
                f"deviator {j + 1} crosses section {int(rsec[a])} of the rod at {_fmt_point(xy[:, j, a])} "
                f"away from its rod node R{j + 1}", tuple(xy[:, j, a])))
        # with the cables, away from its own cable node
        hit, xy = _segment_hits(D0[:, :, None], D1[:, :, None], cn[:, None, :-1], cn[:, None, 1:])
        hit &= np.hypot(xy[0] - D1[0][:, None], xy[1] - D1[1][:, None]) > tol
        for j in np.unique(np.nonzero(hit)[0]):
            c = int(np.flatnonzero(hit[j])[0])
            defects.append(GeometryDefect(
                "deviator_crossing", f"deviator[{j + 1}]",
                f"deviator {j + 1} crosses cable segment {c} at {_fmt_point(xy[:, j, c])} away from its "
                f"cable node C{j + 1}", tuple(xy[:, j, c])))

    # the rod above its cables: the loop rod A->B, cables B->A is clockwise (shoelace)
    lx = np.concatenate([X[:, :-1].ravel(), [rn[0, -1]], cn[0, -2:0:-1]])
    ly = np.concatenate([Y[:, :-1].ravel(), [rn[1, -1]], cn[1, -2:0:-1]])
    area = 0.5 * float(np.sum(lx * np.roll(ly, -1) - np.roll(lx, -1) * ly))
    if not defects and not area < 0:
        defects.append(GeometryDefect(
            "rod_below_cables", "section[0]",
            f"the rod lies below its cables (the loop rod A->B, cables B->A encloses {area:.6g} "
            "counter-clockwise): the arch must lie above its cables"))

    if not defects:
        for i in np.flatnonzero(design.wrapped):
            warns.append(f"section {i} is wrapped by the sense reversal of step 4 (one more elastica wave: "
                         "the rod crosses its line of thrust twice more and its moment changes sign); "
                         "it stays clear of its cables")
        ymin = float(np.min(Y))
        if ymin < -tol:
            i = int(np.argmin(np.min(Y, axis=1)))
            warns.append(f"the rod dips {-ymin:.6g} below the chord A-B (section {i}); it stays above "
                         "its cables")
    return GeometryReport(defects=tuple(defects), warnings=tuple(warns), cable_length=along,
                          nodal_residual=nodal, loop_area=area)


def _node_name(i: int, n: int, prefix: str) -> str:
    """Name of node i = 0..n of the cable polygon (A, C1..C{n-1}, B)."""
    return "A" if i == 0 else "B" if i == n else f"{prefix}{i}"


def _checked(design: ArchDesign) -> ArchDesign:
    """The design with its geometry warnings, or DesignError (exit 2) naming the first defect."""
    report = check_geometry(design)
    if report.defects:
        df = report.defects[0]
        raise DesignError(f"impossible geometry: {df.message}", key=df.key)
    return replace(design, warnings=report.warnings)


def _root_defect(lay: "_Layout", z) -> GeometryDefect | None:
    """The first defect of the design at the root z, angle ranges first (None: it can be built)."""
    try:
        params = lay.assemble(z)
        err = angle_range_error(params)
        if err is not None:
            return GeometryDefect("angle_range", err[0], err[1])
        design = _direct(params, 2)    # the check resamples the rod itself
    except DesignError as exc:
        return GeometryDefect("input", exc.key or "", exc.one_line())
    report = check_geometry(design)
    return report.defects[0] if report.defects else None


# ----------------------------------------------------------------------------------------------
# Symmetry (eqs. 74-76) and the problem layout
# ----------------------------------------------------------------------------------------------

def independent_counts(n: int, symmetry: str) -> dict:
    """Number of independent values per array for ``n`` sections (Tables 11, 14, 17)."""
    if n < 2:
        raise DesignError(f"need at least 2 elastica sections (got {n})", key="n_sections")
    if symmetry == "none":
        return {"phi": n - 1, "alpha": n - 1, "theta_prev": n - 1, "EI": n, "nodes": n - 1, "sections": n}
    if symmetry == "even":
        if n % 2:
            raise DesignError(f"even symmetry needs an even number of sections (got {n})", key="n_sections")
        h = n // 2
        return {"phi": h, "alpha": h - 1, "theta_prev": h - 1, "EI": h, "nodes": h - 1, "sections": h}
    if symmetry == "odd":
        if n % 2 == 0 or n < 3:
            raise DesignError(f"odd symmetry needs an odd number of sections >= 3 (got {n})",
                              key="n_sections")
        h = (n - 1) // 2
        return {"phi": h, "alpha": h, "theta_prev": h, "EI": h + 1, "nodes": h, "sections": h + 1}
    raise DesignError(f"unknown symmetry {symmetry!r}; allowed: none, even, odd", key="symmetry")


def expand_symmetric(n: int, symmetry: str, phi, alpha, theta_prev, EI):
    """Full arrays (phi, alpha, theta_prev, EI) from the independent ones (eqs. 74-76)."""
    phi = np.asarray(phi, dtype=float)
    alpha = np.asarray(alpha, dtype=float)
    theta_prev = np.asarray(theta_prev, dtype=float)
    EI = np.asarray(EI, dtype=float)
    if symmetry == "none":
        return phi, alpha, theta_prev, EI
    counts = independent_counts(n, symmetry)
    for name, arr in (("phi", phi), ("alpha", alpha), ("theta_prev", theta_prev), ("EI", EI)):
        if arr.size != counts[name]:
            raise DesignError(f"expected {counts[name]} independent values for {symmetry} symmetry "
                              f"with n = {n}, got {arr.size}", key=name)
    P = np.full(n - 1, np.nan)
    A = np.full(n - 1, np.nan)
    Th = np.full(n - 1, np.nan)
    E = np.full(n, np.nan)
    if symmetry == "even":
        h = n // 2
        P[:h] = phi                                     # phi_1..phi_{n/2}
        A[:h - 1] = alpha
        Th[:h - 1] = theta_prev
        A[h - 1] = (np.pi - phi[h - 1]) / 2.0           # eq. 74c
        Th[h - 1] = -phi[h - 1] / 2.0                   # eq. 75b
        E[:h] = EI
        mirror = range(1, h)                            # i in 1..n/2-1
    else:
        h = (n - 1) // 2
        P[:h] = phi
        A[:h] = alpha
        Th[:h] = theta_prev
        E[:h + 1] = EI
        mirror = range(1, h + 1)                        # i in 1..(n-1)/2
    th_next = Th + np.where(np.isnan(P), 0.0, P)        # theta^i_i = theta^{i-1}_i + phi_i (eq. 72)
    for i in mirror:                                    # thesis node index i (array index i-1)
        P[n - i - 1] = phi[i - 1]                                       # eqs. 74a / 76a
        A[n - i - 1] = math.remainder(np.pi - phi[i - 1] - A[i - 1], 2 * np.pi)   # eqs. 74b / 76b
        Th[n - i - 1] = -th_next[i - 1]                                 # eqs. 75a / 76c
    for i in range(n):
        if np.isnan(E[i]):
            E[i] = E[n - 1 - i]                                         # eqs. 75c / 76d
    return P, A, Th, E


def _names(prefix, size):
    return [f"{prefix}[{j}]" for j in range(size)]


class _Layout:
    """Bookkeeping of prescribed values, unknowns and constraint equations of an ArchProblem."""

    def __init__(self, problem: ArchProblem):
        self.p = problem
        n = problem.n_sections
        self.n = n
        self.counts = independent_counts(n, problem.symmetry)
        kinds = [c[0] for c in problem.constraints]
        for kind in kinds:
            if kind not in CONSTRAINT_KINDS:
                raise DesignError(f"unknown constraint {kind!r}; allowed: {', '.join(CONSTRAINT_KINDS)}",
                                  key="constraints")
        dup = {k for k in kinds if kinds.count(k) > 1}
        if dup:
            raise DesignError(f"constraint {sorted(dup)[0]!r} given twice", key="constraints")
        self.perpendicular = "perpendicular_deviators" in kinds
        self.equal_stiffness = "equal_stiffness" in kinds
        v = problem.values
        self.arrays = {}
        self.derived = None                      # the array computed by eq. 73
        if self.perpendicular:
            given = [nm for nm in ("alpha", "theta_prev") if v.get(nm) is not None and np.size(v.get(nm)) > 0]
            if len(given) == 2:
                raise DesignError("with the constraint perpendicular_deviators give either alpha or "
                                  "theta_prev, not both: eq. 73 computes the other (over-determined)",
                                  key="alpha")
            if not given and self.counts["theta_prev"] == 0:
                given = ["theta_prev"]           # no independent node (symmetric n = 2)
            if not given:
                raise DesignError("with perpendicular_deviators give theta_prev (or alpha); 'unknown' "
                                  "entries are solved for", key="theta_prev")
            self.derived = "alpha" if given[0] == "theta_prev" else "theta_prev"
        for name in ("phi", "alpha", "theta_prev"):
            size = self.counts[name]
            raw = v.get(name)
            if name == self.derived:
                self.arrays[name] = None
                continue
            if raw is None and size == 0:
                raw = []
            if raw is None:
                raise DesignError(f"missing: {size} value(s) needed ({self._describe(name)}); "
                                  f"give 'unknown' entries for values to be solved for", key=name)
            arr = np.atleast_1d(np.asarray(raw, dtype=float))
            if arr.size != size:
                raise DesignError(f"expected {size} value(s) ({self._describe(name)}), got {arr.size}",
                                  key=name)
            self.arrays[name] = arr.copy()
        size = self.counts["EI"]
        raw = v.get("EI")
        if raw is None:
            raise DesignError(f"missing: give EI_0 (and the other stiffnesses or equal_stiffness)", key="EI")
        arr = np.atleast_1d(np.asarray(raw, dtype=float))
        if self.equal_stiffness:
            if arr.size == 1 or (arr.size == size and np.all(np.isnan(arr[1:]))):
                arr = np.concatenate([arr[:1], np.full(size - 1, np.nan)])
            else:
                raise DesignError("with equal_stiffness give only EI_0 (the others are computed): "
                                  "over-determined", key="EI")
        elif arr.size == 1 and size > 1 and not np.isnan(arr[0]):
            arr = np.full(size, arr[0])                  # one value: the same for every section
        elif arr.size != size:
            raise DesignError(f"expected 1 or {size} value(s) (one per independent section), got {arr.size}",
                              key="EI")
        self.arrays["EI"] = arr.copy()
        self.scalars = {}
        for name in ("k0", "T0"):
            raw = v.get(name, 1.0 if name == "T0" else None)
            if raw is None:
                raise DesignError("missing: give k0 or theta_inflexion0", key=name)
            self.scalars[name] = float(raw)
        # unknown list (after explicit eliminations)
        self.unknowns: list[tuple[str, int | None]] = []
        for name in ("phi", "alpha", "theta_prev"):
            arr = self.arrays[name]
            if arr is None:
                continue
            self.unknowns += [(name, j) for j in np.flatnonzero(np.isnan(arr))]
        EIa = self.arrays["EI"]
        if np.isnan(EIa[0]):
            self.unknowns.append(("EI", 0))
        if not self.equal_stiffness:
            self.unknowns += [("EI", j) for j in np.flatnonzero(np.isnan(EIa[1:])) + 1]
        for name in ("k0", "T0"):
            if np.isnan(self.scalars[name]):
                self.unknowns.append((name, None))
        # implicit equations
        self.equations: list[tuple[str, Any, int]] = []
        for kind, value in problem.constraints:
            if kind in _IMPLICIT:
                count = self._count(kind)
                if count == 0:
                    raise DesignError(f"constraint {kind} adds no equation for n = {n} with "
                                      f"{problem.symmetry} symmetry", key="constraints")
                if kind in ("rise_to_span", "span", "rise"):
                    if value is None or not value > 0:
                        raise DesignError(f"constraint {kind} needs a positive value", key="constraints")
                self.equations.append((kind, value, count))
        n_eq = sum(c for _, _, c in self.equations)
        if n_eq != len(self.unknowns):
            unk = ", ".join(self.uname(u) for u in self.unknowns) or "none"
            eqs = ", ".join(f"{k} ({c})" for k, _, c in self.equations) or "none"
            if n_eq < len(self.unknowns):
                what = (f"under-determined: {len(self.unknowns)} unknown(s) [{unk}] but {n_eq} constraint "
                        f"equation(s) [{eqs}]; prescribe {len(self.unknowns) - n_eq} of the unknowns or add "
                        f"constraints")
            else:
                what = (f"over-determined: {n_eq} constraint equation(s) [{eqs}] but {len(self.unknowns)} "
                        f"unknown(s) [{unk}]; remove {n_eq - len(self.unknowns)} constraint equation(s) or "
                        f"mark prescribed values as unknown")
            raise DesignError(what, key="constraints")

    def count_report(self) -> dict:
        """The bookkeeping of Tables 11, 14, 17: free parameters = prescribed + explicit + implicit."""
        sym = self.p.symmetry
        n = self.n
        table = {"none": "Table 11", "even": "Table 14", "odd": "Table 17"}[sym]
        c = self.counts
        free = c["phi"] + c["alpha"] + c["theta_prev"] + c["EI"] + 2
        prescribed = []
        for name in ("phi", "alpha", "theta_prev", "EI"):
            arr = self.arrays.get(name)
            if arr is None:
                continue
            limit = 1 if (name == "EI" and self.equal_stiffness) else arr.size
            prescribed += [f"{name}[{j}]" for j in range(limit) if not np.isnan(arr[j])]
        prescribed += [nm for nm in ("k0", "T0") if not np.isnan(self.scalars[nm])]
        explicit = {}
        if self.derived is not None:
            explicit["perpendicular_deviators (eq. 73)"] = c[self.derived]
        if self.equal_stiffness:
            explicit["equal_stiffness"] = c["EI"] - 1
        implicit = {k: cnt for k, _, cnt in self.equations}
        return {"table": table, "free_parameters": free, "prescribed": prescribed,
                "n_prescribed": len(prescribed), "explicit_constraints": explicit,
                "unknowns": [self.uname(u) for u in self.unknowns], "implicit_constraints": implicit,
                "balanced": len(prescribed) + sum(explicit.values()) + sum(implicit.values()) == free}

    def _describe(self, name):
        sym = self.p.symmetry
        size = self.counts[name]
        if name in ("phi", "alpha", "theta_prev"):
            return f"nodes 1..{size}" + ("" if sym == "none" else f", {sym} symmetry")
        return f"sections 0..{size - 1}"

    def _count(self, kind):
        c = self.counts
        if kind == "equal_section_lengths":
            return c["sections"] - 1
        if kind == "equal_projected_spacing":
            return c["sections"] - 1
        return 1

    @staticmethod
    def uname(u):
        name, j = u
        return name if j is None else f"{name}[{j}]"

    def default_guess(self, u):
        name, j = u
        n = self.n
        k0 = self.scalars["k0"]
        theta0 = 2 * math.asin(k0) if (not math.isnan(k0) and 0 < k0 < 1) else math.radians(40)
        if name == "theta_prev":
            return theta0 * (1.0 - 2.0 * (j + 1) / n) if n > 2 else 0.5 * theta0
        if name == "alpha":
            return -np.pi / 2
        if name == "phi":
            return -math.radians(10)
        if name == "EI":
            e0 = self.arrays["EI"][0]
            return float(e0) if not math.isnan(e0) else 1.0 / np.pi**2
        if name == "k0":
            return math.sin(math.radians(20))
        return 1.0

    def assemble(self, z) -> ArchParameters:
        arrays = {k: (None if v is None else v.copy()) for k, v in self.arrays.items()}
        scalars = dict(self.scalars)
        for (name, j), val in zip(self.unknowns, z):
            if j is None:
                scalars[name] = float(val)
            else:
                arrays[name][j] = float(val)
        if self.equal_stiffness:
            arrays["EI"][1:] = arrays["EI"][0]
        th = arrays["theta_prev"]
        alpha = arrays["alpha"]
        phi = arrays["phi"]
        if self.derived == "alpha":
            alpha = th - np.pi / 2.0                                          # eq. 73
        elif self.derived == "theta_prev":
            # eq. 73; alpha is a direction (any turn), the rod-cable angle lies in (-pi, pi]
            th = np.remainder(alpha + np.pi / 2.0 + np.pi, 2 * np.pi) - np.pi
        P, A, Th, E = expand_symmetric(self.n, self.p.symmetry, phi, alpha, th, arrays["EI"])
        return ArchParameters(phi=P, alpha=A, theta_prev=Th, k0=scalars["k0"], EI=E, T0=scalars["T0"],
                              sense_reversal=self.p.sense_reversal)

    def residuals(self, design: ArchDesign) -> list[tuple[str, np.ndarray]]:
        out = []
        c = self.counts
        lf = self.p.length_factor
        if self.p.scale_critical_length is not None:
            lf = self.p.scale_critical_length / float(design.critical_length[0])
        for kind, value, count in self.equations:
            if kind == "equal_section_lengths":
                s = design.section_length[: c["sections"]]
                r = (s[1:] - s[0]) / s[0]
            elif kind == "equal_projected_spacing":
                x = design.rod_nodes[0]
                dx = np.diff(x)[: c["sections"]]
                r = (dx[1:] - dx[0]) / dx[0]
            elif kind == "rise_to_span":
                r = np.array([(design.rise_to_span - value) / value])
            elif kind == "span":
                r = np.array([(design.span * lf - value) / value])
            else:  # rise
                r = np.array([(design.rise * lf - value) / value])
            out.append((kind, np.asarray(r, dtype=float)))
        return out


# ----------------------------------------------------------------------------------------------
# Entry points
# ----------------------------------------------------------------------------------------------

def generate_arch(params: ArchParameters | ArchProblem, points_per_segment: int = 101,
                  scale: Scale | None = None, check: bool = True) -> ArchDesign:
    """Generate a tied arch.

    ``params``: an :class:`ArchParameters` (direct method, section 4.4) or an
    :class:`ArchProblem` (symmetric / perpendicular / constrained, sections 4.4-4.5).
    ``points_per_segment``: samples per elastica section (>= 2).  ``scale``: optional
    :class:`Scale` applied at the end (:func:`scale_design`).  ``check``: check the drawn
    geometry (:func:`check_geometry`) and refuse an impossible design; its warnings are kept in
    ``design.warnings``.  ``check=False`` returns impossible designs too (for inspection only).
    Raises DesignError for impossible input or an impossible drawn geometry (exit 2),
    ConvergenceError when the root finder fails (exit 3).
    """
    if isinstance(params, ArchParameters):
        _check_angle_ranges(params)
        design = _direct(params, points_per_segment)
        if check:
            design = _checked(design)
    elif isinstance(params, ArchProblem):
        design = _solve_problem(params, points_per_segment, check)
    else:
        raise TypeError("params must be ArchParameters or ArchProblem")
    if scale is not None:
        design = scale_design(design, scale)
    return design


def _solve_problem(problem: ArchProblem, points_per_segment: int, check: bool = True) -> ArchDesign:
    lay = _Layout(problem)
    if not lay.unknowns:
        _check_angle_ranges(lay.assemble([]))
        design = _direct(lay.assemble([]), points_per_segment)
        if check:
            design = _checked(design)
        return replace(design, problem=problem, solver={"count": lay.count_report()},
                       message="direct solution" + ("" if problem.symmetry == "none"
                                                     else f" ({problem.symmetry} symmetry)"))
    names = [lay.uname(u) for u in lay.unknowns]
    z0 = np.array([float(problem.guesses.get(nm, lay.default_guess(u))) for nm, u in zip(names, lay.unknowns)])
    probe = _direct  # coarse designs inside the root finder (geometry at nodes is exact anyway)

    def res_vec(z):
        d = probe(lay.assemble(z), 2)
        return np.concatenate([r for _, r in lay.residuals(d)])

    last_error: list[DesignError] = []

    def safe(z):
        try:
            return res_vec(z)
        except DesignError as exc:
            last_error[:] = [exc]
            return np.full(len(z), 1e3)

    report: dict[str, Any] = {"unknowns": names, "count": lay.count_report()}
    impossible: list[np.ndarray] = []      # converged roots whose drawn geometry cannot exist
    if len(names) == 1 and names[0] in problem.brackets:
        lo, hi = (float(b) for b in problem.brackets[names[0]])
        try:
            flo, fhi = res_vec([lo])[0], res_vec([hi])[0]
        except DesignError as exc:
            raise DesignError(f"at a bracket end of {names[0]} [{lo:.6g}, {hi:.6g}]: {exc.one_line()}",
                              key="brackets") from None
        eq = lay.equations[0][0]
        if np.sign(flo) == np.sign(fhi):
            raise DesignError(f"no root of constraint {eq} for {names[0]} in [{lo:.6g}, {hi:.6g}]: the "
                              f"residual has the same sign at both ends ({flo:.3g}, {fhi:.3g})",
                              key=f"brackets.{names[0]}")
        try:
            zr, rr = optimize.brentq(lambda t: res_vec([t])[0], lo, hi, xtol=problem.xtol,
                                     rtol=4 * np.finfo(float).eps, full_output=True, maxiter=200)
        except DesignError as exc:
            raise DesignError(f"inside the bracket of {names[0]}: {exc.one_line()}", key="brackets") from None
        z = _reduce_angles(lay, [zr])
        err = angle_range_error(lay.assemble(z)) if check else None
        if err is not None:
            raise DesignError(f"the root in the bracket ({names[0]} = {z[0]:.6g}) is no design: {err[1]}; "
                              "give another bracket", key=err[0])
        report.update(method="brentq", iterations=int(rr.iterations), function_calls=int(rr.function_calls),
                      converged=bool(rr.converged), bracket=[lo, hi])
        ok = bool(rr.converged)
    else:
        try:
            r0 = res_vec(z0)
        except DesignError as exc:
            raise DesignError(f"at the initial guess ({', '.join(f'{n}={v:.6g}' for n, v in zip(names, z0))}): "
                              f"{exc.one_line()}; give 'guess' values", key="guesses") from None

        def polish(z):
            """A few Newton steps on the exact residual (finite-difference Jacobian)."""
            try:
                for _ in range(3):
                    r = res_vec(z)
                    if np.max(np.abs(r)) < 1e-14:
                        break
                    J = optimize.approx_fprime(z, res_vec, 1e-7 * np.maximum(1.0, np.abs(z)))
                    J = np.atleast_2d(J)
                    z = z - np.linalg.solve(J, r)
            except (DesignError, np.linalg.LinAlgError):
                pass
            return z

        # multi-start: hybr from the guesses, then Levenberg-Marquardt, then perturbed guesses; a
        # root whose drawn geometry is impossible is set aside and the next start is tried
        starts = [(z0, "hybr"), (z0, "lm"), (z0 * 0.9, "hybr"), (z0 * 1.1, "hybr")]
        best = None
        chosen = None
        attempts = 0
        for zs, method in starts:
            attempts += 1
            opts = {"xtol": 1e-13} if method == "hybr" else {"xtol": 1e-14, "ftol": 1e-14}
            cand = optimize.root(safe, zs, method=method, options=opts)
            rn = float(np.max(np.abs(safe(cand.x))))
            if best is None or rn < best[1]:
                best = (cand, rn)
            if rn < 1e-12:
                # the same design with its angles reduced (alpha mod 2 pi, phi / theta mod 4 pi); a root
                # still outside the physical ranges (another branch of sin^2(theta/2)) is set aside
                zp = _reduce_angles(lay, polish(cand.x))
                defect = _root_defect(lay, zp) if check else None
                if defect is None:
                    chosen = (cand, zp)
                    break
                if not any(np.allclose(zp, zi, rtol=1e-9, atol=1e-12) for zi, _ in impossible):
                    impossible.append((zp, defect))
        if check and chosen is None and impossible:
            zi, df = impossible[-1]
            root = ", ".join(f"{nm} = {v:.6g}" for nm, v in zip(names, zi))
            kind = "lies outside the physical angle ranges" if df.kind == "angle_range" else \
                "gives an impossible geometry"
            raise DesignError(f"every root found from the starts (guesses, lm, guesses x 0.9 and x 1.1: "
                              f"{len(impossible)} root(s), last {root}) {kind}: {df.message}; give other "
                              "'guess' values or a bracket", key=df.key)
        sol, z = chosen if chosen is not None else (best[0], _reduce_angles(lay, polish(best[0].x)))
        ok = bool(sol.success)
        report.update(method="hybr" if attempts == 1 else f"root (multi-start, {attempts} attempts)",
                      function_calls=int(getattr(sol, "nfev", 0)), initial_guess=z0.tolist(),
                      initial_residual=float(np.max(np.abs(r0))), solver_message=str(sol.message))
        if impossible:
            report["impossible_roots"] = [dict(zip(names, map(float, zi))) for zi, _ in impossible]
    try:
        final = _direct(lay.assemble(z), points_per_segment)
    except DesignError as exc:
        raise ConvergenceError(f"root finding ended at an impossible configuration: {exc.one_line()}",
                               residual=None) from None
    resid = lay.residuals(final)
    rmax = max(float(np.max(np.abs(r))) for _, r in resid)
    report.update(solution={nm: float(v) for nm, v in zip(names, z)},
                  residuals={k: r.tolist() for k, r in resid}, max_residual=rmax)
    if not (rmax < 1e-9):
        msg = (f"root finding did not converge for [{', '.join(names)}]: max constraint residual "
               f"{rmax:.3g}" + (f" (last error: {last_error[0].one_line()})" if last_error else "")
               + "; try other 'guess' values or a bracket")
        raise ConvergenceError(msg, result=report, residual=rmax)
    if check:
        geo = check_geometry(final)
        if geo.defects:
            df = geo.defects[0]
            root = ", ".join(f"{nm} = {v:.6g}" for nm, v in zip(names, z))
            if report.get("method") == "brentq":
                msg = (f"the root in the bracket ({root}) gives an impossible geometry: {df.message}; "
                       "give another bracket")
            else:
                msg = (f"every root found from the starts (guesses, lm, guesses x 0.9 and x 1.1: "
                       f"{max(len(impossible), 1)} root(s), last {root}) gives an impossible geometry: "
                       f"{df.message}; give other 'guess' values or a bracket")
            raise DesignError(msg, key=df.key)
        final = replace(final, warnings=geo.warnings)
    return replace(final, problem=problem, solver=report, success=True, status=0,
                   message=f"constraints solved by {report['method']} (max residual {rmax:.2e})")


def scale_design(design: ArchDesign, scale: Scale) -> ArchDesign:
    """Scale a design (section 4.4, end): lengths by ``lambda``, forces by ``f``.

    ``length_by="critical_length"``: lc_0 -> ``length``; ``"span"``: span -> ``length``.
    ``force_by="EI"``: EI_0 -> value (then T0 = pi^2 EI_0 / lc_0^2, eq. 64);
    ``"T0"``: T0 -> value (then EI_0 = T0 lc_0^2/pi^2, eq. 63).
    Stiffnesses scale by ``f lambda^2``, moments by ``f lambda``, curvatures by ``1/lambda``.
    """
    lam = 1.0
    if scale.length_by == "critical_length":
        lam = scale.length / float(design.critical_length[0])
    elif scale.length_by == "span":
        lam = scale.length / design.span
    f = 1.0
    if scale.force_by == "EI":
        f = scale.force_value / (float(design.EI[0]) * lam**2)
    elif scale.force_by == "T0":
        f = scale.force_value / design.T0
    sm = design.samples
    samples = dict(sm)
    for key in ("s", "x", "y"):
        samples[key] = sm[key] * lam
    samples["kappa"] = sm["kappa"] / lam
    samples["N"] = sm["N"] * f
    samples["V"] = sm["V"] * f
    samples["M"] = sm["M"] * f * lam
    return replace(
        design, T=design.T * f, Q=design.Q * f, EI=design.EI * f * lam**2,
        critical_length=design.critical_length * lam, section_length=design.section_length * lam,
        rod_nodes=design.rod_nodes * lam, cable_nodes=design.cable_nodes * lam,
        deviator_length=design.deviator_length * lam, deviator_force=design.deviator_force * f,
        moment_left=design.moment_left * f * lam, moment_right=design.moment_right * f * lam,
        samples=samples, span=design.span * lam, rise=design.rise * lam, rod_length=design.rod_length * lam,
        cable_sag=design.cable_sag * lam, length_scale=design.length_scale * lam,
        force_scale=design.force_scale * f,
    )


# ----------------------------------------------------------------------------------------------
# The design document (design.json): pure dict, no file I/O
# ----------------------------------------------------------------------------------------------

DESIGN_FORMAT = "bendact-archgen-design"
DESIGN_FORMAT_VERSION = 1


def variable_status(design: ArchDesign) -> dict:
    """How each full-length variable was obtained: "prescribed", "symmetry" (eqs. 74-76),
    "eq73" (perpendicular deviators), "equal_stiffness", "solved" (root finding) or "computed"."""
    n = design.n_sections
    prob = design.problem
    st = {name: ["prescribed"] * size for name, size in
          (("phi", n - 1), ("alpha", n - 1), ("theta_prev", n - 1), ("EI", n))}
    scal = {"k0": "prescribed", "T0": "prescribed"}
    if prob is None:
        return {**st, **scal}
    lay = _Layout(prob)
    c = lay.counts
    for name in ("phi", "alpha", "theta_prev", "EI"):
        size = c[name]
        full = n if name == "EI" else n - 1
        st[name] = ["symmetry"] * full
        for j in range(size):
            st[name][j] = "prescribed"
        if name == "alpha" and prob.symmetry == "even":
            st[name][size] = "symmetry"
        if lay.derived == name:
            for j in range(size):
                st[name][j] = "eq73"
        arr = lay.arrays.get(name)
        if arr is not None:
            for j in np.flatnonzero(np.isnan(arr)):
                st[name][j] = "equal_stiffness" if (name == "EI" and lay.equal_stiffness and j > 0) else "solved"
    for name in ("k0", "T0"):
        if math.isnan(lay.scalars[name]):
            scal[name] = "solved"
    return {**st, **scal}


def design_to_document(design: ArchDesign, method: str = "direct") -> dict:
    """The ``design.json`` content (format ``bendact-archgen-design`` v1); see the README.

    Units: lengths m, forces N, moments N m, stiffness N m^2, angles rad (after scaling; without
    scaling the model units of the spec)."""
    n = design.n_sections
    status = variable_status(design)
    T0 = design.T0
    lc0 = float(design.critical_length[0])
    H, P = [], []
    sm = design.samples
    for i in range(n):
        m = sm["section"] == i
        h, p = el.static_invariants(sm["N"][m], sm["V"][m], sm["M"][m], design.EI[i])
        H.append(float(np.mean(h)))
        P.append(float(np.mean(p)))

    def var(value, unit, st):
        return {"value": np.asarray(value).tolist() if np.ndim(value) else float(value), "unit": unit,
                "status": st}

    computed_n1 = ["computed"] * (n - 1)
    variables = {
        # Table 7: self-stress variables
        "phi": var(design.phi, "rad", status["phi"]),
        "alpha": var(design.alpha, "rad", status["alpha"]),
        "beta": var(design.beta, "rad", computed_n1),
        "T_over_T0": var(design.T / T0, "-", ["prescribed"] + computed_n1),
        "Q_over_T0": var(design.Q / T0, "-", computed_n1),
        # Table 8: form of the rod
        "theta_prev": var(design.theta_prev, "rad", status["theta_prev"]),
        "theta_next": var(design.theta_next, "rad", computed_n1),
        "k": var(design.k, "-", [status["k0"]] + computed_n1),
        "lc_over_lc0": var(design.critical_length / lc0, "-", ["prescribed"] + computed_n1),
        "EI": var(design.EI, "N m^2", status["EI"]),
        # Table 9: size and force scale
        "lc0": var(lc0, "m", "computed"),
        "T0": var(T0, "N", status["T0"]),
        "theta_inflexion0": var(el.inflexion_angle(design.k[0]), "rad", status["k0"]),
    }
    sections = []
    for i in range(n):
        sections.append({
            "index": i, "k": float(design.k[i]), "T": float(design.T[i]), "EI": float(design.EI[i]),
            "critical_length": float(design.critical_length[i]),
            "omega_start": float(design.omega_start[i]), "omega_end": float(design.omega_end[i]),
            "wrapped": bool(design.wrapped[i]), "length": float(design.section_length[i]),
            "cable_angle": float(design.cable_angle[i]),
            "start": design.rod_nodes[:, i].tolist(), "end": design.rod_nodes[:, i + 1].tolist(),
            "cable_start": design.cable_nodes[:, i].tolist(), "cable_end": design.cable_nodes[:, i + 1].tolist(),
            "H": H[i], "P": P[i],
        })
    joints = []
    for j in range(n - 1):
        joints.append({
            "index": j + 1, "rod_node": design.rod_nodes[:, j + 1].tolist(),
            "cable_node": design.cable_nodes[:, j + 1].tolist(),
            "phi": float(design.phi[j]), "alpha": float(design.alpha[j]), "beta": float(design.beta[j]),
            "theta_prev": float(design.theta_prev[j]), "theta_next": float(design.theta_next[j]),
            "Q": float(design.Q[j]), "moment": float(design.moment_left[j]),
            "deviator_length": float(design.deviator_length[j]),
            "deviator_axial_force": float(design.deviator_force[j]),
            "deviator_kind": "strut" if design.deviator_force[j] < 0 else "tie",
        })
    units = {
        "span": "m", "rise": "m", "rise_to_span": "-", "rod_length": "m", "cable_sag": "m",
        "k": "-", "T": "N", "EI": "N m^2", "critical_length": "m", "omega_start": "-", "omega_end": "-",
        "length": "m", "cable_angle": "rad", "start": "m", "end": "m", "cable_start": "m", "cable_end": "m",
        "H": "N", "P": "N", "rod_node": "m", "cable_node": "m", "phi": "rad", "alpha": "rad", "beta": "rad",
        "theta_prev": "rad", "theta_next": "rad", "Q": "N", "moment": "N m", "deviator_length": "m",
        "deviator_axial_force": "N (tension > 0)", "rod_nodes": "m", "cable_nodes": "m",
        "rod_polyline.s": "m", "rod_polyline.x": "m", "rod_polyline.y": "m", "rod_polyline.theta": "rad",
    }
    prob = design.problem
    return {
        "format": DESIGN_FORMAT, "format_version": DESIGN_FORMAT_VERSION,
        "method": method, "symmetry": prob.symmetry if prob else "none",
        "constraints": [] if prob is None else [{"kind": k, "value": v} for k, v in prob.constraints],
        "n_sections": n, "units": units,
        "scale": {"length_factor": design.length_scale, "force_factor": design.force_scale},
        "geometry": {"span": design.span, "rise": design.rise, "rise_to_span": design.rise_to_span,
                     "rod_length": design.rod_length, "cable_sag": design.cable_sag},
        "variables": variables, "sections": sections, "joints": joints,
        "rod_nodes": design.rod_nodes.tolist(), "cable_nodes": design.cable_nodes.tolist(),
        "rod_polyline": {"section": sm["section"].tolist(), "s": sm["s"].tolist(), "x": sm["x"].tolist(),
                         "y": sm["y"].tolist(), "theta": sm["theta"].tolist()},
        "solver": design.solver, "status": design.status, "message": design.message,
        "warnings": list(design.warnings),
    }
