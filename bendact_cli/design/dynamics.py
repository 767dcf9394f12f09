"""Footbridge dynamics: modes of the activated state, pedestrian comfort, linear buckling multipliers,
sudden cable loss (nonlinear pseudo-static with a dynamic amplification factor, and a linear Newmark
response for the factor itself: :func:`cable_loss_assessment`).

Pure (no files, no printing). Built on :mod:`bendact_cli.mechanics.modal` and
:mod:`bendact_cli.mechanics.buckling`.

Sources of the formulas (each function cites its clause):

* **EN 1990:2002+A1:2005, Annex A2, A2.4.3.2** — (2): a verification of the comfort criteria should be
  performed when the fundamental frequency of the deck is below 5 Hz for vertical vibrations and
  below 2.5 Hz for horizontal (lateral) and torsional vibrations (:data:`CHECK_BELOW_HZ`);
  (1): recommended maximum deck accelerations 0.7 m/s² vertical, 0.2 m/s² horizontal in normal use,
  0.4 m/s² horizontal in exceptional crowd conditions (:data:`ACCELERATION_LIMITS`).
* **Sétra (2006)**, *Footbridges — Assessment of vibrational behaviour of footbridges under pedestrian
  loading*, §2.4 (and the same model in **HiVoSS (2008)**, *Design of footbridges — Guideline*, §4.5):
  the crowd is a uniform harmonic load per unit deck area, applied with the sign of the mode shape,
  at the resonant frequency, of amplitude

      p = d · P · (n' / n) · ψ(f)        [N/m²]

  with d the crowd density [ped/m²] of the traffic class (:data:`CLASS_DENSITY`: class III sparse 0.5,
  II dense 0.8, I very dense 1.0; class IV: no check), n = d S the pedestrians on the deck area S,
  n' the equivalent number of synchronised pedestrians — n' = 10.8 √(ξ n) for d < 1 ped/m² (Sétra load
  case 1), n' = 1.85 √n for d ≥ 1 (case 2) —, P the harmonic force of one pedestrian (first harmonic:
  280 N vertical, 35 N lateral, 140 N longitudinal; second harmonic, load case 3: 70 N vertical) and
  ψ the reduction coefficient of the frequency range (:func:`psi`).
* **Resonant peak of a single-DOF mode** (Sétra §2.4, HiVoSS §4.5; any structural dynamics text, e.g.
  Clough & Penzien eq. 3-29): the steady-state amplitude at resonance is 1/(2ζ) times the static one,
  so the peak acceleration is a = ω² u = F* / (2 ζ m*), with F* = ∫ p |φ| dS and m* = φᵀ M φ for the
  mode scaled to a unit peak on the deck (:func:`resonant_peak_acceleration`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from bendact_cli.errors import DesignError
from bendact_cli.mechanics.buckling import SECOND_ORDER_LIMIT, linear_buckling
from bendact_cli.mechanics.modal import LUMPINGS, ModalResult, modal_analysis

__all__ = ["CHECK_BELOW_HZ", "ACCELERATION_LIMITS", "CLASS_DENSITY", "PEDESTRIAN_FORCE", "psi",
           "equivalent_pedestrians", "crowd_load_amplitude", "resonant_peak_acceleration", "DynamicsSpec",
           "ComfortRow", "comfort_assessment", "footbridge_modes", "buckling_multiplier", "prototype_dynamics",
           "MemberCapacities", "MemberReport", "member_report", "CableLossRow", "cable_loss_static", "cable_loss_assessment", "parse_cable_refs", "cable_loss_checks",
           "cable_loss_table", "comfort_checks", "buckling_checks", "modes_table", "buckling_table"]

#: EN 1990 A2.4.3.2(2): comfort verification needed below these fundamental frequencies [Hz]
CHECK_BELOW_HZ = {"vertical": 5.0, "lateral": 2.5, "torsional": 2.5}
#: EN 1990 A2.4.3.2(1): recommended maximum deck accelerations [m/s²]
ACCELERATION_LIMITS = {"vertical": 0.7, "lateral": 0.2, "lateral_crowd": 0.4}
#: Sétra 2006 §2.3 / §2.4: crowd density of the footbridge class [ped/m²] (class IV: no check)
CLASS_DENSITY = {"I": 1.0, "II": 0.8, "III": 0.5, "IV": 0.0}
#: Sétra 2006 §2.4 load cases 1-3: force of one pedestrian [N] per direction and harmonic
PEDESTRIAN_FORCE = {("vertical", 1): 280.0, ("longitudinal", 1): 140.0, ("lateral", 1): 35.0,
                    ("vertical", 2): 70.0, ("longitudinal", 2): 35.0, ("lateral", 2): 7.0}
#: Sétra 2006 §2.4.3 (HiVoSS 2008 §4.5.1): ψ = 0 below a, rises linearly to 1 at b, 1 up to c, falls to 0 at d [Hz]
_PSI_BREAKS = {("vertical", 1): (1.25, 1.7, 2.1, 2.3), ("longitudinal", 1): (1.25, 1.7, 2.1, 2.3),
               ("vertical", 2): (2.5, 3.4, 4.2, 4.6), ("longitudinal", 2): (2.5, 3.4, 4.2, 4.6),
               ("lateral", 1): (0.5, 0.7, 1.0, 1.2)}


def psi(frequency, direction: str = "vertical", harmonic: int = 1):
    """Reduction coefficient ψ(f) [-] of the Sétra / HiVoSS crowd load (Sétra 2006 §2.4.3; HiVoSS 2008
    §4.5.1): the probability that the step frequency is near the mode's. Vertical and longitudinal,
    first harmonic: 0 below 1.25 Hz, linear to 1 at 1.7 Hz, 1 up to 2.1 Hz, linear to 0 at 2.3 Hz;
    second harmonic (load case 3): 2.5 / 3.4 / 4.2 / 4.6 Hz. Lateral, first harmonic: 0.5 / 0.7 / 1.0 /
    1.2 Hz (the lateral second harmonic is not modelled: ψ = 0). frequency scalar or array [Hz]."""
    key = (direction, int(harmonic))
    f = np.asarray(frequency, float)
    if key not in _PSI_BREAKS:
        if key in PEDESTRIAN_FORCE:
            return np.zeros_like(f)
        raise DesignError(f"no reduction coefficient for {direction!r} harmonic {harmonic}", key="dynamics")
    a, b, c, d = _PSI_BREAKS[key]
    return np.interp(f, [a, b, c, d], [0.0, 1.0, 1.0, 0.0], left=0.0, right=0.0)


def equivalent_pedestrians(n, damping_ratio, density):
    """Equivalent number n' [-] of synchronised pedestrians among n on the deck (Sétra 2006 §2.4.3 load
    cases 1 and 2; HiVoSS 2008 §4.5.1): 10.8 √(ξ n) for a density below 1 ped/m², 1.85 √n from 1 ped/m²."""
    n = np.asarray(n, float)
    return np.where(np.asarray(density) >= 1.0, 1.85 * np.sqrt(n), 10.8 * np.sqrt(damping_ratio * n))


def crowd_load_amplitude(frequency, direction, density, area, damping_ratio, harmonic: int = 1):
    """Amplitude p [N/m²] of the harmonic crowd load d · P · (n'/n) · ψ(f) (Sétra 2006 §2.4.3, load
    cases 1-3): density d [ped/m²], deck area S [m²], damping ratio ξ [-]."""
    if density <= 0:
        return np.zeros_like(np.asarray(frequency, float))
    n = density * area
    ratio = equivalent_pedestrians(n, damping_ratio, density) / n
    return density * PEDESTRIAN_FORCE[(direction, int(harmonic))] * ratio * psi(frequency, direction, harmonic)


def resonant_peak_acceleration(modal_force, modal_mass, damping_ratio):
    """Peak acceleration a = F* / (2 ζ m*) [m/s²] of a single-DOF mode driven at resonance by a harmonic
    modal force of amplitude F* [N] (mode scaled to a unit peak; m* [kg] the modal mass of that scaling):
    the dynamic amplification at resonance is 1/(2ζ) (Sétra 2006 §2.4; HiVoSS 2008 §4.5)."""
    return np.asarray(modal_force, float) / (2.0 * damping_ratio * np.asarray(modal_mass, float))


# ====================================================================== spec and assessment
@dataclass(frozen=True)
class DynamicsSpec:
    """Dynamics options (SI). modes: number of modes; mass: "consistent" | "lumped"; deck_mass [kg/m]
    added along the deck line (developed length of the rod for a tied arch); line_mass {member: kg/m}
    (cables, deviators...); damping_ratio ξ [-] (GFRP footbridges: a spec value; no code value exists);
    pedestrian_class "I" | "II" | "III" | "IV" (Sétra) or density [ped/m²]; deck_width [m] (the crowd's
    width: the deck area is width × deck length); buckling: compute αcr per load case."""

    modes: int = 6
    mass: str = "consistent"
    deck_mass: float = 0.0
    line_mass: dict = field(default_factory=dict)
    damping_ratio: float = 0.01
    pedestrian_class: str | None = "II"
    density: float | None = None
    deck_width: float | None = None
    buckling: bool = False

    def __post_init__(self):
        if self.mass not in LUMPINGS:
            raise DesignError(f"mass must be one of {', '.join(LUMPINGS)}, got {self.mass!r}", key="dynamics.mass")
        if not (0.0 < self.damping_ratio < 0.2):
            raise DesignError(f"damping_ratio must lie in (0, 0.2), got {self.damping_ratio:g}",
                              key="dynamics.damping_ratio")
        if int(self.modes) < 1:
            raise DesignError("modes must be >= 1", key="dynamics.modes")
        if self.pedestrian_class is not None and self.pedestrian_class not in CLASS_DENSITY:
            raise DesignError(f"pedestrian_class must be one of {', '.join(CLASS_DENSITY)}, got "
                              f"{self.pedestrian_class!r}", key="dynamics.pedestrian_class")
        if self.deck_mass < 0:
            raise DesignError("deck_mass must be >= 0 kg/m", key="dynamics.deck_mass")

    @property
    def crowd_density(self) -> float:
        if self.density is not None:
            return float(self.density)
        return CLASS_DENSITY[self.pedestrian_class] if self.pedestrian_class else 0.0


@dataclass
class ComfortRow:
    """Comfort verdict of one mode: mode (1-based), frequency [Hz], label, direction checked
    ("vertical" | "lateral" | "" for no deck mode), required (EN 1990 A2.4.3.2(2)), psi, load [N/m²]
    (the governing harmonic), modal_force F* [N], modal_mass m* [kg], acceleration [m/s²], limit [m/s²],
    harmonic, passed (True also when not required)."""

    mode: int
    frequency: float
    label: str
    direction: str
    required: bool
    psi: float
    load: float
    modal_force: float
    modal_mass: float
    acceleration: float
    limit: float
    harmonic: int
    passed: bool


def comfort_assessment(modes: ModalResult, deck_nodes, deck_area, axes, spec: DynamicsSpec) -> list:
    """Sétra / HiVoSS resonant response of every mode and its EN 1990 A2.4.3.2 verdict.

    deck_nodes (m,) the nodes carrying the crowd; deck_area (m,) [m²] their tributary deck areas;
    axes (span_axis, vertical_axis). Vertical and torsional modes are loaded and checked vertically,
    lateral modes laterally (limit 0.4 m/s² for class I / d >= 1, the exceptional crowd, else 0.2);
    longitudinal and cable-local modes are not deck comfort modes (required False). For each mode the
    shape is scaled to a unit peak of the checked translation on the deck, F* = Σ p A |φ| and
    m* = φᵀMφ / peak²; both harmonics are evaluated and the larger acceleration is kept."""
    span, vert = int(axes[0]), int(axes[1])
    lat = 3 - span - vert
    deck_nodes = np.asarray(deck_nodes, int)
    A = np.asarray(deck_area, float)
    S = float(A.sum())
    d = spec.crowd_density
    rows = []
    labels = modes.labels or [""] * modes.n_modes
    for j in range(modes.n_modes):
        f = float(modes.frequency[j])
        label = labels[j]
        direction = {"vertical": "vertical", "torsional": "vertical", "lateral": "lateral"}.get(label, "")
        if not direction or not np.isfinite(f):
            rows.append(ComfortRow(j + 1, f, label, "", False, 0.0, 0.0, 0.0, np.nan, 0.0, np.nan, 0, True))
            continue
        threshold = CHECK_BELOW_HZ["torsional" if label == "torsional" else direction]
        required = f < threshold
        axis = vert if direction == "vertical" else lat
        u = modes.shapes[axis, deck_nodes, j]
        peak = float(np.max(np.abs(u)))
        limit = (ACCELERATION_LIMITS["vertical"] if direction == "vertical" else
                 ACCELERATION_LIMITS["lateral_crowd" if d >= 1.0 else "lateral"])
        if peak <= 0 or d <= 0 or S <= 0:
            rows.append(ComfortRow(j + 1, f, label, direction, required, 0.0, 0.0, 0.0, np.inf, 0.0, limit, 1,
                                   True))
            continue
        m_star = 1.0 / peak**2                     # φ mass normalised: φᵀMφ = 1
        best = None
        for h in (1, 2):
            p = float(crowd_load_amplitude(f, direction, d, S, spec.damping_ratio, h))
            F = float(np.sum(p * A * np.abs(u) / peak))
            a = float(resonant_peak_acceleration(F, m_star, spec.damping_ratio))
            if best is None or a > best[3]:
                best = (float(psi(f, direction, h)), p, F, a, h)
        ps, p, F, a, h = best
        rows.append(ComfortRow(j + 1, f, label, direction, required, ps, p, F, m_star, a, limit, h,
                               (not required) or a <= limit))
    return rows


def footbridge_modes(model, x, frames, spec: DynamicsSpec, *, deck_group: str | None = None, axes=(0, 1),
                     base_line_mass=None) -> ModalResult:
    """Modes of a state with the spec's masses: ``spec.deck_mass`` [kg/m] added to the line mass of the
    group ``deck_group`` (the rod carrying the deck), ``spec.line_mass`` per member, the rest from the
    rods' sections (``base_line_mass`` overrides them)."""
    line_mass = dict(base_line_mass or {})
    line_mass.update(spec.line_mass)
    if deck_group is not None and spec.deck_mass:
        g = next((g for g in model.groups if g.name == deck_group), None)
        if g is None:
            raise DesignError(f"no member {deck_group!r} to carry the deck mass", key="dynamics.deck_mass")
        own = line_mass.get(deck_group, getattr(getattr(g, "section", None), "mass_per_length", 0.0))
        line_mass[deck_group] = np.asarray(own, float) + spec.deck_mass
    deck = next((g for g in model.groups if g.name == deck_group), None)
    deck_mu = line_mass.get(deck_group, getattr(getattr(deck, "section", None), "mass_per_length", 0.0))
    if deck_group is not None and not np.any(np.asarray(deck_mu, float) > 0):
        # a massless deck has no deck modes: the comfort check would pass without checking anything
        raise DesignError(f"the deck ({deck_group!r}) has no mass: its density and dynamics.deck_mass are both 0; "
                          "give the material density or a deck mass for a modal analysis", key="dynamics.deck_mass")
    unknown = [k for k in spec.line_mass if k not in {g.name for g in model.groups}]
    if unknown:
        raise DesignError(f"no member named {unknown[0]!r} (have {', '.join(g.name for g in model.groups)})",
                          key=f"dynamics.line_mass.{unknown[0]}")
    return modal_analysis(model, x, frames, n_modes=int(spec.modes), line_mass=line_mass, lumping=spec.mass,
                          axes=axes)


def buckling_multiplier(model, reference, loaded, *, n_modes: int = 1):
    """αcr of the load increment reference -> loaded (:func:`bendact_cli.mechanics.buckling.linear_buckling`)
    and whether EN 1993-1-1 5.2.1(3) asks for second-order analysis (αcr < 10)."""
    r = linear_buckling(model, reference, loaded, n_modes=n_modes)
    return r, r.alpha_cr < SECOND_ORDER_LIMIT


def prototype_dynamics(fb, res, spec: DynamicsSpec | None, buckling: bool = False) -> dict:
    """Modes and comfort of the erected ch. 7 footbridge, and αcr of its load cases.

    fb: design.prototype.Footbridge; res: its StagedResult (needs the "erected" stage). Masses: rods
    (rod section A x rod density, with rotary inertia), struts (strut A x steel density), cables (metallic
    area x cable density), virtual cables none; ``spec.deck_mass`` [kg per metre of bridge] split equally
    between the two rods. The crowd walks on the rod-level deck between the rods: every rod node carries
    its tributary length x ``spec.deck_width`` / 2 (default width: the quarter width, ``widths.quarters``).
    Axes: x span, y vertical, z lateral. αcr: every state after "erected" (self weight, pallets, sandbag
    cases), load increment from the erected (prestressed) state.
    Returns {"modes": ModalResult | None, "comfort": [ComfortRow], "buckling": {case: BucklingResult},
    "deck_nodes", "deck_area"}."""
    er = res.state("erected")
    p = fb.params
    out = {"modes": None, "comfort": [], "buckling": {}}
    model = er.structure.model()
    if spec is not None:
        lm = {}
        for m in er.structure.members:
            if m.name.startswith("virtual"):
                lm[m.name] = 0.0
            elif m.kind == "rod":
                lm[m.name] = fb.section_rod.A * p.rod_density + 0.5 * spec.deck_mass
            elif m.kind == "strut":
                lm[m.name] = fb.section_strut.A * p.steel_density
            elif m.kind == "cable":
                lm[m.name] = p.cable_area * p.cable_density
        lm.update(spec.line_mass)
        if not any(lm.get(m.name, 0.0) > 0 for m in er.structure.members if m.kind == "rod"):
            raise DesignError("the deck (the rods) has no mass: rod.material.density and dynamics.deck_mass are both "
                              "0; give one for a modal analysis", key="dynamics.deck_mass")
        md = modal_analysis(model, er.x, er.frames, n_modes=int(spec.modes), line_mass=lm, lumping=spec.mass,
                            axes=(0, 1))
        width = spec.deck_width if spec.deck_width is not None else p.width_quarters
        nodes, area = [], []
        for side in ("left", "right"):
            rod = np.asarray(fb.rod[side], int)
            h = np.linalg.norm(np.diff(er.x[:, rod], axis=1), axis=0)
            trib = np.zeros(rod.size)
            trib[:-1] += 0.5 * h
            trib[1:] += 0.5 * h
            nodes.append(rod)
            area.append(trib * 0.5 * width)
        out["deck_nodes"], out["deck_area"] = np.concatenate(nodes), np.concatenate(area)
        out["modes"] = md
        out["comfort"] = comfort_assessment(md, out["deck_nodes"], out["deck_area"], (0, 1), spec)
    if buckling:
        names = [st.name for st in res.states]
        k = names.index("erected")
        for st in res.states[k + 1:]:
            out["buckling"][st.name] = linear_buckling(st.structure.model(), (er.x, er.frames), (st.x, st.frames))
    return out


def comfort_checks(rows, stage: str = "activation") -> list:
    """design.checks.Check rows of a comfort assessment: for every mode that EN 1990 A2.4.3.2(2) asks to check,
    ``comfort_<dir>:mode<k>`` (peak acceleration <= the A2.4.3.2(1) limit); for a direction with modes
    but none below its threshold, ``comfort_frequency_<dir>`` (lowest frequency >= the threshold)."""
    from bendact_cli.design.checks import _check

    checks = []
    for direction in ("vertical", "lateral", "torsional"):
        mine = [r for r in rows if r.label == direction]
        need = [r for r in mine if r.required]
        for r in need:
            checks.append(_check(f"comfort_{r.direction}:mode{r.mode}",
                                 f"peak {r.direction} deck acceleration of mode {r.mode} ({r.frequency:.3g} Hz, "
                                 f"{r.label}) under the Sétra/HiVoSS crowd (EN 1990 A2.4.3.2(1))",
                                 r.acceleration, r.limit, "max", "m/s^2", stage, f"mode {r.mode}"))
        if mine and not need:
            f = min(r.frequency for r in mine)
            checks.append(_check(f"comfort_frequency_{direction}",
                                 f"lowest {direction} frequency: no comfort check needed at or above "
                                 f"{CHECK_BELOW_HZ[direction]:g} Hz (EN 1990 A2.4.3.2(2))",
                                 f, CHECK_BELOW_HZ[direction], "min", "Hz", stage))
    return checks


def buckling_checks(buckling: dict) -> list:
    """``buckling_alpha_cr:<case>`` Check rows (αcr >= 1) of {case: BucklingResult}."""
    from bendact_cli.design.checks import _check

    return [_check(f"buckling_alpha_cr:{name}",
                   f"linear buckling multiplier of the case's load increment (EN 1993-1-1 5.2.1; < "
                   f"{SECOND_ORDER_LIMIT:g}: second-order effects significant)", b.alpha_cr, 1.0, "min", "-", name)
            for name, b in buckling.items()]


def modes_table(md: ModalResult, rows) -> dict:
    """modes.csv columns: frequency, period, label, energy shares, effective masses, comfort columns."""
    sh, eff = md.shares, md.effective_mass
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = eff[:3] / md.total_mass[:, None]
    cols = {"mode": np.arange(1, md.n_modes + 1), "frequency [Hz]": md.frequency, "period [s]": md.period,
            "omega2 [rad^2/s^2]": md.omega2, "label": np.array(md.labels, dtype=object)}
    for k in ("vertical", "longitudinal", "lateral", "torsional", "rotary", "cable"):
        cols[f"share_{k} [-]"] = sh[k]
    for d, name in enumerate("xyz"):
        cols[f"effective_mass_{name} [kg]"] = eff[d]
        cols[f"effective_mass_ratio_{name} [-]"] = ratio[d]
    cols.update({"comfort_required": np.array([r.required for r in rows], dtype=object),
                 "psi [-]": np.array([r.psi for r in rows]), "harmonic": np.array([r.harmonic for r in rows]),
                 "crowd_load [N/m^2]": np.array([r.load for r in rows]),
                 "modal_mass [kg]": np.array([r.modal_mass for r in rows]),
                 "acceleration [m/s^2]": np.array([r.acceleration for r in rows]),
                 "limit [m/s^2]": np.array([r.limit for r in rows])})
    return cols


def buckling_table(buckling: dict, skipped=()) -> dict:
    """buckling.csv columns: case, αcr, whether EN 1993-1-1 5.2.1(3) asks for second-order analysis, note."""
    cases, alpha, second, note = [], [], [], []
    for name, b in buckling.items():
        cases.append(name)
        alpha.append(b.alpha_cr)
        second.append(bool(b.second_order_needed))
        note.append("EN 1993-1-1 5.2.1(3): " + ("second-order analysis needed (done: the analysis is geometrically "
                                                 "nonlinear)" if b.second_order_needed else
                                                 "first-order analysis would suffice"))
    for name in skipped:
        cases.append(name)
        alpha.append(np.nan)
        second.append("")
        note.append("not evaluated: the case removes cables (no common reference state)")
    return {"case": np.array(cases, dtype=object), "alpha_cr [-]": np.array(alpha, float),
            "second_order_needed": np.array(second, dtype=object), "note": np.array(note, dtype=object)}


@dataclass(frozen=True)
class MemberCapacities:
    """Resistances for the member checks after a cable loss.

    rods {member: (A [m²], W [m³], f [Pa])}: utilisation |N|/A + |M|/W over f at the element ends and Gauss
    points (M the resultant of both bending components), as ``verify``'s N/Nu + M/Mu and the prototype's
    rod stress checks; struts {member: N_b,Rd [N] scalar or (n_el,)}: compression / buckling resistance
    (struts without one are not checked); cables: their group's ``breaking_force`` (NaN: not checked)."""

    rods: dict = field(default_factory=dict)
    struts: dict = field(default_factory=dict)


@dataclass
class MemberReport:
    """Peak utilisations of one state after a loss (:func:`member_report`): rod / cable / strut peak utilisation
    [-] and where ("member[k]"), max_deflection [m] the largest downward vertical displacement from the loaded
    state, failing ["member[k] (reason)"]: rods above 1 ("stress"), cables above their breaking force
    ("breaking"), compressed struts beyond their buckling resistance ("buckling"), cables slack that carried
    tension before the loss ("slack")."""

    rod_utilisation: float = float("nan")
    rod_at: str = ""
    cable_utilisation: float = float("nan")
    cable_at: str = ""
    strut_utilisation: float = float("nan")
    strut_at: str = ""
    max_deflection: float = float("nan")
    slack: list = field(default_factory=list)
    failing: list = field(default_factory=list)


def _rod_peak_utilisation(group, x, frames, A: float, W: float, f: float) -> np.ndarray:
    """(|N|/A + |M|/W) / f (n_el,) of a rod group at its peak over both element ends (from the element end
    forces, exact section forces at the nodes) and the Gauss point; M = hypot(M2, M3)."""
    bn = group.nodes
    Ra, Rb = frames[:, :, bn[0]], frames[:, :, bn[1]]
    fe = group.end_forces(x[:, bn[0]], x[:, bn[1]], Ra, Rb)
    n_sp = fe[6:9]
    Na, Nb = np.einsum("kin,kn->in", Ra, n_sp), np.einsum("kin,kn->in", Rb, n_sp)
    Ma, Mb = np.einsum("kin,kn->in", Ra, -fe[3:6]), np.einsum("kin,kn->in", Rb, fe[9:12])
    sr = group.section_resultants(x[:, bn[0]], x[:, bn[1]], Ra, Rb)
    s = lambda N, M: np.abs(N[0]) / A + np.hypot(M[1], M[2]) / W   # noqa: E731
    return np.maximum.reduce([s(Na, Ma), s(Nb, Mb), s(sr["force"], sr["moment"])]) / f


def member_report(structure, x, frames, x_loaded, capacities: MemberCapacities | None, carried: dict,
                  *, index_map: dict | None = None, vertical: int = 1) -> MemberReport:
    """Peak utilisations and failing members of ``structure`` (the damaged structure) at (x (3, n), frames
    (3, 3, n)); x_loaded (3, n) the state before the loss (deflections from it); carried {cable member: (n_el,)
    bool} the cable elements taut before the loss (slack now: failing); index_map {member: (n_el,) original
    element indices} for the member the lost element was cut from."""
    cap = capacities or MemberCapacities()
    index_map = index_map or {}
    rep = MemberReport(max_deflection=float(np.max(x_loaded[vertical] - x[vertical])))
    best = {"rod": (-np.inf, ""), "cable": (-np.inf, ""), "strut": (-np.inf, "")}

    def note(kind, name, u, reason, limit=1.0):
        idx = index_map.get(name, np.arange(u.size))
        if np.any(np.isfinite(u)):
            k = int(np.nanargmax(u))
            if u[k] > best[kind][0]:
                best[kind] = (float(u[k]), f"{name}[{idx[k]}]")
        rep.failing.extend(f"{name}[{idx[k]}] ({reason})" for k in np.flatnonzero(u > limit))

    for mb in structure.members:
        g = mb.group
        if mb.kind == "rod" and mb.name in cap.rods:
            note("rod", mb.name, _rod_peak_utilisation(g, x, frames, *cap.rods[mb.name]), "stress")
        elif mb.kind == "cable" and not mb.name.startswith("virtual"):
            xa, xb = x[:, g.nodes[0]], x[:, g.nodes[1]]
            N = g.axial_force(xa, xb)
            with np.errstate(invalid="ignore", divide="ignore"):
                note("cable", mb.name, N / np.broadcast_to(np.asarray(g.breaking_force, float), N.shape), "breaking")
            slack = np.asarray(g.is_slack(xa, xb), bool)
            idx = index_map.get(mb.name, np.arange(N.size))
            rep.slack += [f"{mb.name}[{i}]" for i in idx[slack]]
            was = np.asarray(carried.get(mb.name, np.zeros(N.size + 1, bool)), bool)
            if was.size > idx.max(initial=-1):
                rep.failing += [f"{mb.name}[{i}] (slack)" for i in idx[slack & was[idx]]]
        elif mb.kind == "strut" and mb.name in cap.struts:
            N = g.axial_force(x[:, g.nodes[0]], x[:, g.nodes[1]])
            note("strut", mb.name, np.maximum(-N, 0.0) / np.asarray(cap.struts[mb.name], float), "buckling")
    for kind in best:
        if np.isfinite(best[kind][0]):
            setattr(rep, f"{kind}_utilisation", best[kind][0])
            setattr(rep, f"{kind}_at", best[kind][1])
    return rep


@dataclass
class CableLossRow:
    """Sudden loss of one cable element from a loaded state.

    cable "member[element]"; force [N] its tension before; static_ok / amplified_ok: the nonlinear static
    analysis of the structure without it (its pull released; amplified: plus (factor - 1) x the released pull,
    the pseudo-static dynamic amplification) converged to a stable equilibrium; *_displacement [m] the largest
    nodal translation change from the loaded state; amplified: the :class:`MemberReport` of the amplified state
    (peak rod / cable / strut utilisations, max deflection, failing members); max_cable_utilisation [-]
    (amplified state) the largest tension / breaking force of the remaining cables, slack the cables slack
    there; failing: the amplified state's failing members; daf [-] the linear dynamic amplification (Newmark,
    Rayleigh ζ), linear_min_tension [N] the lowest tension another cable reaches in that linear response (< 0: it
    would slacken, the linear DAF is then only indicative); dynamic: the MemberReport of the linear response at
    its peak (the damaged structure at the loaded state + u(t_peak), evaluated by the nonlinear members; None
    when the linear response is not valid: another cable slackens in it, or no response); message: why a solve
    failed."""

    cable: str
    force: float
    static_ok: bool
    amplified_ok: bool
    static_displacement: float
    amplified_displacement: float
    max_cable_utilisation: float
    slack: str
    failing: str
    daf: float
    linear_min_tension: float
    message: str = ""
    amplified: MemberReport | None = None
    dynamic: MemberReport | None = None
    linear_peak_deflection: float = float("nan")

    @property
    def survives(self) -> bool:
        """A stable amplified equilibrium in which no member fails."""
        return bool(self.amplified_ok and self.amplified is not None and not self.amplified.failing)


def cable_loss_static(state, member: str, element: int, factor: float = 1.0):
    """Nonlinear static loss of cable ``member[element]`` from a StageState ``state`` (loads of that state kept):
    one stage of the staged engine removing the element (its end forces released as loads ramped to zero) and
    adding (factor - 1) x the released pull f_e (the cable's internal end forces at the state). Returns the
    StagedResult."""
    from bendact_cli.mechanics.stages import Stage, run_stages

    s = state.structure
    g = s.member(member).group
    m = s.model()
    fe = g.end_forces(*m.element_states(state.x, state.frames, g))[:, int(element)]
    extra = np.zeros((6, s.n_nodes))
    a, b = g.nodes[:, int(element)]
    extra[:, a] += (factor - 1.0) * fe[:6]
    extra[:, b] += (factor - 1.0) * fe[6:]
    st = Stage(f"loss_{member}_{element}", remove=((member, (int(element),)),),
               add_loads=extra if factor != 1.0 else None)
    return run_stages(s, [st])


def _damaged(structure, member: str, element: int):
    """The structure without element ``element`` of ``member`` and {member: original indices of the kept}."""
    from bendact_cli.mechanics.structure import Member

    mb = structure.member(member)
    keep = np.setdiff1d(np.arange(mb.n_elements), [int(element)])
    if keep.size == 0:
        return structure.without_member(member), {}
    return structure.with_member(Member(mb.name, mb.kind, mb.group.subset(keep))), {member: keep}


def _linear_peak_state(model, x, frames, lin):
    """The state x + u(t*), frames rotated by θ(t*) at the time t* of the linear response's largest translation."""
    from bendact_cli.mechanics import rotations as rot
    from bendact_cli.mechanics.modal import free_index

    tr = lin.transient
    f = free_index(model)
    n = model.n_nodes
    full = np.zeros(6 * n)
    gov = 6 * lin.peak_node + lin.peak_dof
    j = int(np.flatnonzero(f == gov)[0])
    k = int(np.argmax(np.abs(tr.u[j])))
    full[f] = tr.u[:, k]
    U = full.reshape(n, 6).T
    return x + U[:3], rot.rotate_frames(U[3:], frames)


def cable_loss_assessment(state, cables, *, factor: float = 2.0, line_mass=None, damping_ratio: float = 0.01,
                          duration=None, dt=None, capacities: MemberCapacities | None = None,
                          vertical: int = 1) -> list:
    """:class:`CableLossRow` for every ``(member, element)`` of ``cables`` removed from the StageState
    ``state``: nonlinear static (factor 1 and ``factor``) and the linear Newmark response
    (:func:`bendact_cli.mechanics.transient.cable_loss_response`); member checks against ``capacities``
    (:func:`member_report`) at the amplified state and at the linear response's peak; ``vertical`` the
    vertical axis (deflections positive downward)."""
    from bendact_cli.mechanics.transient import cable_loss_response

    rows = []
    x0 = state.x
    model = state.structure.model()
    carried = {}
    for mb in state.structure.members:
        if mb.kind == "cable":
            g = mb.group
            xa, xb = x0[:, g.nodes[0]], x0[:, g.nodes[1]]
            carried[mb.name] = (g.axial_force(xa, xb) > 0) & ~np.asarray(g.is_slack(xa, xb), bool)
    for member, e in cables:
        g = state.structure.member(member).group
        N = float(g.axial_force(*model.element_states(state.x, state.frames, g)[:2])[int(e)])
        name = f"{member}[{e}]"
        out = {}
        msg = []
        for tag, fac in (("static", 1.0), ("amplified", factor)):
            try:
                r = cable_loss_static(state, member, e, fac)
            except DesignError as exc:
                out[tag] = None
                msg.append(f"{tag}: {exc.one_line()}")
                continue
            out[tag] = r.final if r.success else None
            if not r.success:
                msg.append(f"{tag}: {r.message}")
        disp = {t: (float(np.max(np.linalg.norm(st.x - x0, axis=0))) if st is not None else float("nan"))
                for t, st in out.items()}
        damaged, imap = _damaged(state.structure, member, e)
        amp = out.get("amplified")
        arep = (member_report(damaged, amp.x, amp.frames, x0, capacities, carried, index_map=imap,
                              vertical=vertical) if amp is not None else None)
        util = arep.cable_utilisation if arep is not None else float("nan")
        slack = arep.slack if arep is not None else []
        failing = arep.failing if arep is not None else []
        drep, lin_defl = None, float("nan")
        try:
            lin = cable_loss_response(model, state.x, state.frames, member, int(e), line_mass=line_mass,
                                      damping_ratio=damping_ratio, duration=duration, dt=dt, factor=factor)
            daf, tmin = lin.amplification, lin.min_tension
            lin_defl = float(np.max(np.abs(lin.dynamic_peak[vertical])))
            if tmin > 0:      # the linear response is meaningful only while every other cable stays taut
                xp, Fp = _linear_peak_state(model, state.x, state.frames, lin)
                drep = member_report(damaged, xp, Fp, x0, capacities, carried, index_map=imap, vertical=vertical)
        except DesignError as exc:
            daf, tmin = float("nan"), float("nan")
            msg.append(f"linear: {exc.message}")
        rows.append(CableLossRow(name, N, out.get("static") is not None, amp is not None, disp["static"],
                                 disp["amplified"], util, " ".join(slack), " ".join(failing), daf, tmin,
                                 "; ".join(msg), arep, drep, lin_defl))
    return rows


def parse_cable_refs(structure, refs, key: str = "cable_loss.cables") -> list:
    """``["diagonals[9]", "cables_left", "each"]`` -> [(member, element), ...] of a Structure's cable
    members ("member" alone: all its elements; "each": every element of every real cable member, virtual
    ones excluded). Unknown names / indices raise DesignError naming ``key[i]``."""
    import re

    out = []
    cables = [m for m in structure.members if m.kind == "cable" and not m.name.startswith("virtual")]
    for i, ref in enumerate(refs):
        if ref == "each":
            out += [(m.name, k) for m in cables for k in range(m.n_elements)]
            continue
        mt = re.fullmatch(r"\s*([A-Za-z_][\w]*)\s*(?:\[\s*(\d+)\s*\])?\s*", str(ref))
        names = [m.name for m in cables]
        if mt is None or mt.group(1) not in names:
            raise DesignError(f"{ref!r} is not a cable (have {', '.join(names)}; 'name[k]' for element k, or "
                              "'each')", key=f"{key}[{i}]")
        m = next(m for m in cables if m.name == mt.group(1))
        if mt.group(2) is None:
            out += [(m.name, k) for k in range(m.n_elements)]
        else:
            k = int(mt.group(2))
            if k >= m.n_elements:
                raise DesignError(f"cable {m.name!r} has elements 0..{m.n_elements - 1}, not {k}", key=f"{key}[{i}]")
            out.append((m.name, k))
    return out


def cable_loss_checks(rows, stage: str) -> list:
    """Check rows of a cable-loss assessment, all of the amplified (pseudo-static) state:
    ``cable_loss_equilibrium:<cable>`` (1 when the amplified nonlinear static analysis keeps a stable
    equilibrium, else 0; >= 1); when it does: ``cable_loss_cables:<cable>`` (the largest remaining cable
    tension over its breaking force; < 1), ``cable_loss_rod:<cable>`` (peak rod utilisation; <= 1, when rods
    have capacities), ``cable_loss_struts:<cable>`` (largest strut compression over its buckling resistance;
    <= 1, when struts have one) and ``cable_loss_slack:<cable>`` (the number of cables that carried tension
    before the loss and are slack after it; <= 0). The location names the governing member."""
    from bendact_cli.design.checks import _check

    out = []
    for r in rows:
        out.append(_check(f"cable_loss_equilibrium:{r.cable}", f"the structure keeps a stable equilibrium after the "
                          f"sudden loss of {r.cable} (pseudo-static, released pull x dynamic amplification)",
                          1.0 if r.amplified_ok else 0.0, 1.0, "min", "-", stage, r.cable))
        if not r.amplified_ok:
            continue
        a = r.amplified
        out.append(_check(f"cable_loss_cables:{r.cable}", f"largest cable tension / breaking force after the "
                          f"loss of {r.cable} (amplified)", r.max_cable_utilisation, 1.0, "lt", "-", stage,
                          a.cable_at if a is not None else r.cable))
        if a is None:
            continue
        if np.isfinite(a.rod_utilisation):
            out.append(_check(f"cable_loss_rod:{r.cable}", f"peak rod utilisation |N|/A + |M|/W over f after the "
                              f"loss of {r.cable} (amplified)", a.rod_utilisation, 1.0, "max", "-", stage, a.rod_at))
        if np.isfinite(a.strut_utilisation):
            out.append(_check(f"cable_loss_struts:{r.cable}", f"largest strut compression / buckling resistance "
                              f"after the loss of {r.cable} (amplified)", a.strut_utilisation, 1.0, "max", "-",
                              stage, a.strut_at))
        lost = [f.split(" ")[0] for f in a.failing if f.endswith("(slack)")]
        out.append(_check(f"cable_loss_slack:{r.cable}", f"cables that carried tension and are slack after the loss "
                          f"of {r.cable} (amplified)", float(len(lost)), 0.0, "max", "-", stage, " ".join(lost)))
    return out


def cable_loss_table(rows) -> dict:
    """cable_loss.csv columns: per lost cable, the nonlinear static results (factor 1 and the amplified
    factor), the amplified state's member report (peak rod / cable / strut utilisations and where, max
    deflection, failing members), the linear Newmark response (DAF, lowest other-cable tension, peak
    deflection) and, when that response is valid, its member report at the peak (``dynamic_*``)."""
    f = lambda name: [getattr(r, name) for r in rows]   # noqa: E731

    def rep(which, attr, kind=float):
        v = [getattr(getattr(r, which), attr) if getattr(r, which) is not None else
             (float("nan") if kind is float else "") for r in rows]
        return np.array([" ".join(x) for x in v] if kind is list else v, dtype=float if kind is float else object)

    cols = {"cable": np.array(f("cable"), dtype=object), "force [N]": np.array(f("force"), float),
            "static_equilibrium": np.array(f("static_ok"), dtype=object),
            "amplified_equilibrium": np.array(f("amplified_ok"), dtype=object),
            "survives": np.array([r.survives for r in rows], dtype=object),
            "static_displacement [m]": np.array(f("static_displacement"), float),
            "amplified_displacement [m]": np.array(f("amplified_displacement"), float),
            "max_deflection [m]": rep("amplified", "max_deflection"),
            "rod_utilisation [-]": rep("amplified", "rod_utilisation"), "rod_at": rep("amplified", "rod_at", str),
            "max_cable_utilisation [-]": np.array(f("max_cable_utilisation"), float),
            "cable_at": rep("amplified", "cable_at", str),
            "strut_utilisation [-]": rep("amplified", "strut_utilisation"),
            "strut_at": rep("amplified", "strut_at", str),
            "slack": np.array(f("slack"), dtype=object), "failing": np.array(f("failing"), dtype=object),
            "linear_daf [-]": np.array(f("daf"), float),
            "linear_min_tension [N]": np.array(f("linear_min_tension"), float),
            "linear_peak_deflection [m]": np.array(f("linear_peak_deflection"), float),
            "dynamic_rod_utilisation [-]": rep("dynamic", "rod_utilisation"),
            "dynamic_cable_utilisation [-]": rep("dynamic", "cable_utilisation"),
            "dynamic_strut_utilisation [-]": rep("dynamic", "strut_utilisation"),
            "dynamic_max_deflection [m]": rep("dynamic", "max_deflection"),
            "dynamic_failing": rep("dynamic", "failing", list),
            "message": np.array(f("message"), dtype=object)}
    return cols


# --------------------------------------------------------------------------------------------------
# Geometrically nonlinear stability: imperfect structure, arc-length path, limit load factor (issue #15)


@dataclass(frozen=True)
class StabilityOptions:
    """Path following of a load case (``verify``'s ``stability`` block).

    max_load_factor: the path stops there (or at its first limit point); mode: the case's linear
    buckling mode (1-based) used as the imperfection shape, None for the perfect structure; amplitude [m]:
    its peak translation (EN 1993-1-1 5.3.2(11), e.g. L/300); cases: "uls" | "all"; max_steps: arc-length
    steps at most."""

    max_load_factor: float = 10.0
    mode: int | None = None
    amplitude: float = 0.0
    cases: str = "uls"
    max_steps: int = 200


@dataclass
class StabilityPath:
    """One case's path. limit_load_factor: the first limit point's λ (parabola through the three states
    around the extremum), else the last stable λ before the tangent's inertia changed (a bifurcation of
    the followed path), else the largest λ reached; kind: "limit point" | "bifurcation" |
    "none up to max_load_factor" | "path stopped"; alpha_cr: the case's linear buckling multiplier (when
    the imperfection needed it); start: (x, frames) of the path's λ = 0 state (imperfect, re-equilibrated);
    at_one: (x, frames, model) of the imperfect structure at λ = 1 (None if the path does not reach it
    stably)."""

    case: str
    path: object
    limit_load_factor: float
    kind: str
    mode: int | None
    amplitude: float
    alpha_cr: float
    start: tuple
    model: object
    at_one: tuple | None
    message: str = ""


def stability_path(model, reference, loaded, loads, opts: StabilityOptions, case: str = "") -> StabilityPath:
    """Follow the load case ``loads`` (6, n) [N] by arc length from ``reference`` (x, frames): the unloaded
    (erected, prestressed) state of ``model``, on the structure built imperfect in the shape of the
    case's buckling mode ``opts.mode`` (the linear buckling of reference -> ``loaded``, the perfect loaded
    state) scaled to ``opts.amplitude`` [m] (:func:`bendact_cli.mechanics.buckling.imperfect_model`),
    re-equilibrated unloaded by the static engine. See :class:`StabilityPath`."""
    from bendact_cli.mechanics.buckling import imperfect_model
    from bendact_cli.mechanics.continuation import arc_length
    from bendact_cli.mechanics.solvers.newton import solve_newton

    loads = np.asarray(loads, float)
    zero = model.with_loads(np.zeros_like(loads))
    alpha_cr = float("nan")
    if opts.mode is not None:
        b = linear_buckling(model, reference, loaded, n_modes=int(opts.mode))
        if b.shapes.shape[2] == 0:
            raise DesignError(f"case {case!r} has no buckling mode (no load multiplier makes its tangent singular: "
                              "its load does not soften the structure), so no imperfection in a buckling-mode shape; "
                              "omit stability.imperfection or exclude the case", key="stability.imperfection.mode")
        if b.shapes.shape[2] < opts.mode:
            raise DesignError(f"case {case!r} has {b.shapes.shape[2]} buckling mode(s), not {opts.mode}",
                              key="stability.imperfection.mode")
        alpha_cr = b.alpha_cr
        mi, xi, Fi = imperfect_model(zero, *reference, b.shapes[:, :, opts.mode - 1], float(opts.amplitude))
        eq = solve_newton(mi, xi, Fi, stability="off")
        if not eq.success:
            raise DesignError(f"case {case!r}: the imperfect structure has no equilibrium near its built shape "
                              f"({eq.message}); a smaller amplitude?", key="stability.imperfection.amplitude")
        start = (eq.x, eq.frames)
    else:
        mi, start = zero, (reference[0], reference[1])
    lam_max = float(opts.max_load_factor)
    path = arc_length(mi, *start, loads, first_load_step=lam_max / 40.0, lam_max=lam_max,
                      stop_after_limits=1, max_steps=int(opts.max_steps), tol=1e-8)
    lam = path.lam
    neg = np.array([p.negative for p in path.points])
    lost = np.flatnonzero(neg > neg[0])
    if path.limit_points and (lost.size == 0 or path.limit_points[0][0] <= lam[lost[0] - 1] + 1e-12
                              or lost[0] >= len(lam) - 2):
        value, kind = float(path.limit_points[0][0]), "limit point"
    elif lost.size:
        value, kind = float(lam[lost[0] - 1]), "bifurcation"
    elif path.success and lam.max() >= lam_max:
        value, kind = float(lam.max()), "none up to max_load_factor"
    else:
        value, kind = float(lam.max()), "path stopped"
    # the imperfect structure at λ = 1 (second-order internal forces): from the stable point below it
    at_one = None
    below = np.flatnonzero((lam <= 1.0) & (neg == neg[0]))
    rising = np.all(np.diff(lam[: below[-1] + 2]) > 0) if below.size and below[-1] + 1 < lam.size else False
    if value >= 1.0 and below.size and rising:
        p0 = path.points[below[-1]]
        sol = solve_newton(mi.with_loads(loads), p0.x, p0.frames, stability="off")
        if sol.success:
            at_one = (sol.x, sol.frames, mi.with_loads(loads))
    return StabilityPath(case, path, value, kind, opts.mode, float(opts.amplitude) if opts.mode else 0.0,
                         alpha_cr, start, mi, at_one, path.message)


def stability_checks(paths: dict) -> list:
    """``limit_load_factor:<case>`` Check rows (>= 1) of {case: StabilityPath}."""
    from bendact_cli.design.checks import _check

    rows = []
    for name, sp in paths.items():
        what = (f"imperfect (mode {sp.mode}, {1e3 * sp.amplitude:.3g} mm)" if sp.mode else "perfect")
        rows.append(_check(f"limit_load_factor:{name}",
                           f"load factor of the first limit point / loss of stability on the {what} structure "
                           f"(arc length; {sp.kind})", sp.limit_load_factor, 1.0, "min", "-", name))
    return rows


def stability_table(paths: dict) -> dict:
    """stability.csv columns: case, imperfection, limit load factor and its kind, αcr, steps, message."""
    c = list(paths.values())
    return {"case": np.array([p.case for p in c], dtype=object),
            "imperfection_mode": np.array([p.mode or 0 for p in c]),
            "imperfection_amplitude [m]": np.array([p.amplitude for p in c]),
            "alpha_cr [-]": np.array([p.alpha_cr for p in c]),
            "limit_load_factor [-]": np.array([p.limit_load_factor for p in c]),
            "kind": np.array([p.kind for p in c], dtype=object),
            "steps": np.array([len(p.path.points) - 1 for p in c]),
            "max_load_factor_reached [-]": np.array([float(p.path.lam.max()) for p in c]),
            "message": np.array([p.message for p in c], dtype=object)}


def path_table(sp: StabilityPath, stations: dict) -> dict:
    """path_<case>.csv: the load-displacement curve, one row per converged arc-length step: load factor,
    arc length [m], vertical deflection (positive downward, from the path's λ = 0 state) at ``stations``
    {name: node}, negative eigenvalues of the tangent, Newton iterations."""
    pts = sp.path.points
    cols = {"step": np.arange(len(pts)), "load_factor [-]": sp.path.lam,
            "arc_length [m]": np.array([p.s for p in pts])}
    for name, node in stations.items():
        cols[f"deflection_{name} [m]"] = -sp.path.displacement(int(node), 1)
    cols["negative_eigenvalues"] = np.array([p.negative for p in pts])
    cols["iterations"] = np.array([p.iterations for p in pts])
    return cols


def rod_utilisation_of_state(model, x, frames, node_s, A: float, W: float, fd: float, at: str = "max",
                             rod: str = "rod"):
    """N/Nu + M/Mu of the rod group ``rod`` of ``model`` at the state (x (3, n), frames (3, 3, n)), at its peak
    (``at="max"``: element ends and Gauss points) or the midspan section, as
    :func:`bendact_cli.design.checks.rod_utilisation_at` does for an ArchState; node_s (n_el + 1,) [m] the
    rod nodes' reference arc lengths. Returns (utilisation, s [m])."""
    from bendact_cli.design.checks import rod_utilisation_at
    from bendact_cli.design.tied_arch import _element_end_section_forces

    g = next(g for g in model.groups if g.name == rod)
    N_ends, _, M_ends = _element_end_section_forces(g, x, frames)
    sr = g.section_resultants(*model.element_states(x, frames, g))
    s = np.asarray(node_s, float)
    view = _RodForces(s, 0.5 * (s[:-1] + s[1:]), N_ends, M_ends, sr["force"][0], sr["moment"][2])
    return rod_utilisation_at(view, A, W, fd, at)


@dataclass
class _RodForces:
    """The rod section forces of a state in the form of an ArchState (for the utilisation helpers)."""

    node_s: np.ndarray
    rod_s: np.ndarray
    N_ends: np.ndarray
    M_ends: np.ndarray
    N: np.ndarray
    M: np.ndarray


def imperfect_case(model, reference, loaded, loads, mode: int, amplitude: float):
    """A load case re-run by the engine's load-controlled Newton (with its stability watch) on the structure
    built imperfect: ``mode`` (1-based) of the case's linear buckling (reference -> loaded states of
    ``model``) scaled to ``amplitude`` [m] (:func:`bendact_cli.mechanics.buckling.imperfect_model`),
    re-equilibrated unloaded, then loaded by ``loads`` (6, n) [N]. Returns (success, message, model_imp
    (with the loads), x, frames, alpha_cr, load_factor reached): a limit point below the case's load is
    success False (the watch stops there)."""
    from bendact_cli.mechanics.buckling import imperfect_model
    from bendact_cli.mechanics.solvers.newton import solve_newton

    loads = np.asarray(loads, float)
    b = linear_buckling(model, reference, loaded, n_modes=int(mode))
    if b.shapes.shape[2] < mode:
        raise DesignError(f"the case has {b.shapes.shape[2]} buckling mode(s), not {mode}", key="imperfection.mode")
    mi, xi, Fi = imperfect_model(model.with_loads(np.zeros_like(loads)), *reference, b.shapes[:, :, mode - 1],
                                 float(amplitude))
    eq = solve_newton(mi, xi, Fi, stability="off")
    if not eq.success:
        return False, f"imperfect structure unloaded: {eq.message}", mi, eq.x, eq.frames, b.alpha_cr, 0.0
    ml = mi.with_loads(loads)
    sol = solve_newton(ml, eq.x, eq.frames, load_steps=8)
    return sol.success, sol.message, ml, sol.x, sol.frames, b.alpha_cr, float(sol.load_factor)
