"""Cross-section and cable properties (thesis ch. 5, eqs. 90, 91, 97).

Pure functions and frozen dataclasses, SI units throughout (m, m^2, m^4, Pa, N).

Sections
--------
- :func:`chs` circular hollow section from the outer diameter and either the inner diameter or the
  wall thickness;
- :func:`rectangle` (b x h, bending about the axis parallel to b) and :func:`solid_circle`.

Each returns a :class:`Section` with area ``A``, second moment ``I`` (bending axis), polar/torsion
constant ``J``, elastic modulus ``W = I / r`` (r = distance from the neutral axis to the outermost
fibre), shear area ``A_shear`` and the shape factor ``psi = I / (A r^2)`` (eq. 90).

Shape factors (Table 22): rectangle 1/3, solid circle 1/4, CHS ``(1 + (Di/De)^2) / 4`` (0.3125 for
Di/De = 0.5). Table 22 also prints 0.55 and 0.71 for circular hollow sections; a circular tube cannot
exceed 0.5 (thin-wall limit), so those two numbers are not reproduced (see thesis_tables.yaml).

Slenderness
-----------
- rod slenderness (eq. 91): ``lambda_bar = l / pi * sqrt(A / I) * sqrt(fu / E)``;
- cable slenderness (eq. 97): ``lambda_c = s / d * sqrt(fus / Es)``.

Wire ropes
----------
:class:`WireRope` takes the nominal (external equivalent) diameter ``d``; its metallic area is
``fill_factor * pi d^2 / 4``. Fill factor default 1.0 reproduces the thesis, which sizes cables by
the external equivalent diameter only (eq. 97) and does not state a fill factor; typical 7x19 ropes
have a metallic fill factor of about 0.5-0.6 (set ``fill_factor`` accordingly). The effective modulus
(thesis: 105-110 GPa) and the breaking strength ``F_break = spinning_factor * fus * A_metal`` are
properties of the rope.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bendact_cli.errors import DesignError

__all__ = [
    "Section",
    "chs",
    "chs_from_slenderness",
    "rectangle",
    "solid_circle",
    "section_from_stiffness",
    "shape_factor_chs",
    "rod_slenderness",
    "cable_slenderness",
    "cable_diameter_from_slenderness",
    "WireRope",
]


@dataclass(frozen=True)
class Section:
    """A solid or hollow cross-section (SI units).

    Attributes
    ----------
    kind: "chs", "rectangle", "solid_circle" or "stiffness" (given by EI, EA only)
    A: area [m^2]; I: second moment about the bending axis [m^4]; J: torsion constant [m^4];
    r: distance from the neutral axis to the outermost fibre [m] (NaN if unknown);
    A_shear: shear area for the in-plane shear [m^2];
    dims: the defining dimensions (e.g. {"De": .., "Di": ..}) [m].
    """

    kind: str
    A: float
    I: float  # noqa: E741 - engineering symbol
    J: float
    r: float
    A_shear: float
    dims: dict

    @property
    def W(self) -> float:
        """Elastic section modulus I / r [m^3]."""
        return self.I / self.r

    @property
    def psi(self) -> float:
        """Shape factor Psi = I / (A r^2) (eq. 90) [-]."""
        return self.I / (self.A * self.r**2)

    @property
    def radius_of_gyration(self) -> float:
        """sqrt(I / A) [m]."""
        return float(np.sqrt(self.I / self.A))

    def ultimate_axial(self, fu: float) -> float:
        """N_u = fu A [N] (no buckling reduction, eq. 87)."""
        return fu * self.A

    def ultimate_moment(self, fu: float) -> float:
        """M_u = fu W [N m] (elastic, eq. 87)."""
        return fu * self.W

    def mass_per_length(self, density: float) -> float:
        """Mass per unit length [kg/m] for a density [kg/m^3]."""
        return density * self.A


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not np.isfinite(value) or value <= 0.0:
        raise DesignError(f"{name} must be a positive number, got {value!r}", key=name)
    return value


def chs(De: float, Di: float | None = None, t: float | None = None) -> Section:
    """Circular hollow section from the outer diameter ``De`` [m] and ``Di`` [m] or wall ``t`` [m].

    Shear area: thin/thick tube shear coefficient 0.5 A (Timoshenko, thin wall), a modelling choice.
    """
    De = _positive("De", De)
    if (Di is None) == (t is None):
        raise DesignError("give exactly one of Di or t for a circular hollow section", key="Di")
    if t is not None:
        t = _positive("t", t)
        Di = De - 2.0 * t
    Di = float(Di)
    if not (0.0 <= Di < De):
        raise DesignError(f"inner diameter {Di!r} m must satisfy 0 <= Di < De = {De!r} m", key="Di")
    A = np.pi / 4.0 * (De**2 - Di**2)
    I = np.pi / 64.0 * (De**4 - Di**4)  # noqa: E741
    return Section("chs", float(A), float(I), float(2.0 * I), De / 2.0, float(0.5 * A), {"De": De, "Di": Di})


def shape_factor_chs(Di_over_De: float) -> float:
    """Psi of a circular hollow section, (1 + (Di/De)^2) / 4 (eq. 90)."""
    return (1.0 + Di_over_De**2) / 4.0


def rectangle(b: float, h: float) -> Section:
    """Rectangle of width ``b`` [m] and depth ``h`` [m], bending about the axis parallel to b."""
    b = _positive("b", b)
    h = _positive("h", h)
    A = b * h
    I = b * h**3 / 12.0  # noqa: E741
    a, c = max(b, h), min(b, h)
    J = a * c**3 * (1.0 / 3.0 - 0.21 * c / a * (1.0 - c**4 / (12.0 * a**4)))
    return Section("rectangle", A, I, float(J), h / 2.0, 5.0 / 6.0 * A, {"b": b, "h": h})


def solid_circle(D: float) -> Section:
    """Solid circular section of diameter ``D`` [m]."""
    D = _positive("D", D)
    A = np.pi * D**2 / 4.0
    I = np.pi * D**4 / 64.0  # noqa: E741
    return Section("solid_circle", float(A), float(I), float(2 * I), D / 2.0, 0.9 * float(A), {"D": D})


def section_from_stiffness(EI: float, EA: float, E: float, r: float = float("nan")) -> Section:
    """A section known only by its stiffnesses EI [N m^2], EA [N] and modulus E [Pa]."""
    EI = _positive("EI", EI)
    EA = _positive("EA", EA)
    E = _positive("E", E)
    A = EA / E
    return Section("stiffness", A, EI / E, 2 * EI / E, float(r), 0.5 * A, {})


def rod_slenderness(segment_length, A, I, fu, E):  # noqa: E741
    """Rod slenderness eq. 91: l / pi * sqrt(A / I) * sqrt(fu / E) [-] (array-friendly)."""
    return np.asarray(segment_length) / np.pi * np.sqrt(np.asarray(A) / np.asarray(I)) * np.sqrt(
        np.asarray(fu) / np.asarray(E))


def chs_from_slenderness(lambda_bar: float, Di_over_De: float, segment_length: float, fu: float, E: float) -> Section:
    """CHS with a given rod slenderness (eq. 91) and Di/De: De = 4 s sqrt(fu/E) / (pi lambda sqrt(1+rho^2))."""
    lam = _positive("rod_slenderness", lambda_bar)
    rho = float(Di_over_De)
    if not 0.0 <= rho < 1.0:
        raise DesignError(f"Di/De must be in [0, 1), got {rho!r}", key="Di_over_De")
    De = 4.0 * segment_length * np.sqrt(fu / E) / (np.pi * lam * np.sqrt(1.0 + rho**2))
    return chs(float(De), Di=float(rho * De))


def cable_slenderness(segment_length, d, fus, Es):
    """Cable slenderness eq. 97: s / d * sqrt(fus / Es) [-]."""
    return np.asarray(segment_length) / np.asarray(d) * np.sqrt(np.asarray(fus) / np.asarray(Es))


def cable_diameter_from_slenderness(lambda_c: float, segment_length: float, fus: float, Es: float) -> float:
    """Invert eq. 97: d = s / lambda_c * sqrt(fus / Es) [m]."""
    lam = _positive("cable_slenderness", lambda_c)
    return float(segment_length / lam * np.sqrt(fus / Es))


@dataclass(frozen=True)
class WireRope:
    """Steel wire rope by nominal diameter.

    Attributes
    ----------
    d: nominal (external equivalent) diameter [m]
    E: effective modulus [Pa] (thesis 105-110 GPa)
    fu: ultimate strength of the wires [Pa] (thesis 1570 MPa)
    fill_factor: metallic area / (pi d^2 / 4) [-] (default 1, see module docstring)
    spinning_factor: breaking force / (fu A_metal) [-] (default 1)
    density: steel density [kg/m^3]
    """

    d: float
    E: float = 110e9
    fu: float = 1570e6
    fill_factor: float = 1.0
    spinning_factor: float = 1.0
    density: float = 7850.0

    def __post_init__(self):
        _positive("cable.d", self.d)
        _positive("cable.E", self.E)
        _positive("cable.fu", self.fu)
        if not 0.0 < self.fill_factor <= 1.0:
            raise DesignError(f"fill_factor must be in (0, 1], got {self.fill_factor!r}", key="fill_factor")
        if not 0.0 < self.spinning_factor <= 1.0:
            raise DesignError(f"spinning_factor must be in (0, 1], got {self.spinning_factor!r}",
                              key="spinning_factor")

    @property
    def area(self) -> float:
        """Metallic area [m^2]."""
        return self.fill_factor * np.pi * self.d**2 / 4.0

    @property
    def EA(self) -> float:
        """Axial stiffness [N]."""
        return self.E * self.area

    @property
    def breaking_force(self) -> float:
        """Minimum breaking force [N]."""
        return self.spinning_factor * self.fu * self.area

    @property
    def mass_per_length(self) -> float:
        """[kg/m]."""
        return self.density * self.area

    def slenderness(self, segment_length: float) -> float:
        """Cable slenderness (eq. 97) for a rod segment length s [m]."""
        return float(cable_slenderness(segment_length, self.d, self.fu, self.E))
