"""Spec of ``bendact prototype``: the two-arch GFRP footbridge of thesis ch. 7.

Every quantity accepts an SI number or a string with a unit ("4.90 m", "35 GPa", "7.18 mm^2",
"0.2 kN/m^2", "20 kg"). See the README section ``## bendact prototype`` for the keys and
``configs/prototype_ch7.yaml`` for the thesis case. Defaults are the thesis prototype.
"""

from __future__ import annotations

from typing import Annotated, Literal, Optional

from pydantic import Field

from bendact_cli.spec.common import SpecModel
from bendact_cli.spec.units import (Area, Density, Dimensionless, Mass, NonNegativeMassPerLength, PositiveDimensionless,
                                    PositiveLength, PositiveStress, PositiveTime, Pressure)

__all__ = ["PrototypeSpec", "params_from_spec"]


class RodSection(SpecModel):
    D: PositiveLength = 0.050
    t: PositiveLength = 0.0035


class RodMaterial(SpecModel):
    E: PositiveStress = 35e9
    G: PositiveStress = Field(3e9, description="shear modulus of the GFRP (not in the thesis: an assumption)")
    fu: PositiveStress = 500e6
    gamma: PositiveDimensionless = Field(3.0, description="material factor: fud = fu / gamma")
    density: Density = 1900.0


class RodSpec(SpecModel):
    length: PositiveLength = 4.90
    section: RodSection = RodSection()
    material: RodMaterial = RodMaterial()
    n_elements: int = Field(24, ge=8, description="GEM elements per rod (a multiple of 4)")


class DeviatorSpec(SpecModel):
    hm_vertical: PositiveLength = Field(0.5, description="vertical projection of the midspan deviator (stage a)")
    hq_over_hm: PositiveDimensionless = 0.75


class WidthSpec(SpecModel):
    stage_a: PositiveLength = Field(1.0, description="distance between the rods at stage a (rod level)")
    quarters: PositiveLength = Field(1.0, description="reached at the quarter sections (stage c)")
    ends: PositiveLength = Field(0.8, description="reached at the rod ends (stage e)")


class ActivationSpec(SpecModel):
    rise_to_span: PositiveDimensionless = Field(0.06, description="f/a of each arch in its plane after stage b")


class CableSpec(SpecModel):
    E: PositiveStress = 105e9
    area: Area = Field(7.18e-6, gt=0, description="metallic area of the 7x7 d = 4 mm rope")
    fu: PositiveStress = 1570e6
    density: Density = 7850.0


class StrutSpec(SpecModel):
    D: PositiveLength = 0.022
    t: PositiveLength = 0.0025
    E: PositiveStress = 210e9
    fy: PositiveStress = 275e6
    density: Density = 7850.0
    buckling_alpha: PositiveDimensionless = Field(0.49, description="EN 1993-1-1 imperfection factor (curve c)")
    gamma_M1: PositiveDimensionless = 1.0


class PalletSpec(SpecModel):
    count: int = Field(4, ge=1)
    length: PositiveLength = 1.2
    width: PositiveLength = 0.8
    dead_load: Pressure = Field(200.0, ge=0)


class LoadCaseSpec(SpecModel):
    name: str
    pallets: list[int] = Field(min_length=1, description="indices of the loaded pallets, 0 at x = 0")
    bags: int = Field(10, ge=0)
    bag_mass: Mass = Field(20.0, ge=0)
    side: Literal["both", "left", "right"] = "both"


class MemberSpec(SpecModel):
    """An extra member inserted stress free in an erection stage, between named nodes (labels as in
    stages.csv: rod_left.12, tip_right.q1, cable_joint.mid, ...)."""

    name: str
    kind: Literal["strut", "cable"] = "strut"
    nodes: list[tuple[str, str]] = Field(min_length=1)
    stage: Literal["c", "d", "e"] = "e"


class LayoutSpec(SpecModel):
    """The layout assumptions where the thesis does not fix the SOFiSTiK model (README "bendact
    prototype", Modelling; alternatives tested in tests/verification/test_ch7_prototype.py)."""

    links_stage: Literal["c", "d"] = Field(
        "d", description="stage the quarter cable-level links are inserted in: with the midspan strut (c) or with "
                         "the quarter struts (d)")
    link_length: Literal["stress_free", "cell_shape"] = Field(
        "cell_shape", description="quarter links stress free as placed, or of the length that makes the quarter "
                                  "frames the midspan triangle cut at the quarter tips (deviators parallel)")
    braces: str = Field(
        "quarters+deck", description="stage e's braces (struts), '+'-joined: quarters (X in the quarter frames), "
                                     "deck (X in the deck bays), ends (X in the end bays' bottom faces); or none")
    bearings: Literal["roller", "pinned"] = Field(
        "roller", description="bearings at x = L: uy, uz held (roller, a tied arch) or ux too (pinned, an arch)")
    erection_hold: Literal["until_erected", "released_at_c"] = Field(
        "until_erected", description="the midspan erection holds kept until the bearings take over, or the "
                                     "cable joint's vertical hold released at c (no hyperstatic hold reaction)")


class SolverSpec(SpecModel):
    tol: PositiveDimensionless = 1e-10
    max_iterations: int = Field(25, ge=1)
    min_step: PositiveDimensionless = Field(1.0 / 256, le=1.0)


class JointMassSpec(SpecModel):
    """Mass of one custom steel joint (thesis 7.4.1, Figs. 84-85; the thesis gives no masses).
    Defaults, an ASSUMPTION from the joints of Fig. 85: on the rod (incl. the rod ends) a sleeve
    CHS 60.3 x 4 x 120 mm around the 50 mm rod (0.67 kg) with two gusset plates 100 x 60 x 5 mm
    (0.47 kg) ~ 1.1 kg; at cable level a plate 120 x 80 x 6 mm (0.45 kg) with pins ~ 0.55 kg."""

    rod_level: Mass = Field(1.1, ge=0)
    cable_level: Mass = Field(0.55, ge=0)


class FabricationSpec(SpecModel):
    """Fabrication outputs: ``drawing`` writes drawing.dxf (plan, elevation, sections at the
    deviators); ``joint_mass`` per custom steel joint, added to bill_of_materials.csv."""

    drawing: bool = True
    joint_mass: JointMassSpec = JointMassSpec()


class DynamicsSpec(SpecModel):
    """Modes of the erected footbridge and pedestrian comfort (EN 1990 A2.4.3.2, Sétra / HiVoSS)."""

    modes: int = Field(10, ge=1, le=200)
    mass: Literal["consistent", "lumped"] = "consistent"
    deck_mass: NonNegativeMassPerLength = Field(0.0, description="deck mass per metre of bridge (both rods)")
    damping_ratio: Annotated[Dimensionless, Field(gt=0, lt=0.2)] = 0.01
    pedestrian_class: Literal["I", "II", "III", "IV"] = "II"
    deck_width: Optional[PositiveLength] = Field(None, description="crowd width (default widths.quarters)")


class CableLossSpec(SpecModel):
    """Sudden loss of cables from a load case state: nonlinear static (released pull, and x ``factor``) and a
    linear Newmark response (dynamic amplification)."""

    case: str = Field("symmetric", description="the load case (or stage) the cables are lost from")
    cables: list[str] = Field(["each"], min_length=1, description="'name[k]', 'name' (all its elements), 'each'")
    factor: Annotated[Dimensionless, Field(ge=1.0, le=3.0)] = 2.0
    damping_ratio: Annotated[Dimensionless, Field(ge=0, lt=0.2)] = 0.01
    duration: Optional[PositiveTime] = Field(None, description="Newmark history length (default 5 T1 of the "
                                                                "damaged structure)")
    dt: Optional[PositiveTime] = Field(None, description="Newmark step (default T1 / 100)")


class PrototypeSpec(SpecModel):
    rod: RodSpec = RodSpec()
    deviators: DeviatorSpec = DeviatorSpec()
    widths: WidthSpec = WidthSpec()
    activation: ActivationSpec = ActivationSpec()
    cables: CableSpec = CableSpec()
    struts: StrutSpec = StrutSpec()
    pallets: PalletSpec = PalletSpec()
    load_cases: list[LoadCaseSpec] = Field(default_factory=lambda: [
        LoadCaseSpec(name="symmetric", pallets=[1, 2]), LoadCaseSpec(name="non_symmetric", pallets=[0, 1]),
        LoadCaseSpec(name="torsional", pallets=[1, 2], side="left")])
    diagonals: Literal["deck", "arches", "both", "ends", "all"] = Field(
        "arches", description="stage e's diagonal cables: X's in the arches' inner panels (arches), in the deck "
                              "bays (deck), both, in the end bays' bottom faces (ends), or all three")
    layout: LayoutSpec = LayoutSpec()
    extra_members: list[MemberSpec] = Field(default_factory=list)
    anchor_distance: PositiveLength = Field(50.0, description="virtual cables' anchors outwards of the rods")
    solver: SolverSpec = SolverSpec()
    figures: bool = True
    fabrication: FabricationSpec = FabricationSpec()
    dynamics: Optional[DynamicsSpec] = Field(None, description="modes and comfort of the erected state")
    buckling: bool = Field(False, description="linear buckling multiplier of every load case (EN 1993-1-1 5.2.1)")
    cable_loss: Optional[CableLossSpec] = Field(None, description="sudden loss of cables from a load case")


def params_from_spec(spec: PrototypeSpec):
    """The engine's PrototypeParams of a validated spec."""
    from bendact_cli.design.prototype import ExtraMember, PrototypeParams, SandbagCase

    r, m = spec.rod, spec.rod.material
    names = [c.name for c in spec.load_cases]
    dup = next((n for n in names if names.count(n) > 1 or n in ("self_weight", "pallets")), None)
    if dup is not None:
        from bendact_cli.errors import SpecError

        raise SpecError(f"load case name {dup!r} is used twice or reserved (self_weight, pallets)", key="load_cases")
    return PrototypeParams(
        rod_length=r.length, rod_D=r.section.D, rod_t=r.section.t, rod_E=m.E, rod_G=m.G, rod_fu=m.fu,
        rod_gamma=m.gamma, rod_density=m.density, n_elements=r.n_elements,
        hm_vertical=spec.deviators.hm_vertical, hq_over_hm=spec.deviators.hq_over_hm,
        width_a=spec.widths.stage_a, width_quarters=spec.widths.quarters, width_ends=spec.widths.ends,
        rise_to_span=spec.activation.rise_to_span,
        cable_E=spec.cables.E, cable_area=spec.cables.area, cable_fu=spec.cables.fu, cable_density=spec.cables.density,
        strut_D=spec.struts.D, strut_t=spec.struts.t, strut_E=spec.struts.E, strut_fy=spec.struts.fy,
        steel_density=spec.struts.density, buckling_alpha=spec.struts.buckling_alpha, gamma_M1=spec.struts.gamma_M1,
        n_pallets=spec.pallets.count, pallet_length=spec.pallets.length, pallet_width=spec.pallets.width,
        pallet_load=spec.pallets.dead_load,
        cases=tuple(SandbagCase(c.name, tuple(c.pallets), c.bags, c.bag_mass, c.side) for c in spec.load_cases),
        extra_members=tuple(ExtraMember(e.name, e.kind, tuple(tuple(p) for p in e.nodes), e.stage)
                            for e in spec.extra_members),
        diagonals=spec.diagonals, braces=spec.layout.braces, links_stage=spec.layout.links_stage,
        link_length=spec.layout.link_length, bearings=spec.layout.bearings, erection_hold=spec.layout.erection_hold,
        anchor_distance=spec.anchor_distance, tol=spec.solver.tol, max_iterations=spec.solver.max_iterations,
        min_step=spec.solver.min_step)
