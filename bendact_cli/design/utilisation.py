"""Utilisation of the material in elastica semi-waves after activation (thesis section 5.2, eqs. 87-95).

A rod segment between deviators of a bending-active tied arch is a segment of inflexional
elastica (section 5.3).  Its section forces are known in closed form (eq. 58), so the
Eurocode 3 linear interaction (eq. 87)

    U = |N| / Nu + |M| / Mu,        Nu = fu A,   Mu = fu W

can be written for the semi-wave (the piece between two inflexions) with only
non-dimensional parameters:

* the elastica modulus ``k = sin(theta0 / 2)`` (``theta0`` = tangent angle at the inflexion),
* Love's parameter ``omega`` locating the section (eq. 51; ``omega = 0`` is the crown of the
  semi-wave, i.e. the section of largest curvature, ``omega = +-pi/2`` are the inflexions),
* the rod slenderness ``lambda_bar = l/pi sqrt(A/I) sqrt(fu/E)`` (eq. 91, ``l`` = semi-wave length),
* the shape factor ``Psi = I / (A r^2)`` (eq. 90) and the material ratio ``fu/E``.

Eq. 93 (any omega):   U = 4 K^2 / (pi^2 lambda^2) |g| + 2 K sqrt(E/fu) / (sqrt(Psi) lambda) |h|
Eq. 94 (omega = 0):   U = 4 K^2 / (pi^2 lambda^2)     + 4 k K / pi sqrt(E/fu) / (sqrt(Psi) lambda)

with ``g = 1 - 2 k^2 sin^2 omega`` (eq. 89a), ``h = 2/pi k cos omega`` (eq. 89b) and ``K = K(k)``
the complete elliptic integral of the first kind (``scipy.special.ellipk(m)`` with the
*parameter* ``m = k^2``).

Modelling choice: the thesis writes ``g`` and ``h`` without absolute values; we use ``|g|`` and
``|h|`` so that the interaction stays a utilisation for sections where the axial force changes
sign (``theta0 > 90 deg``, ``g < 0`` near the inflexions).  At ``omega = 0`` (eq. 94) both are
positive and the formulas coincide.  Since ``|g| <= 1 = g(0)`` and ``|h| <= h(0)``, the crown
(omega = 0) is always the most utilised section of the semi-wave.

All functions are pure and vectorised: every argument broadcasts with NumPy rules and the
result has the broadcast shape.  Angles in rad; ``fu_over_E`` is the plain ratio fu/E
(e.g. 400 MPa / 30 GPa = 0.01333; the thesis quotes it in MPa/GPa, i.e. x 1000).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.special import ellipk

from bendact_cli.errors import DesignError

__all__ = [
    "SemiwaveUtilisation",
    "elastica_modulus",
    "axial_factor",
    "bending_factor",
    "semiwave_length_ratio",
    "utilisation_from_forces",
    "semiwave_utilisation",
    "midspan_utilisation",
    "axial_share",
    "min_rod_slenderness",
    "DEFAULT_ACTIVATION_LIMIT",
]

DEFAULT_ACTIVATION_LIMIT = 0.3
"""Utilisation after activation recommended by the thesis (eq. 95, section 5.2.1)."""


@dataclass(frozen=True)
class SemiwaveUtilisation:
    """Utilisation of a semi-wave section, split into its two terms (eq. 93).

    Attributes (all arrays of the broadcast shape of the inputs, dimensionless)
    ----------
    total:   ``axial + bending``.
    axial:   ``|N| / (fu A)`` = ``4 K^2 / (pi^2 lambda^2) |g|``.
    bending: ``|M| / (fu W)`` = ``2 K sqrt(E/fu) / (sqrt(Psi) lambda) |h|``.
    """

    total: np.ndarray
    axial: np.ndarray
    bending: np.ndarray

    @property
    def axial_share(self) -> np.ndarray:
        """Share of the axial term in the utilisation, ``axial / total`` in [0, 1] (Fig. 40)."""
        return self.axial / self.total


def _check_positive(name: str, value: np.ndarray) -> None:
    if not np.all(np.isfinite(value)) or np.any(value <= 0.0):
        raise DesignError("must be finite and > 0", key=name)


def _check_inflexion_angle(theta0: np.ndarray) -> None:
    if not np.all(np.isfinite(theta0)) or np.any(np.abs(theta0) >= np.pi):
        raise DesignError("the inflexion angle must satisfy |theta0| < pi rad (180 deg)", key="inflexion_angle")


def elastica_modulus(inflexion_angle) -> np.ndarray:
    """Elastica modulus ``k = sin(theta0 / 2)`` (eq. 52); ``inflexion_angle`` in rad, |theta0| < pi."""
    theta0 = np.asarray(inflexion_angle, dtype=float)
    _check_inflexion_angle(theta0)
    return np.sin(0.5 * theta0)


def axial_factor(omega, k) -> np.ndarray:
    """``g(omega, k) = 1 - 2 k^2 sin^2(omega)`` (eq. 89a) = ``-N / P`` (eq. 58a)."""
    omega = np.asarray(omega, dtype=float)
    k = np.asarray(k, dtype=float)
    return 1.0 - 2.0 * k**2 * np.sin(omega) ** 2


def bending_factor(omega, k) -> np.ndarray:
    """``h(omega, k) = 2/pi k cos(omega)`` (eq. 89b) = ``-M / (P lc)`` (eq. 58c with eq. 59)."""
    omega = np.asarray(omega, dtype=float)
    k = np.asarray(k, dtype=float)
    return 2.0 / np.pi * k * np.cos(omega)


def semiwave_length_ratio(k) -> np.ndarray:
    """Semi-wave length over critical length ``l / lc = zeta(pi/2, k) = 2 K(k) / pi`` (eq. 61)."""
    k = np.asarray(k, dtype=float)
    return 2.0 / np.pi * ellipk(k**2)


def utilisation_from_forces(compression, critical_length, fu, area, section_modulus, omega, k) -> np.ndarray:
    """Eq. 88 in physical terms: ``P/(fu A) |g| + P lc/(fu W) |h|``.

    compression: P [N] (> 0, the elastica's end compression); critical_length: lc [m] (eq. 59);
    fu [Pa]; area: A [m^2]; section_modulus: W = I / r [m^3]; omega [rad]; k [-].
    """
    P = np.asarray(compression, dtype=float)
    lc = np.asarray(critical_length, dtype=float)
    fu = np.asarray(fu, dtype=float)
    return P / (fu * np.asarray(area, dtype=float)) * np.abs(axial_factor(omega, k)) + P * lc / (
        fu * np.asarray(section_modulus, dtype=float)
    ) * np.abs(bending_factor(omega, k))


def _coefficients(inflexion_angle, shape_factor, fu_over_E, omega):
    """Return (a, b) with ``U = a / lambda^2 + b / lambda`` (eq. 93)."""
    k = elastica_modulus(inflexion_angle)
    psi = np.asarray(shape_factor, dtype=float)
    ratio = np.asarray(fu_over_E, dtype=float)
    _check_positive("shape_factor", psi)
    _check_positive("fu_over_E", ratio)
    K = ellipk(k**2)
    a = 4.0 / np.pi**2 * K**2 * np.abs(axial_factor(omega, k))
    b = 2.0 * K / np.sqrt(ratio * psi) * np.abs(bending_factor(omega, k))
    return a, b


def semiwave_utilisation(inflexion_angle, rod_slenderness, shape_factor, fu_over_E, omega=0.0) -> SemiwaveUtilisation:
    """Utilisation of the section ``omega`` of an elastica semi-wave (eq. 93).

    Parameters (broadcast together)
    ----------
    inflexion_angle: theta0 [rad], |theta0| < pi.
    rod_slenderness: lambda_bar [-] (eq. 91), > 0.
    shape_factor:    Psi [-] (eq. 90), > 0 (0.25 solid circle, 0.333 rectangle).
    fu_over_E:       fu / E [-], > 0.
    omega:           Love's section parameter [rad] (0 = crown / midspan of the semi-wave).
    """
    lam = np.asarray(rod_slenderness, dtype=float)
    _check_positive("rod_slenderness", lam)
    a, b = _coefficients(inflexion_angle, shape_factor, fu_over_E, omega)
    axial = a / lam**2
    bending = b / lam
    return SemiwaveUtilisation(total=axial + bending, axial=np.asarray(axial), bending=np.asarray(bending))


def midspan_utilisation(inflexion_angle, rod_slenderness, shape_factor, fu_over_E) -> np.ndarray:
    """Utilisation at the crown of the semi-wave, eq. 94, written out independently of eq. 93:

    ``4 K^2 / (pi^2 lambda^2) + 4 k K / pi sqrt(E/fu) / (sqrt(Psi) lambda)``.
    """
    k = elastica_modulus(inflexion_angle)
    lam = np.asarray(rod_slenderness, dtype=float)
    psi = np.asarray(shape_factor, dtype=float)
    ratio = np.asarray(fu_over_E, dtype=float)
    _check_positive("rod_slenderness", lam)
    _check_positive("shape_factor", psi)
    _check_positive("fu_over_E", ratio)
    K = ellipk(k**2)
    return 4.0 / np.pi**2 * K**2 / lam**2 + 4.0 * np.abs(k) * K / np.pi / np.sqrt(ratio) / np.sqrt(psi) / lam


def axial_share(inflexion_angle, rod_slenderness, shape_factor, fu_over_E, omega=0.0) -> np.ndarray:
    """Share of the axial term in the utilisation (Fig. 40), in [0, 1].

    At the crown it is ``1 / (1 + pi k lambda sqrt(E/fu) / (K sqrt(Psi)))``: 1 for theta0 -> 0 and
    decreasing with theta0 while ``k / K(k)`` increases, i.e. for theta0 up to about 1.985 rad
    (113.7 deg, k = 0.8375), where ``2 K (1 - k^2) = E(k)``; beyond that the axial share grows again.
    """
    return semiwave_utilisation(inflexion_angle, rod_slenderness, shape_factor, fu_over_E, omega).axial_share


def min_rod_slenderness(
    inflexion_angle, shape_factor, fu_over_E, utilisation_limit=DEFAULT_ACTIVATION_LIMIT, omega=0.0
) -> np.ndarray:
    """Smallest rod slenderness whose semi-wave utilisation does not exceed ``utilisation_limit`` (eq. 95).

    ``U(lambda) = a / lambda^2 + b / lambda`` is strictly decreasing in lambda > 0, so the bound is
    the unique positive root of ``U lambda^2 - b lambda - a = 0``:

        lambda_min = (b + sqrt(b^2 + 4 a U)) / (2 U)

    (exact; no cancellation because b >= 0).  Returns an array of the broadcast shape [-].
    """
    limit = np.asarray(utilisation_limit, dtype=float)
    _check_positive("utilisation_limit", limit)
    a, b = _coefficients(inflexion_angle, shape_factor, fu_over_E, omega)
    if np.any((a == 0.0) & (b == 0.0)):
        raise DesignError("the section carries no force (omega at an inflexion of a theta0 = 90 deg wave)", key="omega")
    return (b + np.sqrt(b * b + 4.0 * a * limit)) / (2.0 * limit)
