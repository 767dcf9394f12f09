"""The 3D GFRP footbridge prototype of thesis ch. 7 (sections 7.2-7.3, Fig. 74, Fig. 81, app. A).

Pure engine (no printing, no files): :func:`build_footbridge` generates the structure and the
erection + load-case stages for the staged-analysis engine (:mod:`bendact_cli.mechanics.stages`),
:func:`run_footbridge` runs them and :func:`footbridge_report` reads the tables the thesis prints
(Tables 32-37) and the checks.

Coordinates: x along the span (rod ends at x = 0 and the rod's chord), y vertical (up), z transverse
(left arch at z < 0, right arch at z > 0). Units SI (m, N, Pa).

Geometry (stage a, unstressed), with what the thesis states and what it does not (assumptions)
----------------------------------------------------------------------------------------------
* two straight GFRP rods of length L = 4.90 m at y = 0, ``width_a`` = 1.0 m apart (thesis);
* three deviators per arch at L/4, L/2, 3L/4 of the rod (thesis: three equally spaced, ~1.25 m);
* deviators **inclined**: each arch lies in the plane through its rod and the common cable-level
  joint under the deck centre line; the midspan deviators of both arches end at one node (the
  "hinged joint at cable level", a shared pinned node) whose depth below the rods is the midspan
  vertical projection 0.5 m (thesis). With half width 0.5 m the deviators are at 45 deg (ASSUMPTION:
  the thesis fixes neither the inclination nor the tip positions; this reproduces Table 32 b's
  My ~ Mz, i.e. a planar arch in a 45 deg plane). Deviators are perpendicular to the rod at stage a,
  hm = |midspan deviator|, hq = 0.75 hm (thesis) in the same plane (the arches are planar at b:
  "two planar bending-active tied arches"); the quarter tips of the two arches are joined by pinned
  links at cable level ("hinged links at the level of the cable", 7.2.3): trapezoidal quarter frames,
  triangular midspan frame (Fig. 74, Fig. 82: "inclined deviators, horizontal struts between rods and
  bottom hinged links"). ``link_length`` "cell_shape" (default, ASSUMPTION): the links are made of the
  length that gives the quarter frames the midspan triangle's shape cut at the quarter tips
  (w_q - hq/hm w_a: quarter deviators parallel to the midspan ones at the final width); "stress_free":
  inserted at the tips' distance at insertion (the quarter deviators then lean to 55 deg as the rods are
  pulled out, the outer cables flatten and the deck is ~1.5 x more flexible);
* pinned ends everywhere (deviators and struts are two-node bars; joints have no eccentricity:
  ASSUMPTION, the SOFiSTiK model's joint offsets are not given);
* struts CHS 22 x 2.5 steel (deviators, rod-level horizontal struts, cable-level links, braces),
  cables 7x7 d = 4 mm with the metallic area 7.18 mm^2 the thesis's stresses imply (348.2 MPa at
  2.5 kN, 97.5 MPa at 0.70 kN: ASSUMPTION from eqs. 103, 107, 111, 115).

Erection (Fig. 81), one engine stage each (names are the table rows)
-------------------------------------------------------------------
``a``   the unstressed structure; held: the midspan rod nodes (all 6 DoFs) and the shared midspan
        cable node (translations) — thesis: "beam-end nodes of the midspan deviators fully fixed";
        (the midspan deviators are then held at both ends, as in the thesis: the activation leaves
        reactions there, 0.14 kN along each midspan deviator, the force of a deviator kept at its
        length instead of shortening by 5 micrometres; ``hold_cable_joint=False`` holds the rod end
        only — each arch is then exactly the free planar tied arch, the shared joint being in
        equilibrium with both — and holds the joint from stage c on);
``b_activation`` / ``b``  both arches activated independently (the midspan node is held, so neither
        feels the other): jacks to T_init with the quarter deviators perpendicular to the rod (inner
        family unknown), then the ACTIVATION RULE: rise-to-span f/a = ``rise_to_span`` (0.06, the
        deck's maximum gradient, thesis 7.2.4 "forces in cables adjusted to meet f/a ~ 6 %"), rise
        measured in the arch's own plane, with both cable families unknown per arch;
``c``   the cables are locked; the transverse holds (uz) of the midspan rod nodes are released (the
        other holds stay until ``erected``, symmetric, so the state stays mirror symmetric); the
        midspan horizontal strut is inserted stress free: it takes the horizontal reaction of the
        activation (Table 33 row c: "the strut at midspan only resists the horizontal component due
        to the activation of the arches"); the quarter links too if ``links_stage`` is "c".
        ``erection_hold`` "released_at_c" also releases the cable joint's vertical hold here: the
        rods' and the joint's vertical holds together are one redundant (a self-equilibrated set,
        0.2 kN at b, 0.67-0.89 kN from the quarter pull to e: it acts as a rigid vertical member between
        the joint and the rods); released, the erected state is the same to 3e-5 m and only Table 33's
        intermediate rows change;
``c_pull`` virtual cables (jacks to far anchors, ``anchor_distance`` outwards, i.e. horizontal
        transverse pulls) at the four quarter rod nodes, one unknown force, reach
        ``width_quarters`` (1 m) there (Fig. 81c);
``d``   quarter horizontal struts inserted stress free (and the quarter links, ``links_stage`` "d",
        default: 7.2.3 connects the arches "by hinged links at the level of the cable, and by means of
        horizontal members ... at the level of the rods" in one step), the quarter virtual cables
        removed (their forces released gradually);
``e_pull`` virtual cables at the four rod ends reach ``width_ends`` (0.8 m) there: pulling outwards
        to far anchors, or, when the ends are wider than that after d, inwards by one cable across
        each end (a quarter width below the activated one would need a pushing cable in c_pull and
        is bad input);
``e``   end struts inserted, end virtual cables removed, diagonal cables and braces added stress free
        (ASSUMPTIONS: ``diagonals`` "arches" (default) = an X of just-taut cables in each inner panel
        of each arch's plane, quarter rod node to the midspan cable joint and midspan rod node to the
        quarter tip, Fig. 73a's "additional diagonal members added after activation"; "deck" = an X in
        each of the four bays at rod level; "ends" = an X in each end bay's bottom face; "both" =
        arches + deck, "all"; ``braces`` (struts, "+"-joined): "deck" = an X in each deck bay
        (horizontal bracing, "to increase the torsional stiffness"), "quarters" = an X in each quarter
        frame (rod of one arch to the other's tip), "ends" = an X in the end bays' bottom faces;
        default "quarters+deck");
``erected`` supports moved to the bearings: both rod ends at x ~ 0 hold ux, uy, uz; both at x ~ L
        hold uy, uz (``bearings`` "roller", ASSUMPTION; "pinned" holds ux too: an arch on two hinges,
        whose cables then lose force under load, against Tables 34-37); the erection holds released
        gradually (their reactions, ~0.1 kN
        vertical, balance each other: the midspan deviators' mismatch); wx of the midspan rod nodes
        stays held: a CHS rod joined at its centre line spins about it at no energy cost, one
        rotation hold per rod fixes that gauge (its reaction is < 1e-3 N m).

No self-weight during erection (the thesis's self-stress state); the load cases start from
``erected``: ``self_weight``; ``pallets`` = self-weight + 0.2 kN/m^2 on four EUR pallets 1.2 x 0.8 m,
one per bay, each resting on its four corner joints (the rod nodes at the struts); the sandbag
cases = pallets + bags (20 kg each) on chosen pallets, a pallet's bags shared by its four corners
(``side`` "both"), or placed on the half of the pallet over one rod (lever rule: 3/4 to that rod's
two joints, 1/4 to the other's). Deflections of the sandbag cases are taken from the pallets state
(thesis: the dead-load deflection is not part of the active deflection).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from bendact_cli.errors import DesignError
from bendact_cli.mechanics.model import BeamSection
from bendact_cli.mechanics.sections import chs
from bendact_cli.mechanics.solvers.bordered import Combination, Distance, Perpendicular, RiseToSpan
from bendact_cli.mechanics.stages import AddMember, Jack, Stage, Support, Target, Unknown, run_stages
from bendact_cli.mechanics.structure import StructureBuilder

__all__ = ["SandbagCase", "PrototypeParams", "Footbridge", "build_footbridge", "run_footbridge",
           "footbridge_report", "rod_midspan_forces", "rod_section_forces", "fabrication_data", "buckling_resistance", "ERECTION_STAGES"]

G_ACC = 9.81   # m/s^2

# the thesis's printed numbers (Tables 32-37, eqs. 102-117, section 7.4), kN, kN m, MPa, mm; shown
# beside ours in the tables (tests check them against shared/reference/thesis_tables.yaml)
THESIS_CH7 = {
    "table32": {"b": {"N": -0.66, "My": 0.33, "Mz": 0.35, "outer_cable": 0.70, "inner_cable": 0.66},
                "e": {"N": -1.09, "My": 0.47, "Mz": 0.23, "outer_cable": 1.01, "inner_cable": 0.89}},
    "table33": {"c": {"midspan": 0.34}, "d": {"midspan": -0.16, "quarters": -0.22},
                "e": {"midspan": -0.24, "quarters": 0.10, "ends": -0.3}},
    "cases": {"pallets": {"N": -1.71, "My": 0.46, "Mz": 0.23, "outer_cable": 1.5, "inner_cable": 1.3,
                          "deflection_max": 6.0},
              "symmetric": {"N": -2.87, "My": 0.44, "Mz": 0.23, "outer_cable": 2.5, "inner_cable": 2.2,
                            "deflection_max": 12.0, "rod_stress": 126.1, "cable_stress": 348.2},
              "non_symmetric": {"N": -2.52, "My": 0.45, "Mz": 0.23, "outer_cable": 2.4, "inner_cable": 1.9,
                                "deflection_max": 7.5, "deflection_midspan": 6.1, "rod_stress": 127.2,
                                "cable_stress": 334.3},
              "torsional": {"N": -2.52, "My": 0.47, "Mz": 0.23, "outer_cable": 2.1, "inner_cable": 1.8,
                            "deflection_max": 7.6, "rotation_midspan": 2.1, "rod_stress": 130.8,
                            "cable_stress": 292.5}},
    "activation_stress": {"rod": 149.6, "cable": 97.5},
    "weight_kN": 1.2, "load_to_weight": 17.0,
}
TABLE_NUMBERS = {"pallets": 34, "symmetric": 35, "non_symmetric": 36, "torsional": 37}
ERECTION_STAGES = ("a", "b_activation", "b", "c", "c_pull", "d", "e_pull", "e", "erected")
SIDES = ("both", "left", "right")
DIAGONALS = ("deck", "arches", "both", "ends", "all")
BRACES = ("quarters", "deck", "ends")
LAYOUT_CHOICES = {"links_stage": ("c", "d"), "link_length": ("stress_free", "cell_shape"),
                  "bearings": ("roller", "pinned"), "erection_hold": ("until_erected", "released_at_c")}


@dataclass(frozen=True)
class SandbagCase:
    """A sandbag load test: ``bags`` bags of ``bag_mass`` [kg] spread over the pallets ``pallets``
    (indices 0..n_pallets-1 from x = 0), on the whole pallet (``side`` "both") or on the half over
    the left / right rod."""

    name: str
    pallets: tuple
    bags: int = 10
    bag_mass: float = 20.0
    side: str = "both"


@dataclass(frozen=True)
class ExtraMember:
    """An extra strut / cable inserted stress free at the start of erection stage ``stage`` ("c", "d"
    or "e") between nodes given by label pairs ``nodes`` ((label_a, label_b), ...)."""

    name: str
    kind: str
    nodes: tuple
    stage: str = "e"


def _default_cases():
    return (SandbagCase("symmetric", (1, 2)), SandbagCase("non_symmetric", (0, 1)),
            SandbagCase("torsional", (1, 2), side="left"))


@dataclass(frozen=True)
class PrototypeParams:
    """Parameters of the footbridge (SI). Defaults: the ch. 7 prototype (see the module docstring).

    rod: length [m], outer diameter / wall [m], E, G [Pa], fu [Pa], material factor (fud = fu/gamma),
    density [kg/m^3], elements per rod (multiple of 4); deviators: midspan vertical projection [m],
    hq/hm; widths [m] at stage a (rod level), at the quarters and at the ends after erection;
    rise_to_span: activation target [-]; cables: E [Pa], metallic area [m^2], fu [Pa], density;
    struts: D, t [m], E, fy [Pa], density, EN 1993-1-1 imperfection factor alpha (curve c: 0.49,
    cold-formed CHS), gamma_M1; pallets: count, length along the span, width [m], dead load [Pa];
    load cases; anchor_distance [m] of the virtual cables' anchors.
    """

    rod_length: float = 4.90
    rod_D: float = 0.050
    rod_t: float = 0.0035
    rod_E: float = 35e9
    rod_G: float = 3e9
    rod_fu: float = 500e6
    rod_gamma: float = 3.0
    rod_density: float = 1900.0
    n_elements: int = 24
    hm_vertical: float = 0.5
    hq_over_hm: float = 0.75
    width_a: float = 1.0
    width_quarters: float = 1.0
    width_ends: float = 0.8
    rise_to_span: float = 0.06
    cable_E: float = 105e9
    cable_area: float = 7.18e-6
    cable_fu: float = 1570e6
    cable_density: float = 7850.0
    strut_D: float = 0.022
    strut_t: float = 0.0025
    strut_E: float = 210e9
    strut_fy: float = 275e6
    steel_density: float = 7850.0
    buckling_alpha: float = 0.49
    gamma_M1: float = 1.0
    n_pallets: int = 4
    pallet_length: float = 1.2
    pallet_width: float = 0.8
    pallet_load: float = 200.0
    cases: tuple = field(default_factory=_default_cases)
    extra_members: tuple = ()
    diagonals: str = "arches"
    braces: str = "quarters+deck"
    links_stage: str = "d"
    link_length: str = "cell_shape"
    bearings: str = "roller"
    erection_hold: str = "until_erected"
    hold_cable_joint: bool = True
    anchor_distance: float = 50.0
    tol: float = 1e-10
    max_iterations: int = 25
    min_step: float = 1.0 / 256


@dataclass
class Footbridge:
    """The generated model: ``structure``, ``stages`` (erection then load cases), node index maps
    (``rod`` {"left", "right"}: (n+1,) rod nodes; ``dev_rod``, ``tips`` {side: (3,)}; ``mid_tip``;
    ``anchors``), ``joint_lines`` (5,) rod node positions of the strut lines, ``params``."""

    structure: object
    stages: list
    rod: dict
    dev_rod: dict
    tips: dict
    mid_tip: int
    anchors: dict
    joint_lines: np.ndarray
    params: PrototypeParams
    section_rod: object
    section_strut: object
    load_vectors: dict
    alternatives: dict = field(default_factory=dict)


def _check(p: PrototypeParams):
    if p.diagonals not in DIAGONALS:
        raise DesignError(f"diagonals must be one of {', '.join(DIAGONALS)}, got {p.diagonals!r}", key="diagonals")
    sets = _brace_sets(p.braces)
    if not all(k in BRACES for k in sets) or len(set(sets)) != len(sets):
        raise DesignError(f"braces must be none or {'+'.join(BRACES)} (any of them, joined by +), got {p.braces!r}",
                          key="layout.braces")
    for key, allowed in LAYOUT_CHOICES.items():
        if getattr(p, key) not in allowed:
            raise DesignError(f"{key} must be one of {', '.join(allowed)}, got {getattr(p, key)!r}", key=f"layout.{key}")
    if p.link_length == "cell_shape" and not _cell_link_length(p) > 1e-3:
        # the activated quarter sections are always wider than hq/hm w_a (the tips stay on their side of
        # the centre line), so such a width is also one the virtual cables cannot reach
        raise DesignError(f"widths.quarters {p.width_quarters:g} m is not above hq/hm x widths.stage_a = "
                          f"{p.hq_over_hm * p.width_a:g} m, below the activated quarter width: the virtual cables "
                          "would have to push (and the cell-shaped quarter links would have no length)",
                          key="widths.quarters")
    if p.n_elements < 8 or p.n_elements % 4:
        raise DesignError(f"rod.n_elements must be a multiple of 4 and >= 8, got {p.n_elements}", key="rod.n_elements")
    for key, v in (("rod.length", p.rod_length), ("deviators.hm_vertical", p.hm_vertical),
                   ("widths.stage_a", p.width_a), ("widths.quarters", p.width_quarters),
                   ("widths.ends", p.width_ends), ("activation.rise_to_span", p.rise_to_span)):
        if not v > 0:
            raise DesignError(f"{key} must be positive, got {v!r}", key=key)
    if not 0.3 <= p.hq_over_hm <= 1.2:
        raise DesignError(f"deviators.hq_over_hm must be in [0.3, 1.2], got {p.hq_over_hm}", key="deviators.hq_over_hm")
    hm = np.hypot(p.hm_vertical, p.width_a / 2)
    if p.hq_over_hm * hm * (p.width_a / 2) / hm >= p.width_a / 2 - 1e-3:
        raise DesignError("the quarter deviators reach the centre line (hq/hm too large)", key="deviators.hq_over_hm")
    for i, c in enumerate(p.cases):
        if c.side not in SIDES:
            raise DesignError(f"side must be one of {', '.join(SIDES)}, got {c.side!r}", key=f"load_cases[{i}].side")
        for k in c.pallets:
            if not 0 <= int(k) < p.n_pallets:
                raise DesignError(f"load case {c.name!r}: pallet {k} is off the deck (pallets 0..{p.n_pallets - 1})",
                                  key=f"load_cases[{i}].pallets")
        if c.bags < 0 or not c.bag_mass >= 0:
            raise DesignError("bags and bag_mass must be non-negative", key=f"load_cases[{i}].bags")
    if p.n_pallets != 4:
        raise DesignError(f"the deck has four bays between the five strut lines: one pallet each, got {p.n_pallets}",
                          key="pallets.count")
    if p.n_pallets * p.pallet_length > p.rod_length * 1.05:
        raise DesignError(f"{p.n_pallets} pallets of {p.pallet_length} m do not fit on a {p.rod_length} m deck",
                          key="pallets.count")


def build_footbridge(p: PrototypeParams = PrototypeParams()) -> Footbridge:
    """The structure at stage a and the stage list (see the module docstring)."""
    _check(p)
    n = p.n_elements
    L = p.rod_length
    rod_sec = chs(p.rod_D, t=p.rod_t)
    st_sec = chs(p.strut_D, t=p.strut_t)
    sec = BeamSection.from_properties(E=p.rod_E, G=p.rod_G, A=rod_sec.A, AQ2=rod_sec.A_shear, AQ3=rod_sec.A_shear,
                                      J=rod_sec.J, I2=rod_sec.I, I3=rod_sec.I, density=p.rod_density)
    EA_strut = p.strut_E * st_sec.A
    EA_cable = p.cable_E * p.cable_area
    Fb = p.cable_fu * p.cable_area
    w2 = 0.5 * p.width_a
    hm = float(np.hypot(p.hm_vertical, w2))
    hq = p.hq_over_hm * hm
    b = StructureBuilder()
    s = np.linspace(0.0, L, n + 1)
    q = np.array([n // 4, n // 2, 3 * n // 4])
    rod, dev_rod, tips, dirs = {}, {}, {}, {}
    mid_tip = None
    for side, sgn in (("left", -1.0), ("right", 1.0)):
        z = sgn * w2
        d = np.array([0.0, -p.hm_vertical, -z]) / hm          # deviator direction rod -> cable joint
        dirs[side] = d
        # frames: a1 = x (rod tangent), a3 = in-plane "up" (-d), a2 = a3 x a1 (normal of the arch plane)
        a3 = -d
        a2 = np.cross(a3, [1.0, 0.0, 0.0])
        R = np.column_stack([[1.0, 0.0, 0.0], a2, a3])
        idx = b.add_nodes(np.vstack([s, np.zeros(n + 1), np.full(n + 1, z)]), np.repeat(R[:, :, None], n + 1, 2),
                          names=[f"rod_{side}.{k}" for k in range(n + 1)])
        rod[side] = idx
        dev_rod[side] = idx[q]
    for side in ("left", "right"):
        d = dirs[side]
        xr = b.positions()[:, dev_rod[side]]
        if mid_tip is None:
            mid_tip = int(b.add_nodes(xr[:, 1] + hm * d, names=["cable_joint.mid"])[0])
        tq = b.add_nodes(np.column_stack([xr[:, 0] + hq * d, xr[:, 2] + hq * d]),
                         names=[f"tip_{side}.q1", f"tip_{side}.q3"])
        tips[side] = np.array([tq[0], mid_tip, tq[1]])
    anchors = {}
    for where, nodes in (("quarters", [dev_rod["left"][0], dev_rod["left"][2], dev_rod["right"][0], dev_rod["right"][2]]),
                         ("ends", [rod["left"][0], rod["left"][-1], rod["right"][0], rod["right"][-1]])):
        x = b.positions()[:, nodes]
        xa = x.copy()
        xa[2] = np.sign(x[2]) * (abs(x[2]) + p.anchor_distance)
        anchors[where] = (np.asarray(nodes), b.add_nodes(xa, names=[f"anchor_{where}.{k}" for k in range(4)]))
        b.hold(anchors[where][1], "translations")
    for side in ("left", "right"):
        r = rod[side]
        b.rod(f"rod_{side}", np.vstack([r[:-1], r[1:]]), sec)
        b.struts(f"deviators_{side}", np.vstack([dev_rod[side], tips[side]]), EA_strut)
        t = tips[side]
        b.cables(f"cables_{side}", np.vstack([[r[0], t[0], t[1], t[2]], [t[0], t[1], t[2], r[-1]]]), EA_cable,
                 force=0.0, breaking_force=Fb)
    midrods = np.array([dev_rod["left"][1], dev_rod["right"][1]])
    b.hold(midrods, "all")
    if p.hold_cable_joint:
        b.hold(mid_tip, "translations")
    structure = b.build()
    fb = Footbridge(structure, [], rod, dev_rod, tips, mid_tip, anchors, s[[0, n // 4, n // 2, 3 * n // 4, n]], p,
                    rod_sec, st_sec, {})
    fb.stages = _stages(fb, EA_strut, EA_cable, Fb)
    return fb


def _activation_T0(p, EI):
    """Starting jack force [N] (tied_arch's rule for a rise-to-span target, f/a <= 0.03)."""
    return min(p.rise_to_span, 0.03) * EI / (0.0096 * p.rod_length ** 2)


def _stages(fb: Footbridge, EA_strut, EA_cable, Fb):
    p = fb.params
    opts = {"tol": p.tol, "target_tol": 1e-11, "max_iterations": p.max_iterations, "min_step": p.min_step}
    EI = p.rod_E * fb.section_rod.I
    T0 = _activation_T0(p, EI)
    L, R = fb.rod["left"], fb.rod["right"]
    stages = [Stage("a", options=opts)]
    jacks, targets, unknowns, targets_r, unknowns_r = [], [], [], [], []
    outer, inner = np.array([0, 3]), np.array([1, 2])
    for side in ("left", "right"):
        r, dv, tp = fb.rod[side], fb.dev_rod[side], fb.tips[side]
        name = f"cables_{side}"
        jacks += [Jack(name, T0, outer), Jack(name, T0, inner)]
        perp = [Perpendicular(int(dv[k]), int(tp[k])) for k in (0, 2)]
        targets.append(Target(Combination(((perp[0], 0.5), (perp[1], -0.5))), 0.0))
        unknowns.append(Unknown(name, "force", inner, guess=T0))
        up = tuple(-np.array([0.0, -p.hm_vertical, -np.sign(fb.structure.positions[2, r[0]]) * 0.5 * p.width_a])
                   / np.hypot(p.hm_vertical, 0.5 * p.width_a))
        targets_r.append(Target(RiseToSpan(int(r[0]), int(r[-1]), int(dv[1]), (1.0, 0.0, 0.0), up), p.rise_to_span))
        unknowns_r += [Unknown(name, "force", outer), Unknown(name, "force", inner)]
    stages.append(Stage("b_activation", jack=tuple(jacks), targets=tuple(targets), unknowns=tuple(unknowns),
                        options=opts))
    stages.append(Stage("b", targets=tuple(targets_r) + tuple(targets), unknowns=tuple(unknowns_r),
                        options={**opts, "max_target_step": 0.06}))
    # c: determinate erection supports; midspan strut and quarter links; quarter virtual cables
    midL, midR = int(fb.dev_rod["left"][1]), int(fb.dev_rod["right"][1])
    tl, tr = fb.tips["left"], fb.tips["right"]
    qn, qa = fb.anchors["quarters"]
    en, ea = fb.anchors["ends"]
    # c releases uz of the midspan rod nodes only (symmetric: the strut takes the horizontal reaction of
    # the activation, Table 33 c); ux, uy, wy, wz stay held until "erected" (zero by symmetry, and
    # without the braces each arch could swing about its midspan deviator); wx stays held all along:
    # a CHS rod (EI2 = EI3) joined at its centre line spins about it at no energy cost (an exact
    # zero mode), one rotation hold per rod fixes that gauge
    early = p.erection_hold == "released_at_c"
    sup_c = (Support(np.array([midL, midR]), ("uz",), release=True),) + (
        (Support(fb.mid_tip, ("uy",), release=True),) if early and p.hold_cable_joint else ()) + (
        () if p.hold_cable_joint else (Support(fb.mid_tip, ("ux", "uz") if early else "translations"),))
    add_c = (AddMember("strut_mid", "strut", np.array([[midL], [midR]]), EA=EA_strut),
             AddMember("links", "strut", np.array([[tl[0], tl[2]], [tr[0], tr[2]]]), EA=EA_strut),
             AddMember("virtual_quarters", "cable", np.vstack([qn, qa]), EA=EA_cable, force=1.0))
    if p.link_length == "cell_shape":
        # the quarter frames shaped like the midspan triangle cut at the quarter tips' depth (Fig. 74's
        # triangular and trapezoidal cells): links of the length that puts the quarter deviators parallel
        # to the midspan ones at the final quarter width, reached over the stage they are inserted in
        add_c = (add_c[0], replace(add_c[1], rest_length=np.full(2, _cell_link_length(p))), add_c[2])
    links = {k: (add_c[1],) if p.links_stage == k else () for k in ("c", "d")}
    stages.append(Stage("c", supports=sup_c, add=add_c[:1] + links["c"], lock=("cables_left", "cables_right"),
                        options=opts))
    stages.append(Stage("c_pull", add=add_c[2:], jack=(Jack("virtual_quarters", 100.0),),
                        targets=(Target(Distance(int(fb.dev_rod["left"][0]), int(fb.dev_rod["right"][0]),
                                                 (0.0, 0.0, 1.0)), p.width_quarters),),
                        unknowns=(Unknown("virtual_quarters", "force", guess=100.0),), options=opts))
    qL, qR = fb.dev_rod["left"][[0, 2]], fb.dev_rod["right"][[0, 2]]
    stages.append(Stage("d", add=(AddMember("struts_quarters", "strut", np.vstack([qL, qR]), EA=EA_strut),) + links["d"],
                        remove=("virtual_quarters",), options=opts))
    stages.append(Stage("e_pull", add=(AddMember("virtual_ends", "cable", np.vstack([en, ea]), EA=EA_cable, force=1.0),),
                        jack=(Jack("virtual_ends", 100.0),),
                        targets=(Target(Distance(int(L[0]), int(R[0]), (0.0, 0.0, 1.0)), p.width_ends),),
                        unknowns=(Unknown("virtual_ends", "force", guess=100.0),), options=opts))
    # the inward variant (run_footbridge picks it when the ends are wider than width_ends after d):
    # one virtual cable across each end, between the two rods
    fb.alternatives["e_pull"] = replace(
        stages[-1], add=(AddMember("virtual_ends", "cable", np.array([[L[0], L[-1]], [R[0], R[-1]]]), EA=EA_cable,
                                   force=1.0),))
    diag = _diagonal_nodes(fb)
    braces = tuple(AddMember(name, "strut", nodes, EA=EA_strut) for name, nodes in _brace_nodes(fb).items())
    stages.append(Stage("e", add=(AddMember("struts_ends", "strut", np.array([[L[0], L[-1]], [R[0], R[-1]]]), EA=EA_strut),
                                  AddMember("diagonals", "cable", diag, EA=EA_cable, breaking_force=Fb)) + braces,
                        remove=("virtual_ends",), options=opts))
    ends0, ends1 = np.array([L[0], R[0]]), np.array([L[-1], R[-1]])
    stages.append(Stage("erected", supports=(Support(fb.mid_tip, ("ux", "uz") if early else "translations", release=True),
                                             Support(np.array([midL, midR]), ("ux", "uy"), release=True),
                                             Support(np.array([midL, midR]), ("wy", "wz"), release=True),
                                             Support(ends0, ("ux", "uy", "uz")),
                                             Support(ends1, ("ux", "uy", "uz") if p.bearings == "pinned" else ("uy", "uz"))),
                        options=opts))
    stages = _with_extra_members(fb, stages, EA_strut, EA_cable, Fb)
    # load cases
    n_nodes = fb.structure.n_nodes
    P_sw = _self_weight(fb, EA_strut, n_nodes)
    P_pal = _pallet_loads(fb, np.full(p.n_pallets, p.pallet_load * p.pallet_length * p.pallet_width), "both", n_nodes)
    fb.load_vectors.update(self_weight=P_sw, pallets=P_pal)
    stages.append(Stage("self_weight", loads=P_sw, start_from="erected", options=opts))
    stages.append(Stage("pallets", loads=P_sw + P_pal, start_from="erected", options=opts))
    for c in p.cases:
        W = np.zeros(p.n_pallets)
        W[list(c.pallets)] = c.bags * c.bag_mass * G_ACC / len(c.pallets)
        P_bag = _pallet_loads(fb, W, c.side, n_nodes)
        fb.load_vectors[c.name] = P_bag
        stages.append(Stage(c.name, loads=P_sw + P_pal + P_bag, start_from="pallets", options=opts))
    return stages


def _diagonal_nodes(fb) -> np.ndarray:
    """(2, k) node pairs of stage e's diagonal cables for ``params.diagonals``: "deck" = an X in each
    of the four bays at rod level; "arches" = an X in each inner panel of each arch's plane (quarter
    rod node - midspan cable joint, midspan rod node - quarter tip: Fig. 73a's "additional diagonal
    members added after activation"); "both"."""
    J = _joint_nodes(fb)
    deck = np.hstack([np.vstack([J[0, :-1], J[1, 1:]]), np.vstack([J[1, :-1], J[0, 1:]])])
    arch = np.hstack([np.array([[fb.dev_rod[sd][0], fb.dev_rod[sd][2], fb.dev_rod[sd][1], fb.dev_rod[sd][1]],
                                [fb.mid_tip, fb.mid_tip, fb.tips[sd][0], fb.tips[sd][2]]]) for sd in ("left", "right")])
    L, R, tl, tr = fb.rod["left"], fb.rod["right"], fb.tips["left"], fb.tips["right"]
    ends = np.array([[L[0], R[0], L[-1], R[-1]], [tr[0], tl[0], tr[2], tl[2]]])
    return {"deck": deck, "arches": arch, "both": np.hstack([deck, arch]), "ends": ends,
            "all": np.hstack([deck, arch, ends])}[fb.params.diagonals]


def _brace_sets(braces: str) -> tuple:
    """The brace sets named in ``braces`` ("none" or "+"-joined set names of BRACES)."""
    return () if braces == "none" else tuple(braces.split("+"))


def _brace_nodes(fb) -> dict:
    """{member name: (2, k) node pairs} of stage e's braces (struts) for ``params.braces``, "+"-joined:
    "quarters" (member ``braces``) = an X in each quarter cross-section, rod node of one arch to the
    cable-level tip of the other; "deck" (``deck_braces``) = an X in each of the four deck bays at rod
    level (horizontal bracing); "ends" (``end_braces``) = an X in each end bay's bottom face, rod end of
    one arch to the quarter tip of the other (that face, end strut - outer cables - link, has no
    diagonal otherwise); "none"."""
    L, R = fb.rod["left"], fb.rod["right"]
    qL, qR = fb.dev_rod["left"][[0, 2]], fb.dev_rod["right"][[0, 2]]
    tl, tr = fb.tips["left"], fb.tips["right"]
    J = _joint_nodes(fb)
    sets = {"quarters": ("braces", np.array([[qL[0], qR[0], qL[1], qR[1]], [tr[0], tl[0], tr[2], tl[2]]])),
            "deck": ("deck_braces", np.hstack([np.vstack([J[0, :-1], J[1, 1:]]), np.vstack([J[1, :-1], J[0, 1:]])])),
            "ends": ("end_braces", np.array([[L[0], R[0], L[-1], R[-1]], [tr[0], tl[0], tr[2], tl[2]]]))}
    return dict(sets[k] for k in _brace_sets(fb.params.braces))


def _cell_link_length(p) -> float:
    """Unstressed length [m] of the quarter links for ``link_length`` "cell_shape": the quarter
    deviators (length hq) parallel to the midspan ones (inclination asin(w_a/2 / hm)) with the rods
    ``width_quarters`` apart."""
    return p.width_quarters - p.hq_over_hm * p.width_a


def _with_extra_members(fb, stages, EA_strut, EA_cable, Fb):
    """Insert the params' extra members (node labels resolved; unknown labels are bad input)."""
    labels = {name: k for k, name in enumerate(fb.structure.node_names)}
    out = list(stages)
    for i, em in enumerate(fb.params.extra_members):
        where = f"extra_members[{i}]"
        try:
            nodes = np.array([[labels[a] for a, _ in em.nodes], [labels[b] for _, b in em.nodes]])
        except KeyError as exc:
            raise DesignError(f"member {em.name!r} references node {exc.args[0]!r}, which does not exist "
                              "(labels: rod_left.0.., rod_right.0.., tip_left.q1, tip_left.q3, tip_right.q1, "
                              "tip_right.q3, cable_joint.mid)", key=f"{where}.nodes") from None
        if em.kind not in ("strut", "cable"):
            raise DesignError(f"kind must be strut or cable, got {em.kind!r}", key=f"{where}.kind")
        k = next((j for j, st in enumerate(out) if st.name == em.stage), None)
        if k is None or em.stage not in ("c", "d", "e"):
            raise DesignError(f"stage must be c, d or e, got {em.stage!r}", key=f"{where}.stage")
        add = AddMember(em.name, em.kind, nodes, EA=EA_strut if em.kind == "strut" else EA_cable,
                        breaking_force=Fb if em.kind == "cable" else float("nan"))
        out[k] = replace(out[k], add=out[k].add + (add,))
    return out


def _joint_nodes(fb):
    """(2, 5) rod nodes at the strut lines: row 0 left rod, row 1 right rod."""
    out = []
    for side in ("left", "right"):
        r, dv = fb.rod[side], fb.dev_rod[side]
        out.append([r[0], dv[0], dv[1], dv[2], r[-1]])
    return np.array(out)


def _pallet_loads(fb, W, side, n_nodes):
    """Vertical loads (6, n) [N] of pallet weights W (n_pallets,) [N], pallet k spanning joint lines
    k, k+1 (one bay each), shared by its four corners; ``side`` left/right: the weight sits on the
    half of the pallet over that rod (lever rule 3/4 : 1/4)."""
    J = _joint_nodes(fb)
    P = np.zeros((6, n_nodes))
    share = {"both": (0.5, 0.5), "left": (0.75, 0.25), "right": (0.25, 0.75)}[side]
    for k, w in enumerate(W):
        if w == 0:
            continue
        for row in (0, 1):
            for line in (k, k + 1):
                P[1, J[row, line]] -= 0.5 * w * share[row]
    return P


def member_masses(fb, structure=None) -> dict:
    """{member: mass [kg]} of the real members (virtual cables excluded), from the
    unstressed lengths (rods: the rest lengths; struts / cables: their chord at the state)."""
    from bendact_cli.mechanics.elements.truss import chord

    s = fb.structure if structure is None else structure
    p = fb.params
    x = s.positions
    out = {}
    for m in s.members:
        if m.name.startswith("virtual"):
            continue
        Lc, _ = chord(x[:, m.nodes[0]], x[:, m.nodes[1]])
        if m.kind == "rod":
            out[m.name] = float(np.sum(m.group.rest_length) * fb.section_rod.A * p.rod_density)
        elif m.kind == "strut":
            out[m.name] = float(np.sum(Lc) * fb.section_strut.A * p.steel_density)
        elif m.kind == "cable":
            out[m.name] = float(np.sum(Lc) * p.cable_area * p.cable_density)
    return out


def _self_weight(fb, EA_strut, n_nodes):
    """Self-weight (6, n) [N] of every real member of the erected structure, half of each element to
    each end node. The members added in later stages are included with their stage-a geometry
    estimate (a few cm of the final lengths; their weight is ~10 % of the total)."""
    p = fb.params
    P = np.zeros((6, n_nodes))
    x = fb.structure.positions
    wl = {"rod": fb.section_rod.A * p.rod_density, "strut": fb.section_strut.A * p.steel_density,
          "cable": p.cable_area * p.cable_density}
    J = _joint_nodes(fb)
    tl, tr = fb.tips["left"], fb.tips["right"]
    added = [("strut", np.array([[J[0, 2]], [J[1, 2]]])), ("strut", np.array([[tl[0], tl[2]], [tr[0], tr[2]]])),
             ("strut", J[:, [1, 3]]), ("strut", J[:, [0, 4]]),
             ("cable", _diagonal_nodes(fb)),
            ] + [("strut", nodes) for nodes in _brace_nodes(fb).values()]
    groups = [(m.kind, m.nodes) for m in fb.structure.members] + added
    for kind, nodes in groups:
        Lc = np.linalg.norm(x[:, nodes[1]] - x[:, nodes[0]], axis=0)
        w = 0.5 * wl[kind] * Lc * G_ACC
        np.add.at(P[1], nodes[0], -w)
        np.add.at(P[1], nodes[1], -w)
    return P


_TARGET_KEYS = {"c_pull": "widths.quarters", "e_pull": "widths.ends", "b": "activation.rise_to_span",
                "b_activation": "deviators.hq_over_hm"}


def run_footbridge(fb: Footbridge, on_step=None):
    """Run the stages: a :class:`~bendact_cli.mechanics.stages.StagedResult` (status 3 with the
    stages done when one does not converge). The stages run in two parts, split at ``e_pull``: if
    the rod ends are wider than ``width_ends`` after d, the ends are pulled inwards (one virtual
    cable across each end) instead of outwards. A target the virtual cables cannot reach (they
    would have to push) raises DesignError naming the spec key of the width."""
    from bendact_cli.mechanics.stages import StagedResult

    k = next(i for i, st in enumerate(fb.stages) if st.name == "e_pull")
    first = _run_part(fb, fb.structure, fb.stages[:k], 0, on_step)
    if not first.success:
        return first
    d = first.states[-1]
    L0, R0 = fb.rod["left"][0], fb.rod["right"][0]
    rest = list(fb.stages[k:])
    if d.x[2, R0] - d.x[2, L0] > fb.params.width_ends:
        rest[0] = fb.alternatives["e_pull"]
    second = _run_part(fb, d.structure, rest, k, on_step)
    return StagedResult(second.success, second.status, second.message, first.states + second.states,
                        second.failed_stage, first.wall_time + second.wall_time)


def _run_part(fb, structure, stages, offset, on_step):
    try:
        return run_stages(structure, stages, on_step=on_step)
    except DesignError as exc:
        import re

        m = re.match(r"stages\[(\d+)\]", exc.key or "")
        if m:
            i = int(m.group(1))
            name = stages[i].name
            if exc.key.startswith(f"stages[{i}].targets"):
                key = _TARGET_KEYS.get(name, exc.key)
                raise DesignError(f"stage {name}: {exc.message} (the width cannot be reached by the virtual "
                                  "cables)" if name in ("c_pull", "e_pull") else exc.message, key=key) from None
            raise DesignError(exc.message, key=f"stages[{i + offset}]" + exc.key[m.end():]) from None
        raise


# ====================================================================== reading results
def rod_section_forces(fb, state, side="left"):
    """Section forces of rod ``side`` at its Gauss points: x (n_el,) [m] (span coordinate of the
    element midpoints), N (n_el,) [N] (material N1, tension +), My, Mz (n_el,) [N m]: the spatial
    moment's components about the horizontal axis normal to the element (bending in the vertical
    plane) and about the vertical axis normal to it (lateral bending), signed."""
    g = state.structure.member(f"rod_{side}").group
    nodes = g.nodes
    x, F = state.x, state.frames
    sr = g.section_resultants(x[:, nodes[0]], x[:, nodes[1]], F[:, :, nodes[0]], F[:, :, nodes[1]])
    msp = np.einsum("ijn,jn->in", sr["frame"], sr["moment"])
    t = x[:, nodes[1]] - x[:, nodes[0]]
    t /= np.linalg.norm(t, axis=0)
    ev = np.array([0.0, 1.0, 0.0])[:, None] - t[1] * t
    ev /= np.linalg.norm(ev, axis=0)
    eh = np.cross(t, ev, axis=0)
    return sr["midpoint"][0], sr["force"][0], np.einsum("in,in->n", msp, eh), np.einsum("in,in->n", msp, ev)


def rod_midspan_forces(fb, state, side="left"):
    """(N, My, Mz) [N, N m] of rod ``side`` at the midspan node, extrapolated from the Gauss points of
    :func:`rod_section_forces` on both sides; the moments as magnitudes (the thesis prints them
    unsigned)."""
    k = fb.params.n_elements // 2
    _, N, My, Mz = rod_section_forces(fb, state, side)

    def at_node(v):
        # the midspan node is a kink of the moment diagrams (the midspan deviator and strut act
        # there): extrapolate linearly from the two Gauss points on each side, then average — the
        # plain mean of the two adjacent Gauss values is O(h) low (Mz: -25 % at 24 elements)
        return 0.5 * ((1.5 * v[k - 1] - 0.5 * v[k - 2]) + (1.5 * v[k] - 0.5 * v[k + 1]))

    return float(at_node(N)), abs(float(at_node(My))), abs(float(at_node(Mz)))


def rod_peak_stress(fb, state):
    """Largest |N|/A + |M|/W [Pa] over both rods' elements (M the resultant of the two bending
    components at the Gauss points) and where (side, element)."""
    sec = fb.section_rod
    best = (0.0, None, -1)
    for side in ("left", "right"):
        sf = state.members[f"rod_{side}"].section_forces
        sig = np.abs(sf[0]) / sec.A + np.hypot(sf[4], sf[5]) / sec.W
        k = int(np.argmax(sig))
        if sig[k] > best[0]:
            best = (float(sig[k]), side, k)
    return best


def buckling_resistance(p: PrototypeParams, section, length):
    """EN 1993-1-1 6.3.1 flexural buckling resistance N_b,Rd [N] of pinned struts of ``length`` (k,)
    [m]: N_cr = pi^2 E I / L^2, lambda = sqrt(A fy / N_cr), phi = 0.5 (1 + alpha (lambda - 0.2) +
    lambda^2), chi = min(1, 1 / (phi + sqrt(phi^2 - lambda^2))), N_b,Rd = chi A fy / gamma_M1."""
    length = np.asarray(length, float)
    Ncr = np.pi ** 2 * p.strut_E * section.I / length ** 2
    lam = np.sqrt(section.A * p.strut_fy / Ncr)
    phi = 0.5 * (1.0 + p.buckling_alpha * (lam - 0.2) + lam ** 2)
    chi = np.minimum(1.0, 1.0 / (phi + np.sqrt(phi ** 2 - lam ** 2)))
    return chi * section.A * p.strut_fy / p.gamma_M1


def _cable_forces(state, side="left"):
    f = state.members[f"cables_{side}"].axial_force
    return float(max(f[0], f[3])), float(max(f[1], f[2]))


def deflections(fb, state, ref):
    """Vertical displacements (downwards +) [m] of ``state`` from ``ref``: max over the rod nodes,
    at midspan and at the quarters (max of both rods), and ``rotation_midspan``: the vertical
    displacement of one side due to the rotation of the central cross-section, half the difference
    between the two rods at midspan (thesis 7.3.3.3: "at one side")."""
    dy = ref.x[1] - state.x[1]
    rl, rr = fb.rod["left"], fb.rod["right"]
    J = _joint_nodes(fb)
    rods = np.concatenate([rl, rr])
    return {"max": float(dy[rods].max()), "midspan": float(dy[J[:, 2]].max()),
            "quarters": float(dy[J[:, [1, 3]]].max()), "rotation_midspan": float(0.5 * abs(dy[J[0, 2]] - dy[J[1, 2]]))}


def footbridge_report(fb: Footbridge, res) -> dict:
    """Tables 32-37 quantities and the checks, from a StagedResult ``res`` (stages not reached are
    omitted). Forces in N, moments N m, stresses Pa, lengths m."""
    p = fb.params
    sec, ss = fb.section_rod, fb.section_strut
    done = {s.name: s for s in res.states}
    out = {"stages": {}, "cases": {}, "struts": {}, "checks": {}}
    for name, st in done.items():
        # the more stressed of the two rods (and its cables): they differ in the one-sided cases
        cand = []
        for side in ("left", "right"):
            N_, My_, Mz_ = rod_midspan_forces(fb, st, side)
            cand.append((abs(N_) / sec.A + np.hypot(My_, Mz_) / sec.W, side, N_, My_, Mz_))
        _, side, N, My, Mz = max(cand)
        co, ci = _cable_forces(st, side)
        sig_res = abs(N) / sec.A + np.hypot(My, Mz) / sec.W
        sig_th = abs(N) / sec.A + (My + Mz) * sec.r / sec.I
        peak, pside, pel = rod_peak_stress(fb, st)
        if sig_res > peak:   # the midspan node (extrapolated) above every Gauss point
            peak, pside, pel = float(sig_res), side, -1
        row = {"rod": f"rod_{side}", "N": N, "My": My, "Mz": Mz, "outer_cable": co, "inner_cable": ci,
               "rod_stress_resultant": float(sig_res), "rod_stress_thesis_formula": float(sig_th),
               "rod_peak_stress": peak, "rod_peak_at": (f"rod_{pside}[{pel}]" if pel >= 0 else f"rod_{pside} midspan node") if pside else None,
               "cable_stress": co / p.cable_area, "rod_utilisation_fu": float(sig_res / p.rod_fu),
               "rod_utilisation_fud": float(peak / (p.rod_fu / p.rod_gamma)),
               "cable_utilisation": co / p.cable_area / p.cable_fu,
               "equilibrium_error": st.equilibrium_error(),
               "slack_cables": [f"{m}[{i}]" for m, ms in st.members.items() if ms.kind == "cable"
                                and not m.startswith("virtual") and ms.slack is not None
                                for i in np.flatnonzero(ms.slack)]}
        struts = {}
        for mname, label in (("strut_mid", "midspan"), ("struts_quarters", "quarters"), ("struts_ends", "ends")):
            if mname in st.members:
                f = st.members[mname].axial_force
                struts[label] = float(f[np.argmax(np.abs(f))])
        row["struts"] = struts
        # buckling of every compressed strut member
        worst = (0.0, None)
        for mname, ms in st.members.items():
            if ms.kind != "strut":
                continue
            mem = st.structure.member(mname)
            xa, xb = st.x[:, mem.nodes[0]], st.x[:, mem.nodes[1]]
            Lk = np.linalg.norm(xb - xa, axis=0)
            Nb = buckling_resistance(p, ss, Lk)
            u = np.maximum(-ms.axial_force, 0.0) / Nb
            k = int(np.argmax(u))
            if u[k] > worst[0]:
                worst = (float(u[k]), f"{mname}[{k}]")
        row["strut_buckling_utilisation"], row["strut_buckling_at"] = worst
        (out["stages"] if name in ERECTION_STAGES else out["cases"])[name] = row
    if "erected" in done:
        er = done["erected"]
        for name in ("self_weight", "pallets"):
            if name in done:
                out["cases"][name]["deflection"] = deflections(fb, done[name], er)
        if "pallets" in done:
            for c in p.cases:
                if c.name in done:
                    out["cases"][c.name]["deflection"] = deflections(fb, done[c.name], done["pallets"])
        masses = member_masses(fb, er.structure)
        W_members = sum(masses.values()) * G_ACC
        W_pallets = p.n_pallets * p.pallet_load * p.pallet_length * p.pallet_width
        out["weight"] = {"members_N": W_members, "pallets_N": W_pallets, "total_N": W_members + W_pallets,
                         "member_masses_kg": masses}
        # resisted load: the EN 1991-2 service load 5 kN/m^2 on the pallet deck (an interpretation)
        q = 5e3 * p.n_pallets * p.pallet_length * p.pallet_width
        out["weight"]["load_to_weight"] = q / (W_members + W_pallets)
        x = er.x
        out["geometry"] = {
            "width_ends": float(x[2, fb.rod["right"][0]] - x[2, fb.rod["left"][0]]),
            "width_quarters": float(x[2, fb.dev_rod["right"][0]] - x[2, fb.dev_rod["left"][0]]),
            "width_midspan": float(x[2, fb.dev_rod["right"][1]] - x[2, fb.dev_rod["left"][1]]),
            "span": float(x[0, fb.rod["left"][-1]] - x[0, fb.rod["left"][0]]),
            "midspan_deviator_vertical_projection": float(x[1, fb.dev_rod["left"][1]] - x[1, fb.mid_tip]),
            "rise_vertical": float(x[1, fb.dev_rod["left"][1]] - 0.5 * (x[1, fb.rod["left"][0]] + x[1, fb.rod["left"][-1]])),
        }
    return out


# ====================================================================== fabrication data
def fabrication_data(fb: Footbridge, state) -> tuple[dict, dict]:
    """Cut lengths and a bill of materials of the real members (virtual cables excluded) from a
    converged state (normally ``erected``).

    Returns (cut_list, bill): cut_list columns {member, kind, element, node_a, node_b, cut_length [m],
    installed_length [m], force [N]} with the cut length the unstressed length (rods: the whole
    continuous rod, the sum of its elements' rest lengths; struts: their rest length; cables: the
    length at zero force, L0 = L / (1 + T/EA) for the locked ones); bill {member, kind, section,
    pieces, total_cut_length [m], mass [kg]}.
    """
    from bendact_cli.mechanics.elements.truss import chord

    p = fb.params
    names = fb.structure.node_names
    cut = {k: [] for k in ("member", "kind", "element", "node_a", "node_b", "cut_length", "installed_length", "force")}
    bill = {k: [] for k in ("member", "kind", "section", "pieces", "total_cut_length", "mass")}
    x = state.x
    for m in state.structure.members:
        if m.name.startswith("virtual") or m.n_elements == 0:
            continue
        ms = state.members[m.name]
        Lc, _ = chord(x[:, m.nodes[0]], x[:, m.nodes[1]])
        if m.kind == "rod":
            L0 = np.array([float(np.sum(m.group.rest_length))])
            Li = np.array([float(np.sum(Lc))])
            ends = (m.nodes[0, 0], m.nodes[1, -1])
            rows = [(0, ends[0], ends[1], L0[0], Li[0], float(ms.axial_force[len(ms.axial_force) // 2]))]
            section, wl = f"CHS {1e3 * p.rod_D:g} x {1e3 * p.rod_t:g} GFRP", fb.section_rod.A * p.rod_density
        else:
            L0 = np.asarray(ms.rest_length, float)
            rows = [(k, m.nodes[0, k], m.nodes[1, k], L0[k], Lc[k], float(ms.axial_force[k])) for k in range(L0.size)]
            if m.kind == "strut":
                section, wl = f"CHS {1e3 * p.strut_D:g} x {1e3 * p.strut_t:g} steel", fb.section_strut.A * p.steel_density
            else:
                section, wl = f"wire rope A = {1e6 * p.cable_area:g} mm^2", p.cable_area * p.cable_density
        for k, a, b_, l0, li, f in rows:
            cut["member"].append(m.name), cut["kind"].append(m.kind), cut["element"].append(k)
            cut["node_a"].append(names[a]), cut["node_b"].append(names[b_])
            cut["cut_length"].append(float(l0)), cut["installed_length"].append(float(li)), cut["force"].append(f)
        total = float(sum(r[3] for r in rows))
        bill["member"].append(m.name), bill["kind"].append(m.kind), bill["section"].append(section)
        bill["pieces"].append(len(rows)), bill["total_cut_length"].append(total), bill["mass"].append(total * wl)
    return cut, bill
