"""The inflexional elastica in closed form (Love), thesis section 4.2, eqs. 50-64.

Conventions (exactly the thesis's eqs. 51-58):

* ``k = sin(theta0/2)`` is the elastica parameter, ``theta0`` the angle of the rod
  with its line of thrust at an inflexion; ``0 <= k < 1``.
* Love's variable ``omega`` is unbounded: ``sin(theta/2) = k sin(omega)`` (eq. 51).
  ``omega = -pi/2`` is the inflexion at ``s = 0``; every half-wave adds ``pi``.
  On the half-wave ``branch = b`` (``omega`` in ``[b pi - pi/2, b pi + pi/2]``) the inverse is
  ``omega = b pi + (-1)^b asin(sin(theta/2)/k)``; ``cos(omega)`` has the sign ``(-1)^b``.
* Coordinates (eq. 56) are in the frame of the line of thrust: ``x`` along the
  compressive force, ``y`` = signed distance from it; ``dx/ds = cos(theta)``,
  ``dy/ds = -sin(theta)`` — i.e. ``theta`` is measured *clockwise* from the x-axis, and
  the half-wave ``branch = 0`` lies on ``y > 0``.
* Section forces (eq. 58): ``N = -P cos(theta)`` (tension positive),
  ``V = -P sin(theta)`` (the normal is the tangent turned +90 deg; eq. 57b prints ``+P sin(theta)``,
  which contradicts eq. 58b — eq. 58b is used), ``M = -P y``; the (counter-clockwise) curvature is
  ``kappa = M / EI = d(-theta)/ds``.
* Scale (eqs. 59-64): the critical length ``lc = pi sqrt(EI/P)``; lengths scale with
  ``lc/pi = sqrt(EI/P)``.

Elliptic integrals use SciPy's parameter convention ``m = k**2``.  The incomplete integrals
``F(omega | m)`` and ``E(omega | m)`` are evaluated with Carlson's symmetric forms after reducing
``omega`` to ``[-pi/2, pi/2]`` (``F(omega + j pi) = F(omega) + 2 j K``), not with
``scipy.special.ellipkinc/ellipeinc``: SciPy 1.17's versions return wrong values for some
arguments (e.g. ``ellipkinc(-1.1796149435821597, 0.0170371)`` = -1.5776 instead of -1.1832;
``tests/unit/test_elastica.py`` keeps this case).
All functions are vectorised (NumPy broadcasting over ``omega`` and ``k``).
Units: lengths in m (or in units of ``lc`` when ``lc = 1``), forces in N, moments in N m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ellipe, ellipj, ellipk, elliprd, elliprf

from bendact_cli.errors import DesignError

__all__ = [
    "inflexion_parameter",
    "inflexion_angle",
    "theta_of_omega",
    "omega_of_theta",
    "branch_of_omega",
    "arc_length",
    "omega_of_arc_length",
    "coordinates",
    "dimensionless_coordinates",
    "section_forces",
    "curvature",
    "static_invariants",
    "critical_length",
    "stiffness_for_critical_length",
    "force_for_critical_length",
    "half_wave_length",
    "ElasticaSample",
    "sample_elastica",
]

_SIN_TOL = 1e-12  # |sin(theta/2)| may exceed k by round-off only


def ellipf(phi, m):
    """Incomplete elliptic integral of the first kind ``F(phi | m)`` for any real ``phi``, 0 <= m < 1."""
    phi = np.asarray(phi, dtype=float)
    m = np.asarray(m, dtype=float)
    j = np.rint(phi / np.pi)
    r = phi - j * np.pi
    sr, cr = np.sin(r), np.cos(r)
    return 2.0 * j * ellipk(m) + sr * elliprf(cr * cr, 1.0 - m * sr * sr, 1.0)


def ellipe_inc(phi, m):
    """Incomplete elliptic integral of the second kind ``E(phi | m)`` for any real ``phi``, 0 <= m < 1."""
    phi = np.asarray(phi, dtype=float)
    m = np.asarray(m, dtype=float)
    j = np.rint(phi / np.pi)
    r = phi - j * np.pi
    sr, cr = np.sin(r), np.cos(r)
    c2, d2 = cr * cr, 1.0 - m * sr * sr
    return (2.0 * j * ellipe(m) + sr * elliprf(c2, d2, 1.0)
            - m / 3.0 * sr**3 * elliprd(c2, d2, 1.0))


def inflexion_parameter(theta0):
    """Elastica parameter ``k = sin(theta0/2)`` from the inflexion angle ``theta0`` [rad]."""
    return np.sin(np.asarray(theta0, dtype=float) / 2.0)


def inflexion_angle(k):
    """Inflexion angle ``theta0 = 2 asin(k)`` [rad] (inverse of :func:`inflexion_parameter`)."""
    return 2.0 * np.arcsin(np.asarray(k, dtype=float))


def theta_of_omega(omega, k):
    """Rotation ``theta = 2 asin(k sin omega)`` [rad] (eq. 51), for any real ``omega``."""
    return 2.0 * np.arcsin(np.asarray(k, dtype=float) * np.sin(omega))


def omega_of_theta(theta, k, branch=0, key: str = "theta"):
    """Love's variable ``omega`` for the rotation ``theta`` on half-wave ``branch`` (eq. 51).

    ``omega = branch*pi + (-1)**branch * asin(sin(theta/2)/k)``; ``branch`` is an integer
    (array-like, broadcast).  Raises :class:`DesignError` (key ``key``) when
    ``|sin(theta/2)| > k``: no real elastica with parameter ``k`` has that rotation.
    """
    theta = np.asarray(theta, dtype=float)
    k = np.asarray(k, dtype=float)
    ratio = np.sin(theta / 2.0) / np.where(k > 0, k, np.nan)
    bad = ~(np.abs(ratio) <= 1.0 + _SIN_TOL)
    if np.any(bad):
        t = np.broadcast_to(theta, bad.shape)[bad].ravel()[0]
        kk = np.broadcast_to(k, bad.shape)[bad].ravel()[0]
        raise DesignError(
            f"no real elastica: |sin(theta/2)| = {abs(np.sin(t / 2)):.6g} exceeds k = {kk:.6g} "
            f"(theta = {np.degrees(t):.6g} deg; the rod would be steeper than at the inflexion)",
            key=key,
        )
    base = np.arcsin(np.clip(ratio, -1.0, 1.0))
    b = np.asarray(branch)
    sign = np.where(b % 2 == 0, 1.0, -1.0)
    return b * np.pi + sign * base


def branch_of_omega(omega):
    """Half-wave index ``b = round(omega/pi)`` of ``omega`` (inverse of the branch rule)."""
    return np.rint(np.asarray(omega, dtype=float) / np.pi).astype(int)


def arc_length(omega, k, lc=1.0):
    """Arc length from the inflexion ``omega = -pi/2``: ``s = lc/pi (F(omega,k) + K(k))`` (eqs. 54, 61).

    ``lc`` is the critical length [m]; with ``lc = 1`` this is ``zeta`` of eq. 61.
    """
    k = np.asarray(k, dtype=float)
    m = k * k
    return np.asarray(lc) / np.pi * (ellipf(omega, m) + ellipk(m))


def omega_of_arc_length(s, k, lc=1.0):
    """Inverse of :func:`arc_length`: ``omega = am(pi s/lc - K(k) | k^2)`` (Jacobi amplitude)."""
    k = np.asarray(k, dtype=float)
    m = k * k
    u = np.pi * np.asarray(s, dtype=float) / np.asarray(lc) - ellipk(m)
    return ellipj(u, m)[3]


def coordinates(omega, k, lc=1.0):
    """Coordinates ``(x, y)`` [m] of the elastica in the frame of its line of thrust (eq. 56).

    ``x = lc/pi (2(E(omega,k) + E(k)) - (F(omega,k) + K(k)))``, ``y = lc/pi 2 k cos(omega)``;
    the origin is the inflexion at ``omega = -pi/2``.
    """
    k = np.asarray(k, dtype=float)
    m = k * k
    scale = np.asarray(lc) / np.pi
    x = scale * (2.0 * (ellipe_inc(omega, m) + ellipe(m)) - (ellipf(omega, m) + ellipk(m)))
    y = scale * 2.0 * k * np.cos(omega)
    return x, y


def dimensionless_coordinates(omega, k):
    """``(zeta, xi, eta)`` = ``(s, x, y) / lc`` (eqs. 61-62)."""
    x, y = coordinates(omega, k, 1.0)
    return arc_length(omega, k, 1.0), x, y


def section_forces(omega, k, P, lc=1.0):
    """Section forces ``(N, V, M)`` of eq. 58 [N, N, N m].

    ``N = -P (1 - 2k^2 sin^2 omega)`` (tension positive), ``V = -2 P k sin(omega) sqrt(1 - k^2 sin^2 omega)``,
    ``M = -2 sqrt(P EI) k cos(omega) = -2 P (lc/pi) k cos(omega)``.  ``P`` [N] is the compressive
    force of the elastica (equal to the cable force), ``lc`` [m] its critical length.
    """
    k = np.asarray(k, dtype=float)
    P = np.asarray(P, dtype=float)
    sw = np.sin(omega)
    N = -P * (1.0 - 2.0 * k * k * sw * sw)
    V = -2.0 * P * k * sw * np.sqrt(1.0 - k * k * sw * sw)
    M = -2.0 * P * (np.asarray(lc) / np.pi) * k * np.cos(omega)
    return N, V, M


def curvature(omega, k, lc=1.0):
    """Counter-clockwise curvature ``kappa = M/EI = -2 (pi/lc) k cos(omega)`` [1/m]."""
    return -2.0 * (np.pi / np.asarray(lc)) * np.asarray(k, dtype=float) * np.cos(omega)


def static_invariants(N, V, M, EI):
    """Static invariants of eq. 96: ``H = M^2/(2 EI) + N`` [N] and ``P = sqrt(N^2 + V^2)`` [N].

    Along one elastica ``H = P (2k^2 - 1)`` and ``P`` are constant.
    """
    N = np.asarray(N, dtype=float)
    V = np.asarray(V, dtype=float)
    M = np.asarray(M, dtype=float)
    return M * M / (2.0 * np.asarray(EI)) + N, np.hypot(N, V)


def critical_length(EI, P):
    """Critical length ``lc = pi sqrt(EI/P)`` [m] (eq. 59); EI [N m^2], P [N] > 0."""
    return np.pi * np.sqrt(np.asarray(EI, dtype=float) / np.asarray(P, dtype=float))


def stiffness_for_critical_length(P, lc):
    """Flexural stiffness ``EI = P (lc/pi)^2`` [N m^2] (eq. 63)."""
    return np.asarray(P, dtype=float) * (np.asarray(lc, dtype=float) / np.pi) ** 2


def force_for_critical_length(EI, lc):
    """Compressive force ``P = pi^2 EI / lc^2`` [N] (eq. 64)."""
    return np.pi**2 * np.asarray(EI, dtype=float) / np.asarray(lc, dtype=float) ** 2


def half_wave_length(k, lc=1.0):
    """Arc length between consecutive inflexions, ``2 K(k) lc/pi`` [m] (= lc when k -> 0)."""
    k = np.asarray(k, dtype=float)
    return 2.0 * np.asarray(lc) / np.pi * ellipk(k * k)


@dataclass(frozen=True)
class ElasticaSample:
    """Points of one elastica between two values of ``omega`` (all arrays shape (n_points,)).

    ``s`` [m] arc length from the first sample; ``x, y`` [m] in the line-of-thrust frame (eq. 56);
    ``theta`` [rad] clockwise rotation (eq. 51); ``kappa`` [1/m]; ``N, V`` [N]; ``M`` [N m].
    """

    omega: np.ndarray
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    theta: np.ndarray
    kappa: np.ndarray
    N: np.ndarray
    V: np.ndarray
    M: np.ndarray


def sample_elastica(k, omega_start, omega_end, n_points=101, EI=1.0 / np.pi**2, P=1.0,
                    uniform="arc_length") -> ElasticaSample:
    """Sample the elastica ``k`` from ``omega_start`` to ``omega_end`` (``n_points`` >= 2).

    ``uniform="arc_length"`` spaces the samples evenly in ``s`` (via the Jacobi amplitude),
    ``"omega"`` evenly in ``omega``.  ``EI`` [N m^2] and ``P`` [N] fix the scale.
    """
    if n_points < 2:
        raise ValueError("n_points must be >= 2")
    lc = float(critical_length(EI, P))
    if uniform == "omega":
        omega = np.linspace(omega_start, omega_end, n_points)
    elif uniform == "arc_length":
        s0 = arc_length(omega_start, k, lc)
        s1 = arc_length(omega_end, k, lc)
        omega = omega_of_arc_length(np.linspace(s0, s1, n_points), k, lc)
        omega[0], omega[-1] = omega_start, omega_end
    else:
        raise ValueError(f"uniform must be 'arc_length' or 'omega', not {uniform!r}")
    s = arc_length(omega, k, lc)
    x, y = coordinates(omega, k, lc)
    N, V, M = section_forces(omega, k, P, lc)
    return ElasticaSample(omega=omega, s=s - s[0], x=x, y=y, theta=theta_of_omega(omega, k),
                          kappa=curvature(omega, k, lc), N=N, V=V, M=M)
