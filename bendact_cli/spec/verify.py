"""Spec of ``bendact verify``: a planar tied arch, its activation, load cases and check limits.

Every quantity accepts an SI number or a string with a unit ("4 m", "30 GPa", "2.475 kN").
See the README section ``## bendact verify`` for the full key list and an example.
"""

from __future__ import annotations

from typing import Annotated, Literal, Optional

from pydantic import Field, field_validator, model_validator

from bendact_cli.spec.common import SpecModel
from bendact_cli.spec.units import (Dimensionless, Force, ForcePerLength, Length, NonNegativeForce,
                                    PositiveAxialStiffness, PositiveForce, PositiveDimensionless, PositiveFlexuralStiffness,
                                    PositiveLength, PositivePressure, PositiveStress, Density,
                                    NonNegativeMassPerLength, PositiveTime)

__all__ = ["VerifySpec"]


class RodSection(SpecModel):
    """Rod cross-section: a CHS by De and Di or t; a CHS by rod slenderness (eq. 91) and Di/De;
    a rectangle b x h; a solid circle D; or stiffnesses EI, EA (GA optional).

    With a ``design_json`` the bending stiffness may be left to the design: ``{shape: chs, t_over_R}``
    (a CHS sized for the design's EI) or ``{shape: stiffness, EA}`` without EI."""

    shape: Literal["chs", "chs_slenderness", "rectangle", "solid_circle", "stiffness"] = "chs"
    De: Optional[PositiveLength] = None
    Di: Optional[Length] = None
    t: Optional[PositiveLength] = None
    t_over_R: Optional[PositiveDimensionless] = Field(None, description="wall thickness / outer radius (with EI)")
    rod_slenderness: Optional[PositiveDimensionless] = None
    Di_over_De: Optional[Dimensionless] = None
    b: Optional[PositiveLength] = None
    h: Optional[PositiveLength] = None
    D: Optional[PositiveLength] = None
    EI: Optional[PositiveFlexuralStiffness] = None
    EA: Optional[PositiveAxialStiffness] = None
    GA: Optional[PositiveAxialStiffness] = None

    @model_validator(mode="after")
    def _complete(self):
        need = {"chs": (("De",),), "chs_slenderness": (("rod_slenderness", "Di_over_De"),),
                "rectangle": (("b", "h"),), "solid_circle": (("D",),), "stiffness": (("EI",),)}[self.shape]
        for keys in need:
            for k in keys:
                if getattr(self, k) is None and not (self.shape == "chs" and self.t_over_R is not None) \
                        and not (self.shape == "stiffness" and k == "EI"):
                    raise ValueError(f"shape {self.shape!r} needs {', '.join(keys)}")
        if self.shape == "chs" and self.De is not None and (self.Di is None) == (self.t is None):
            raise ValueError("a chs needs exactly one of Di or t (or give EI and t_over_R instead of De)")
        if self.shape == "chs" and self.De is None and self.t_over_R is None:
            raise ValueError("a chs needs De (with Di or t) or t_over_R (with EI, or EI from design_json)")
        return self

    @property
    def EI_from_design(self) -> bool:
        """True when the section leaves EI to the design_json (a CHS by t_over_R, or stiffnesses, without EI)."""
        return self.EI is None and ((self.shape == "chs" and self.De is None) or self.shape == "stiffness")


class RodMaterial(SpecModel):
    E: PositiveStress = 30e9
    fu: PositiveStress = 500e6
    G: Optional[PositiveStress] = Field(None, description="shear modulus (default E / 2.6)")
    density: Density = 1900.0


class RodSpec(SpecModel):
    length: Optional[PositiveLength] = Field(None, description="developed length L (default: the design_json's)")
    section: RodSection
    material: RodMaterial = RodMaterial()
    self_weight: bool = False


class DeviatorSpec(SpecModel):
    """Deviator positions (arc length along the rod) and lengths, in rod order."""

    positions: list[Length] = Field(min_length=1)
    lengths: list[PositiveLength] = Field(min_length=1)
    joint: Literal["pinned", "rigid"] = "pinned"
    EA: Optional[PositiveAxialStiffness] = None
    EI: Optional[PositiveFlexuralStiffness] = None

    @model_validator(mode="after")
    def _same_count(self):
        if len(self.positions) != len(self.lengths):
            raise ValueError(f"{len(self.positions)} positions but {len(self.lengths)} lengths")
        return self


class CableSpec(SpecModel):
    """Wire rope: nominal diameter, or a cable-to-rod slenderness ratio (eq. 97 / 91)."""

    diameter: Optional[PositiveLength] = None
    slenderness_ratio: Optional[PositiveDimensionless] = Field(
        None, description="cable slenderness / rod slenderness (thesis ch. 5-6); sets the diameter")
    E: PositiveStress = 110e9
    fu: PositiveStress = 1570e6
    fill_factor: PositiveDimensionless = 1.0
    spinning_factor: PositiveDimensionless = 1.0
    # no ``type`` (rope construction) key: nothing reads it, and an input that changes nothing misleads

    @model_validator(mode="after")
    def _one_size(self):
        if (self.diameter is None) == (self.slenderness_ratio is None):
            raise ValueError("give exactly one of diameter or slenderness_ratio")
        return self


class ActivationSpec(SpecModel):
    """Activation by cable forces: T0 (outer) and the inner family forces, or targets."""

    T0: Optional[NonNegativeForce] = Field(None, description="outer cable force (initial guess with rise_to_span)")
    inner_forces: Optional[list[NonNegativeForce]] = Field(
        None, description="forces of the inner cable families T1, T2, ... (guesses when perpendicular)")
    perpendicular: bool = True
    rise_to_span: Optional[PositiveDimensionless] = None

    @model_validator(mode="after")
    def _something(self):
        if self.T0 is None and self.rise_to_span is None:
            raise ValueError("give T0, or a rise_to_span target")
        return self


class LineLoadSpec(SpecModel):
    q: ForcePerLength = Field(description="downward line load per developed length [N/m]")
    start: Length = 0.0
    end: Optional[Length] = None


class PointLoadSpec(SpecModel):
    force: Force
    at: Length


class ExtraCase(SpecModel):
    name: str
    kind: Literal["sls", "uls", "other"] = "other"
    line_loads: list[LineLoadSpec] = []
    point_loads: list[PointLoadSpec] = []
    removed_cables: list[int] = Field([], description="cables removed in this stage (0 = first outer cable)")


class LoadsSpec(SpecModel):
    """EN 1991-2 pedestrian load model as in the thesis (defaults) plus optional extra cases."""

    q_k: PositivePressure = 5e3
    loaded_width_fraction: PositiveDimensionless = 0.1
    sls_factor: PositiveDimensionless = 0.4
    uls_factor: PositiveDimensionless = 1.35
    sls_patterns: list[Literal["symmetric", "half_span"]] = ["symmetric", "half_span"]
    uls_patterns: list[Literal["symmetric", "half_span"]] = ["symmetric"]
    self_weight_factor_sls: Dimensionless = 1.0
    self_weight_factor_uls: Dimensionless = 1.35
    extra_cases: list[ExtraCase] = []


class ChecksSpec(SpecModel):
    activation_limit: PositiveDimensionless = 0.3
    material_factor: PositiveDimensionless = 1.0
    cable_min_activation: Dimensionless = 0.10
    cable_max_sls: PositiveDimensionless = 0.70
    cable_max_uls: PositiveDimensionless = 1.0
    rod_max_uls: PositiveDimensionless = 1.0
    deflection_ratio: PositiveDimensionless = Field(1200.0, description="deflection limit = L / ratio")
    deflection_reference: Literal["rod_length", "span"] = "rod_length"
    fu_over_E_min: PositiveDimensionless = 2.5
    max_gradient: PositiveDimensionless = 0.06
    utilisation_at: Literal["max", "midspan"] = "max"


class SupportSpec(SpecModel):
    """A support: ``pin`` (ux, uy) or ``roller`` (uy) at an arc length ``at`` on the rod or at deviator tip ``tip``."""

    kind: Literal["pin", "roller"]
    at: Optional[Length] = None
    tip: Optional[int] = Field(None, ge=0)

    @model_validator(mode="after")
    def _one_place(self):
        if (self.at is None) == (self.tip is None):
            raise ValueError("give exactly one of at (arc length on the rod) or tip (deviator index)")
        return self


class MemberEndSpec(SpecModel):
    """An end of an added member: an existing node at arc length ``at`` on the rod, deviator tip ``tip``
    or the node of support ``support`` (index into ``supports``, default 0 = pin at s = 0, 1 = roller at s = L)."""

    at: Optional[Length] = None
    tip: Optional[int] = Field(None, ge=0)
    support: Optional[int] = Field(None, ge=0)

    @model_validator(mode="after")
    def _one_place(self):
        if sum(v is not None for v in (self.at, self.tip, self.support)) != 1:
            raise ValueError("give exactly one of at (arc length on the rod), tip (deviator index) or support (index)")
        return self


class AddedMemberSpec(SpecModel):
    """A strut (truss, tension + compression) or cable (tension only) inserted after activation between two
    existing nodes, stress-free in the activated geometry, active in every load case."""

    name: str = ""
    kind: Literal["strut", "cable"] = "strut"
    start: MemberEndSpec
    end: MemberEndSpec
    EA: Optional[PositiveAxialStiffness] = Field(None, description="axial stiffness (cables: default the rope EA)")
    breaking_force: Optional[PositiveForce] = Field(
        None, description="cables: breaking force for the SLS / ULS checks (default: the rope's)")
    compression_resistance: Optional[PositiveForce] = Field(
        None, description="struts: design compression (buckling) resistance N_b,Rd; checked in ULS when given")
    tension_resistance: Optional[PositiveForce] = Field(
        None, description="struts: design tension resistance N_t,Rd; checked in ULS when given")

    @model_validator(mode="after")
    def _resistances_of_the_kind(self):
        if self.kind == "strut" and self.breaking_force is not None:
            raise ValueError("breaking_force is for cables; a strut takes compression_resistance / "
                             "tension_resistance")
        if self.kind == "cable" and (self.compression_resistance is not None or self.tension_resistance is not None):
            raise ValueError("compression_resistance / tension_resistance are for struts; a cable takes "
                             "breaking_force")
        return self


class MeshSpec(SpecModel):
    elements_per_segment: int = Field(8, ge=1, le=200)


class SolverSpec(SpecModel):
    tol: Annotated[PositiveDimensionless, Field(ge=1e-14)] = 1e-8  # double precision reaches ~1e-15
    max_iterations: int = Field(25, ge=1, le=500)
    initial_step: PositiveDimensionless = 1.0
    min_step: PositiveDimensionless = 1.0 / 256


class DynamicsSpecSection(SpecModel):
    """Modal analysis of the activated state and pedestrian comfort (EN 1990 A2.4.3.2, Sétra / HiVoSS).

    The rod's mass is its material density x A; the cables' the rope's mass per length unless
    ``cable_mass`` is given; ``deck_mass`` is carried by the rod (per developed length);
    ``deck_width``: the crowd's width (default the loaded width ``loads.loaded_width_fraction`` x L)."""

    modes: int = Field(6, ge=1, le=200)
    mass: Literal["consistent", "lumped"] = "consistent"
    deck_mass: NonNegativeMassPerLength = Field(0.0, description="deck mass per developed rod length [kg/m]")
    cable_mass: Optional[NonNegativeMassPerLength] = Field(None, description="default: the rope's mass per length")
    deviator_mass: NonNegativeMassPerLength = 0.0
    damping_ratio: Annotated[Dimensionless, Field(gt=0, lt=0.2)] = Field(
        0.01, description="modal damping ratio (GFRP: a project value; Sétra gives none for FRP)")
    pedestrian_class: Literal["I", "II", "III", "IV"] = "II"
    deck_width: Optional[PositiveLength] = None


class ImperfectionSpec(SpecModel):
    """Geometric imperfection in the shape of a buckling mode (EN 1993-1-1 5.3.2(11): the elastic critical
    buckling mode as the shape of the equivalent imperfection). ``mode``: the case's linear buckling mode
    number (1 = the first); ``amplitude``: its peak translation, a length ("13 mm") or "L/<n>" with L the
    developed rod length (e.g. "L/300")."""

    mode: int = Field(1, ge=1, le=20)
    amplitude: str | float = "L/300"

    @field_validator("amplitude")
    @classmethod
    def _amplitude(cls, a):
        from bendact_cli.spec.units import parse_quantity

        if isinstance(a, str) and a.replace(" ", "").upper().startswith("L/"):
            try:
                n = float(a.replace(" ", "")[2:])
            except ValueError:
                n = -1.0
            if not n > 0:
                raise ValueError(f"amplitude {a!r}: give 'L/<positive number>' or a length such as '13 mm'")
            return a
        v = parse_quantity(a, "length")
        if not v > 0:
            raise ValueError(f"amplitude must be positive (got {a!r})")
        return float(v)

    def value(self, rod_length: float) -> float:
        """The amplitude [m] for a rod of developed length ``rod_length`` [m]."""
        a = self.amplitude
        if isinstance(a, str):
            return float(rod_length) / float(a.replace(" ", "")[2:])
        return float(a)


class StabilitySpec(SpecModel):
    """Geometrically nonlinear stability of the load cases: each case (``cases``: the ULS ones, or all) is
    followed by arc length (Crisfield) from the erected state, on the structure built with ``imperfection``
    (none: the perfect one), up to ``max_load_factor`` x the case's load or its first limit point."""

    path_following: Literal["arc_length"] = "arc_length"
    max_load_factor: Annotated[PositiveDimensionless, Field(gt=1.0, le=1000.0)] = 10.0
    imperfection: Optional[ImperfectionSpec] = None
    cases: Literal["uls", "all"] = "uls"
    max_steps: int = Field(200, ge=5, le=5000)


class VerifyCableLossSpec(SpecModel):
    """Sudden loss of cables from a load case (thesis ch. 7 leaves it open; issue #15): each cable in turn (or
    the listed ones, 0 = the first outer cable) is removed from the case's loaded state by a nonlinear stage of
    the staged engine (its pull released, and x ``factor``: the pseudo-static dynamic amplification), plus a
    linear Newmark response for the amplification itself."""

    case: str = Field("uls_symmetric", description="the load case the cables are lost from")
    cables: list[int] | Literal["each"] = "each"
    factor: Annotated[Dimensionless, Field(ge=1.0, le=3.0)] = 2.0
    damping_ratio: Annotated[Dimensionless, Field(ge=0, lt=0.2)] = 0.01
    duration: Optional[PositiveTime] = Field(None, description="Newmark history (default 5 T1 of the damaged arch)")
    dt: Optional[PositiveTime] = Field(None, description="Newmark step (default T1 / 100)")


class VerifySpec(SpecModel):
    """Top level of a verify spec.

    ``design_json``: optional path (relative to the spec) of an ``archgen`` design.json giving the rod
    length, the rod's EI, the deviator positions/lengths and the cable forces; keys given here override
    it. ``design_shape_tolerance``: largest admissible distance of the activated rod joints (ends,
    deviator nodes) and deviator tips from the design's, as a fraction of the rod length (checked when
    the design's cable forces are used, i.e. without an activation block).
    """

    name: str = "tied_arch"
    design_json: Optional[str] = None
    design_shape_tolerance: PositiveDimensionless = Field(
        0.01, description="activated shape vs design_json: max joint / tip distance over the rod length")
    rod: RodSpec
    deviators: Optional[DeviatorSpec] = None
    cables: CableSpec
    supports: Optional[list[SupportSpec]] = Field(None, description="default: pin at s = 0, roller at s = L")
    added_members: list[AddedMemberSpec] = Field([], description="members inserted after activation")
    activation: Optional[ActivationSpec] = None
    loads: LoadsSpec = LoadsSpec()
    checks: ChecksSpec = ChecksSpec()
    mesh: MeshSpec = MeshSpec()
    solver: SolverSpec = SolverSpec()
    dynamics: Optional[DynamicsSpecSection] = Field(None, description="modes and comfort of the activated state")
    buckling: bool = Field(False, description="linear buckling multiplier of every load case (EN 1993-1-1 5.2.1)")
    cable_loss: Optional[VerifyCableLossSpec] = Field(None, description="sudden loss of cables from a load case")
    stability: Optional[StabilitySpec] = Field(
        None, description="path following (arc length) of the load cases, optionally imperfect: limit load factors")

    @model_validator(mode="after")
    def _geometry_source(self):
        if self.design_json is None and (self.deviators is None or self.activation is None):
            raise ValueError("give deviators and activation (or a design_json from archgen)")
        if self.design_json is None and self.rod.length is None:
            raise ValueError("rod.length is required (it can only be omitted with a design_json)")
        if self.design_json is None and self.rod.section.EI_from_design:
            raise ValueError("rod.section needs its size or EI (EI can only be omitted with a design_json)")
        return self
