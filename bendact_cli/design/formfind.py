"""Form-finding of geometrically exact rods (thesis ch. 3): the procedure behind ``bendact formfind``.

Pure: builds the staged engine's :class:`~bendact_cli.mechanics.structure.Structure` and stage
list (:mod:`bendact_cli.mechanics.stages`) from plain parameters, runs them with dynamic relaxation
or Newton (:func:`~bendact_cli.mechanics.stages.run_stages`), and collects nodal, element and
history arrays and summary scalars.  No files, no printing, no spec objects (the command layer converts the
validated spec into the dataclasses below).

Units: SI (m, N, N m, Pa, rad) everywhere.  Arrays carry the entity axis last.

Modelling choices (where the thesis leaves room)
------------------------------------------------
* Rest lengths.  A rod whose rest shape is straight gets equal element rest lengths L0/n.
  A rod with a curved rest shape (Bathe-Bolourchi bend) gets the chord lengths of the rest
  shape's discretisation (scaled to sum to L0 when L0 is given) and the rest curvature
  K0 = log(Lambda_i^T Lambda_j) / L_e of the rest shape's frames, so that the rest shape is
  exactly stress-free (arc lengths would leave a spurious axial pre-strain of order dphi^2/24).
* Stage semantics.  Held values (positions, frames) are targets; a stage applies its motions to
  the targets left by the previous stage and becomes one engine stage with ``Support(position,
  frame)`` for every held node.  DR imposes the targets at once (thesis §3.5.2); Newton steps them
  (and the stage's loads) through ``load_steps``: N equal steps of the stage's path, or, for unequal
  load factors (the Bathe-Bolourchi 300/450/600 lb), one engine stage per factor with the targets and
  loads interpolated at it (frames along the geodesic), so every factor is a converged state.
* Loads of a stage replace those of the previous stage; the engine ramps them from the previous
  stage's loads to the new ones (Newton), DR applies the new ones at once.
* Joints are the engine's RigidLink at coincident nodes (stiffness_factor x the stiffest rod element
  end stiffness at either node; pinned: no rotational stiffness).
* ``initial_frames = "interpolate"``: the inner node frames of a rod are spherically interpolated
  between the target frames of its first and last node before the first stage (thesis §3.6.1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any, Callable, Optional, Sequence

import numpy as np

from bendact_cli.errors import ConvergenceError, DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.model import DOF_NAMES, BeamSection, Model
from bendact_cli.mechanics.stages import Stage, Support, run_stages
from bendact_cli.mechanics.structure import StructureBuilder

__all__ = [
    "SectionProperties",
    "section_properties",
    "RodInput",
    "SupportInput",
    "FrameTarget",
    "MotionInput",
    "LoadInput",
    "StageInput",
    "SolverInput",
    "FormfindProblem",
    "FormfindResult",
    "straight_geometry",
    "arc_geometry",
    "polyline_geometry",
    "check_rigid_body_modes",
    "build_model",
    "run_formfind",
    "elastica_reference",
    "circle_reference",
]


# ==============================================================================================
# sections
# ==============================================================================================
@dataclass(frozen=True)
class SectionProperties:
    """Section properties A, AQ2, AQ3 [m^2], J, I2, I3 [m^4] and moduli E, G [Pa]."""

    A: float
    AQ2: float
    AQ3: float
    J: float
    I2: float
    I3: float
    E: float
    G: float
    density: float = 0.0

    def __post_init__(self):
        for name in ("A", "AQ2", "AQ3", "J", "I2", "I3", "E", "G"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise DesignError(f"must be positive and finite, got {v!r}", key=f"section.{name}")

    def beam_section(self) -> BeamSection:
        return BeamSection.from_properties(self.E, self.G, self.A, self.AQ2, self.AQ3, self.J,
                                           self.I2, self.I3, density=self.density)

    def shear_factor(self, length: float) -> float:
        """alpha = 12 E I2 / (G AQ3 L0^2) (thesis eq. 49) [-]."""
        return 12.0 * self.E * self.I2 / (self.G * self.AQ3 * length**2)


def section_properties(shape: str, E: float, G: float, density: float = 0.0, **dims: float) -> SectionProperties:
    """Properties of a named cross-section.

    ``rectangle``: ``b`` along a2, ``h`` along a3 [m]: I2 = b h^3/12, I3 = h b^3/12, shear areas
    5/6 A, torsion constant by the Saint-Venant series approximation.
    ``chs``: ``De``, ``t`` [m]: I2 = I3, J = 2 I, shear areas A/2 (thin tube).
    ``circle``: ``D`` [m]: J = 2 I, shear areas 0.9 A.
    """
    if shape == "rectangle":
        b, h = dims["b"], dims["h"]
        A = b * h
        a, c = max(b, h), min(b, h)
        J = a * c**3 * (1.0 / 3.0 - 0.21 * c / a * (1.0 - c**4 / (12.0 * a**4)))
        return SectionProperties(A, 5.0 / 6.0 * A, 5.0 / 6.0 * A, J, b * h**3 / 12.0, h * b**3 / 12.0, E, G, density)
    if shape == "chs":
        De, t = dims["De"], dims["t"]
        Di = De - 2.0 * t
        if not (0.0 <= Di < De):
            raise DesignError(f"wall thickness {t!r} m too large for De = {De!r} m", key="section.t")
        A = math.pi / 4.0 * (De**2 - Di**2)
        I = math.pi / 64.0 * (De**4 - Di**4)  # noqa: E741
        return SectionProperties(A, 0.5 * A, 0.5 * A, 2.0 * I, I, I, E, G, density)
    if shape == "circle":
        D = dims["D"]
        A = math.pi * D**2 / 4.0
        I = math.pi * D**4 / 64.0  # noqa: E741
        return SectionProperties(A, 0.9 * A, 0.9 * A, 2.0 * I, I, I, E, G, density)
    raise DesignError(f"unknown section shape {shape!r}; allowed: rectangle, chs, circle", key="section.shape")


# ==============================================================================================
# geometry
# ==============================================================================================
def _unit(v, what: str) -> np.ndarray:
    v = np.asarray(v, float).reshape(3)
    n = np.linalg.norm(v)
    if not n > 0:
        raise DesignError(f"{what} must be a non-zero vector", key=what)
    return v / n


def _frames_along(tangents: np.ndarray, a2_direction) -> np.ndarray:
    return rot.frame_from_tangent(tangents, np.asarray(a2_direction, float))


def straight_geometry(start, end, n_elements: int, a2_direction=(0.0, 0.0, 1.0)):
    """Nodes (3, n+1) [m] and frames (3, 3, n+1) of a straight rod (a2 = part of ``a2_direction``
    normal to the rod)."""
    start = np.asarray(start, float)
    end = np.asarray(end, float)
    d = end - start
    if not np.linalg.norm(d) > 0:
        raise DesignError("start and end coincide", key="geometry.straight")
    t = np.linspace(0.0, 1.0, n_elements + 1)
    x = start[:, None] + d[:, None] * t[None, :]
    return x, _frames_along(np.repeat(d[:, None], n_elements + 1, axis=1), a2_direction)


def arc_geometry(start, sweep: float, n_elements: int, normal=(0.0, 0.0, 1.0), end=None,
                 tangent=None, radius=None, a2_direction=None):
    """Circular arc with the tangent turning by ``sweep`` [rad] (counter-clockwise about ``normal``).

    Either ``end`` [m] is given (arc through ``start`` and ``end``), or ``tangent`` and ``radius``
    [m] (arc leaving ``start`` along ``tangent``).  Nodes at equal arc length.  ``a2_direction``
    defaults to ``normal`` (in-plane bending about a2).  Returns (x (3, n+1), frames (3, 3, n+1)).
    """
    nrm = _unit(normal, "geometry.arc.normal")
    start = np.asarray(start, float)
    if end is not None:
        end = np.asarray(end, float)
        d = end - start
        d_in = d - d.dot(nrm) * nrm
        if abs(d.dot(nrm)) > 1e-9 * max(np.linalg.norm(d), 1.0):
            raise DesignError("arc end is not in the plane through start normal to 'normal'", key="geometry.arc.end")
        c = np.linalg.norm(d_in)
        e = d_in / c
        t0 = rot.rotation_about_axis(nrm, -0.5 * sweep) @ e
        R = c / (2.0 * abs(math.sin(0.5 * sweep)))
    else:
        t0 = np.asarray(tangent, float)
        t0 = t0 - t0.dot(nrm) * nrm
        if not np.linalg.norm(t0) > 0:
            raise DesignError("arc tangent is parallel to its normal", key="geometry.arc.tangent")
        t0 = t0 / np.linalg.norm(t0)
        R = float(radius)
    sgn = 1.0 if sweep > 0 else -1.0
    # centre: to the left of t0 (about nrm) for a counter-clockwise turn
    towards = np.cross(nrm, t0) * sgn
    centre = start + R * towards
    phi = np.linspace(0.0, sweep, n_elements + 1)
    r0 = start - centre
    Rs = rot.expm_so3(nrm[:, None] * phi[None, :])              # (3, 3, n+1)
    x = centre[:, None] + np.einsum("ijn,j->in", Rs, r0)
    tang = np.einsum("ijn,j->in", Rs, t0)
    return x, _frames_along(tang, nrm if a2_direction is None else a2_direction)


def polyline_geometry(points, n_elements: int, a2_direction=(0.0, 0.0, 1.0)):
    """Nodes at equal arc length along the polyline ``points`` (k, 3) [m], frames parallel-transported."""
    from bendact_cli.mechanics.model import rod_from_points

    p = np.asarray(points, float)
    if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 2:
        raise DesignError("points must be a list of at least two [x, y, z]", key="geometry.points")
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    if np.any(seg <= 0):
        raise DesignError("consecutive points coincide", key="geometry.points")
    s = np.concatenate([[0.0], np.cumsum(seg)])
    si = np.linspace(0.0, s[-1], n_elements + 1)
    x = np.stack([np.interp(si, s, p[:, k]) for k in range(3)])
    return rod_from_points(x, a2_direction)


# ==============================================================================================
# problem description (plain parameters)
# ==============================================================================================
@dataclass(frozen=True)
class FrameTarget:
    """A target frame.

    kind ``"rotations"``: ``rotations`` = sequence of (axis, angle) applied in order to a base
    frame, ``axis`` a (3,) global vector or an int 0/1/2 (a director of the frame at that moment);
    kind ``"matrix"``: ``matrix`` (3, 3) absolute; kind ``"tangent"``: ``tangent`` (3,) and
    optional ``a2`` (3,) (default the rod's a2 direction).
    """

    kind: str
    rotations: tuple = ()
    matrix: Optional[np.ndarray] = None
    tangent: Optional[np.ndarray] = None
    a2: Optional[np.ndarray] = None

    def resolve(self, base: np.ndarray, a2_default, where: str) -> np.ndarray:
        if self.kind == "rotations":
            R = np.array(base, float)
            for axis, angle in self.rotations:
                if isinstance(axis, (int, np.integer)):
                    ax = R[:, int(axis)]
                else:
                    ax = _unit(axis, f"{where}.axis")
                R = rot.rotation_about_axis(ax, angle) @ R
            return R
        if self.kind == "matrix":
            R = np.asarray(self.matrix, float)
            if not rot.is_rotation(R, tol=1e-6):
                raise DesignError("frame is not a rotation matrix (orthonormal columns, det +1)", key=where)
            u, _, vt = np.linalg.svd(R)          # nearest rotation: removes rounding of printed values
            return u @ vt
        if self.kind == "tangent":
            hint = a2_default if self.a2 is None else self.a2
            t = _unit(self.tangent, f"{where}.tangent")
            h = np.asarray(hint, float)
            if np.linalg.norm(np.cross(t, h)) < 1e-9 * np.linalg.norm(h):
                raise DesignError("a2 is parallel to the tangent", key=f"{where}.a2")
            return rot.frame_from_tangent(t, h)
        raise DesignError(f"unknown frame kind {self.kind!r}", key=where)


@dataclass(frozen=True)
class RodInput:
    """One rod.

    x0 (3, n+1) [m], frames0 (3, 3, n+1): initial nodes and frames;
    rest_length (n,) [m]; rest_curvature (3, n) [1/m] (material); section; a2_direction (3,).
    initial_frames: "geometry" or "interpolate".
    """

    name: str
    x0: np.ndarray
    frames0: np.ndarray
    rest_length: np.ndarray
    rest_curvature: np.ndarray
    section: SectionProperties
    a2_direction: np.ndarray
    initial_frames: str = "geometry"
    rest_strain: Optional[np.ndarray] = None     # (3, n) material Gamma0 (None: e1)

    @property
    def n_elements(self) -> int:
        return self.x0.shape[1] - 1

    @property
    def target_length(self) -> float:
        return float(np.sum(self.rest_length))


def rod_input(name: str, x0, frames0, section: SectionProperties, length: float | None = None,
              rest: str | tuple = "straight", a2_direction=(0.0, 0.0, 1.0),
              initial_frames: str = "geometry") -> RodInput:
    """Assemble a :class:`RodInput` from an initial geometry.

    ``rest``: ``"straight"`` (K0 = 0, equal rest lengths L0/n with L0 = ``length`` or the initial
    polyline length), ``"initial"`` (the initial geometry is stress-free) or a tuple
    ``(x_rest (3, n+1), frames_rest (3, 3, n+1))`` giving the stress-free shape.
    """
    x0 = np.asarray(x0, float)
    frames0 = np.asarray(frames0, float)
    n = x0.shape[1] - 1
    chords0 = np.linalg.norm(np.diff(x0, axis=1), axis=0)
    if isinstance(rest, str) and rest == "straight":
        L0 = float(np.sum(chords0)) if length is None else float(length)
        rest_length = np.full(n, L0 / n)
        K0 = np.zeros((3, n))
        G0 = None
    else:
        if isinstance(rest, str):
            if rest != "initial":
                raise DesignError(f"unknown rest shape {rest!r}", key=f"rods.{name}.rest_shape")
            xr, Fr = x0, frames0
        else:
            xr, Fr = (np.asarray(a, float) for a in rest)
            if xr.shape != x0.shape:
                raise DesignError("rest shape must have the rod's number of nodes", key=f"rods.{name}.rest_shape")
        chords = np.linalg.norm(np.diff(xr, axis=1), axis=0)
        scale = 1.0 if length is None else float(length) / float(np.sum(chords))
        rest_length = chords * scale
        theta = rot.logm_so3(np.einsum("kin,kjn->ijn", Fr[:, :, :-1], Fr[:, :, 1:]))
        K0 = theta / rest_length[None, :]
        # Gamma0 = Lambda_r^T d / |d|: the chord direction in the reference frame (e1 for an arc)
        Rr = np.einsum("ikn,kjn->ijn", Fr[:, :, :-1], rot.expm_so3(0.5 * theta))
        G0 = np.einsum("kin,kn->in", Rr, np.diff(xr, axis=1)) / chords[None, :]
    if not np.all(rest_length > 0):
        raise DesignError("element rest lengths must be positive", key=f"rods.{name}.length")
    return RodInput(name, x0, frames0, rest_length, K0, section, np.asarray(a2_direction, float), initial_frames,
                    G0)


@dataclass(frozen=True)
class SupportInput:
    """Held DoFs of node ``node`` of rod ``rod``: ``hold`` (6,) bool (ux..wz, spatial);
    ``position`` (3,) [m] target (None: initial); ``frame`` FrameTarget (None: initial frame;
    only with all rotations held; ``rotations`` are applied to the initial frame)."""

    rod: str
    node: int
    hold: tuple
    position: Optional[np.ndarray] = None
    frame: Optional[FrameTarget] = None
    label: str = ""


@dataclass(frozen=True)
class MotionInput:
    """Prescribed motion of a held node in a stage: ``frame`` FrameTarget resolved on the node's
    target frame at the start of the stage (``frame_base="current"``) or on its initial frame
    (``"initial"``); ``move`` (3,) [m] or ``position`` (3,) [m]."""

    rod: str
    node: int
    frame: Optional[FrameTarget] = None
    frame_base: str = "current"
    move: Optional[np.ndarray] = None
    position: Optional[np.ndarray] = None
    label: str = ""


@dataclass(frozen=True)
class LoadInput:
    """Point force (3,) [N] and moment (3,) [N m] (global components) at a node."""

    rod: str
    node: int
    force: np.ndarray
    moment: np.ndarray


@dataclass(frozen=True)
class JointInput:
    """A connection of two coincident nodes ``(rod_a, node_a)`` and ``(rod_b, node_b)``.

    ``kind``: ``"rigid"`` (translations and the relative rotation of the initial frames kept) or
    ``"pinned"`` (translations only); ``stiffness_factor``: penalty stiffness relative to the
    stiffest adjacent element (the joint's compliance is ~1/stiffness_factor of an element's).
    """

    rod_a: str
    node_a: int
    rod_b: str
    node_b: int
    kind: str = "rigid"
    stiffness_factor: float = 1e3
    label: str = ""


@dataclass(frozen=True)
class StageInput:
    """A stage: motions, loads (None: keep the previous stage's), Newton load steps (None: solver default)."""

    name: str
    motions: tuple = ()
    loads: Optional[tuple] = None
    load_steps: Any = None


@dataclass(frozen=True)
class SolverInput:
    """``method`` "dr" or "newton" and the keyword settings of that solver (see the core's
    ``solve_dr`` / ``solve_newton``)."""

    method: str = "dr"
    settings: dict = field(default_factory=dict)


@dataclass(frozen=True)
class FormfindProblem:
    rods: tuple
    supports: tuple
    stages: tuple
    solver: SolverInput
    loads: tuple = ()
    theory: Optional[str] = None          # "elastica" | "circle" | None
    theory_rod: Optional[str] = None
    gravity: Optional[np.ndarray] = None  # (3,) [m/s^2] self-weight acceleration, in every stage
    joints: tuple = ()                    # JointInput
    up: Optional[np.ndarray] = None       # (3,) direction of positive heights (None: see _up_direction)


# ==============================================================================================
# model building
# ==============================================================================================
@dataclass
class RodLayout:
    """Where a rod lives in the model: node indices (n+1,), element slice in the beam group."""

    name: str
    nodes: np.ndarray
    elements: slice
    rest_length: np.ndarray


def build_structure(problem: FormfindProblem):
    """The rods, supports and joints as the staged engine's
    :class:`~bendact_cli.mechanics.structure.Structure` (nodes named ``rod.start``, ``rod.k``, ``rod.end``;
    joints as the engine's :class:`~bendact_cli.mechanics.structure.RigidLink` without offset), checked
    for free rigid-body motions.

    Returns ``(structure, layouts, targets, gidx)`` where targets = {node: [position (3,), frame (3, 3)
    or None]} are the supports' held values before the first stage and ``gidx(rod, node, where)`` the
    node index of a rod node.
    """
    layouts: list[RodLayout] = []
    xs, Fs = [], []
    offset = 0
    e_offset = 0
    by_name = {r.name: r for r in problem.rods}
    for rod in problem.rods:
        n = rod.n_elements
        layouts.append(RodLayout(rod.name, np.arange(offset, offset + n + 1), slice(e_offset, e_offset + n),
                                 rod.rest_length))
        xs.append(rod.x0)
        Fs.append(rod.frames0.copy())
        offset += n + 1
        e_offset += n
    lay = {L.name: L for L in layouts}

    def gidx(rod: str, node: int, where: str) -> int:
        if rod not in lay:
            raise DesignError(f"unknown rod {rod!r}", key=where)
        if not 0 <= node <= by_name[rod].n_elements:
            raise DesignError(f"node {node} out of range 0..{by_name[rod].n_elements}", key=where)
        return int(lay[rod].nodes[node])

    x = np.concatenate(xs, axis=1)
    F = np.concatenate(Fs, axis=2)
    n_nodes = x.shape[1]
    fixed = np.zeros((6, n_nodes), bool)
    targets: dict[int, list] = {}
    for k, s in enumerate(problem.supports):
        where = s.label or f"supports[{k}]"
        g = gidx(s.rod, s.node, where)
        hold = np.asarray(s.hold, bool)
        fixed[:, g] |= hold
        pos = x[:, g].copy() if s.position is None else np.asarray(s.position, float)
        frame = None
        if np.all(hold[3:]):
            base = F[:, :, g]
            frame = base.copy() if s.frame is None else s.frame.resolve(base, by_name[s.rod].a2_direction, where)
        elif s.frame is not None:
            raise DesignError("a target frame needs all three rotations held", key=where)
        targets[g] = [pos, frame]

    # initial frames by spherical interpolation between the rod's end targets (thesis §3.6.1)
    for rod, L in zip(problem.rods, layouts):
        if rod.initial_frames == "interpolate":
            a, b = int(L.nodes[0]), int(L.nodes[-1])
            if a not in targets or b not in targets or targets[a][1] is None or targets[b][1] is None:
                raise DesignError("initial_frames 'interpolate' needs the rotations of both end nodes held",
                                  key=f"rods.{rod.name}.initial_frames")
            t = np.linspace(0.0, 1.0, rod.n_elements + 1)
            F[:, :, L.nodes] = rot.interpolate_frames(targets[a][1], targets[b][1], t)

    names = _node_names(layouts)
    b = StructureBuilder()
    b.add_nodes(x, F, names=names)
    for rod, L in zip(problem.rods, layouts):
        b.rod(rod.name, np.vstack([L.nodes[:-1], L.nodes[1:]]), rod.section.beam_section(),
              rest_length=rod.rest_length, rest_curvature=rod.rest_curvature, rest_strain=rod.rest_strain)
    if problem.joints:
        _add_joints(b, problem, gidx, x)
    for g in targets:
        b.hold(g, [DOF_NAMES[r] for r in np.flatnonzero(fixed[:, g])])
    structure = b.build()
    check_rigid_body_modes(structure.model(), names=names)
    return structure, layouts, targets, gidx


def build_model(problem: FormfindProblem):
    """The core Model of :func:`build_structure`'s structure (rods, joints, held DoFs; no targets, no
    loads): ``(model, layouts, targets, gidx)``."""
    structure, layouts, targets, gidx = build_structure(problem)
    return structure.model(), layouts, targets, gidx


def _add_joints(builder: StructureBuilder, problem, gidx, x) -> None:
    """Penalty joints (the engine's RigidLink at coincident nodes, stress free in the initial state);
    stiffness = stiffness_factor x the stiffest rod element end stiffness at either node (one member
    per kind and factor)."""
    size = max(float(np.max(np.ptp(x, axis=1))), 1e-12)
    sets: dict[tuple, list] = {}
    for k, j in enumerate(problem.joints):
        where = j.label or f"joints[{k}]"
        a, b = gidx(j.rod_a, j.node_a, where), gidx(j.rod_b, j.node_b, where)
        if a == b:
            raise DesignError("a joint needs two different nodes", key=where)
        gap = float(np.linalg.norm(x[:, b] - x[:, a]))
        if gap > 1e-9 * size:
            raise DesignError(f"joint nodes {j.rod_a}.{j.node_a} and {j.rod_b}.{j.node_b} are {gap:.4g} m apart "
                              "in the initial geometry; they must coincide", key=where)
        if j.kind not in ("rigid", "pinned"):
            raise DesignError(f"unknown joint kind {j.kind!r}; allowed: rigid, pinned", key=where)
        sets.setdefault((j.kind, float(j.stiffness_factor)), []).append((a, b))
    for (kind, factor), pairs in sets.items():
        builder.joints(f"joints.{kind}.{factor:g}", np.array(pairs, int).T, kind=kind, stiffness_factor=factor)


def _node_names(layouts) -> list[str]:
    names = []
    for L in layouts:
        n = len(L.nodes) - 1
        for k in range(n + 1):
            names.append(f"{L.name}.{'start' if k == 0 else 'end' if k == n else k}")
    return names


def check_rigid_body_modes(model: Model, names: Sequence[str] | None = None) -> None:
    """Raise DesignError if the supports leave a rigid-body motion of a connected part free.

    For each connected part, the 6 infinitesimal rigid-body modes (3 translations, 3 rotations
    about the part's centroid) restricted to the held DoFs must have rank 6.
    """
    n = model.n_nodes
    parent = np.arange(n)

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for g in model.groups:
        for a, b in np.asarray(g.nodes).T:  # set-up only, not a hot path
            ra, rb = find(a), find(b)
            if ra != rb:
                parent[ra] = rb
    roots = np.array([find(a) for a in range(n)])
    held = model.held_dofs()
    for r in np.unique(roots):
        nodes = np.flatnonzero(roots == r)
        xc = model.positions[:, nodes]
        c = xc.mean(axis=1, keepdims=True)
        d = xc - c
        m = len(nodes)
        modes = np.zeros((6, m, 6))            # (dof, node, mode)
        for k in range(3):
            modes[k, :, k] = 1.0
            e = np.zeros(3)
            e[k] = 1.0
            modes[:3, :, 3 + k] = np.cross(e[:, None], d, axis=0)
            modes[3 + k, :, 3 + k] = 1.0
        # rotational DoFs of nodes without rotational stiffness are irrelevant (auto-held)
        h = held[:, nodes]
        A = modes[h]                            # (n_held, 6)
        scale = max(float(np.max(np.abs(d))), 1.0)
        A = A / np.where(np.arange(6) >= 3, scale, 1.0)[None, :]
        if A.shape[0] == 0:
            rank, null = 0, np.eye(6)[:, 0]
        else:
            _, sv, vt = np.linalg.svd(A, full_matrices=True)
            rank = int(np.sum(sv > 1e-9 * max(sv[0], 1e-300)))
            null = vt[-1]
        if rank < 6:
            t, w = null[:3], null[3:]
            def fmt(v):
                v = v / np.linalg.norm(v)
                v = v * np.sign(v[np.argmax(np.abs(v))])
                return "(" + ", ".join(f"{c + 0.0:.3g}" for c in np.where(np.abs(v) < 1e-9, 0.0, v)) + ")"

            if np.linalg.norm(w) > 1e-6 * np.linalg.norm(null):
                w_si = w / scale
                point = c[:, 0] + np.cross(w_si, t) / float(w_si @ w_si)
                desc = (f"a rotation about the axis {fmt(w)} through "
                        f"({', '.join(f'{q + 0.0:.4g}' for q in np.where(np.abs(point) < 1e-12, 0.0, point))}) m")
            else:
                desc = f"a translation along {fmt(t)}"
            first = names[nodes[0]] if names else str(nodes[0])
            raise DesignError(f"the supports leave a rigid-body motion free ({desc}) of the part containing "
                              f"node {first}; hold more translations or rotations", key="supports")


def _self_weight(problem, layouts, n_nodes: int) -> np.ndarray:
    """Nodal self-weight (6, n) [N]: rho A L0 g of each element, half to each of its nodes."""
    P = np.zeros((6, n_nodes))
    if problem.gravity is None:
        return P
    g = np.asarray(problem.gravity, float)
    for rod, L in zip(problem.rods, layouts):
        w = rod.section.density * rod.section.A * rod.rest_length          # (n_el,) kg
        for end in (L.nodes[:-1], L.nodes[1:]):
            np.add.at(P[:3], (slice(None), end), 0.5 * g[:, None] * w[None, :])
    return P


def _nodal_loads(loads: Sequence[LoadInput], n_nodes: int, gidx) -> np.ndarray:
    P = np.zeros((6, n_nodes))
    for k, ld in enumerate(loads):
        g = gidx(ld.rod, ld.node, f"loads[{k}]")
        P[:3, g] += np.asarray(ld.force, float)
        P[3:, g] += np.asarray(ld.moment, float)
    return P


# ==============================================================================================
# closed-form references
# ==============================================================================================
def elastica_reference(chord: float, length: float, n_points: int = 201) -> dict:
    """Inflexional elastica with inflexions at both ends (pinned-pinned Euler arch) of arc length
    ``length`` [m] over ``chord`` [m].

    L / chord = K(k) / (2E(k) - K(k)), lambda = L / (2K), midspan height h = 2 k lambda, end angle
    alpha = 2 asin(k); shape and curvature from :mod:`bendact_cli.mechanics.elastica` (eqs. 56-58).
    Returns s (n_points,), x, y (in the chord frame: x along the chord, y towards the bulge),
    kappa [1/m], height [m], end_angle [rad], k.
    """
    from scipy.optimize import brentq
    from scipy.special import ellipe, ellipk

    from bendact_cli.mechanics import elastica as el

    ratio = length / chord
    if not ratio > 1.0:
        raise DesignError(f"the elastica needs a length longer than the chord (L/c = {ratio:.6g})", key="theory")

    def f(m):
        K, E = ellipk(m), ellipe(m)
        return K / (2.0 * E - K) - ratio

    # L/c grows from 1 (m -> 0) to infinity where 2E = K (m ~ 0.8261)
    m_max = brentq(lambda m: 2.0 * ellipe(m) - ellipk(m), 0.5, 0.99)
    m = brentq(f, 1e-14, m_max * (1 - 1e-12))
    k = math.sqrt(m)
    lc = math.pi * length / (2.0 * float(ellipk(m)))     # one half-wave between inflexions (eq. 59)
    lam = lc / math.pi

    def omega_at(ss):
        return el.omega_of_arc_length(np.asarray(ss, float), k, lc)

    def kappa_at(ss):  # curvature magnitude, positive towards the bulge
        return -el.curvature(omega_at(ss), k, lc)

    def sin_theta_at(ss):  # sin(theta) with sin(theta/2) = k sin(omega)
        sw = np.sin(omega_at(ss))
        return 2.0 * k * sw * np.sqrt(1.0 - (k * sw) ** 2)

    s = np.linspace(0.0, length, n_points)
    x, y = el.coordinates(omega_at(s), k, lc)   # eq. 56 in the chord frame, origin at the first end
    return {"s": s, "x": x, "y": y, "kappa": kappa_at(s), "height": 2.0 * k * lam,
            "end_angle": 2.0 * math.asin(k), "k": k, "lam": lam, "sin_theta": sin_theta_at(s),
            "kappa_at": kappa_at, "sin_theta_at": sin_theta_at}


def circle_reference(chord: float, length: float, n_points: int = 201) -> dict:
    """Circular arc of ``length`` [m] over ``chord`` [m]: 2 R sin(L / 2R) = chord.

    Returns s, x, y (chord frame), kappa = 1/R, height R (1 - cos(L/2R)), end_angle L/(2R), radius.
    """
    from scipy.optimize import brentq

    ratio = chord / length
    if not 0.0 < ratio < 1.0:
        raise DesignError(f"a circular arc needs a length longer than the chord (c/L = {ratio:.6g})", key="theory")
    phi = brentq(lambda p: math.sin(p) / p - ratio, 1e-9, math.pi)
    R = length / (2.0 * phi)
    s = np.linspace(0.0, length, n_points)
    a = s / R - phi
    x = chord / 2.0 + R * np.sin(a)
    y = R * (np.cos(a) - math.cos(phi))
    return {"s": s, "x": x, "y": y, "kappa": np.full_like(s, 1.0 / R), "height": R * (1.0 - math.cos(phi)),
            "end_angle": phi, "radius": R, "kappa_at": lambda ss: np.full(np.shape(ss), 1.0 / R)}


# ==============================================================================================
# running
# ==============================================================================================
@dataclass
class StageOutcome:
    name: str
    success: bool
    status: int
    message: str
    iterations: int
    wall_s: float


@dataclass
class FormfindResult:
    """Outcome of :func:`run_formfind` (scipy-style ``success/status/message``).

    x (3, n) [m], frames (3, 3, n): final state; reactions (6, n);
    nodes: column arrays per node; elements: column arrays per element (Gauss point);
    history: column arrays per solver step/iteration, all stages; snapshots: (global step, x (3, n));
    summary: name -> (value, unit); theory: closed-form reference or None.
    """

    success: bool
    status: int
    message: str
    x: np.ndarray
    frames: np.ndarray
    reactions: np.ndarray
    layouts: list
    stages: list
    nodes: dict
    elements: dict
    history: dict
    snapshots: list
    summary: dict
    theory: Optional[dict]
    model: Any = None
    rest_length: Optional[np.ndarray] = None


def _default_snapshot_steps(max_steps: int) -> tuple:
    steps = {0}
    v = 1
    while v <= max_steps:
        for m in (1, 2, 5):
            if m * v <= max_steps:
                steps.add(m * v)
        v *= 10
    return tuple(sorted(steps))


def _curve_length(x, layouts) -> float:
    return float(sum(np.sum(np.linalg.norm(np.diff(x[:, L.nodes], axis=1), axis=0)) for L in layouts))


#: solve_newton's settings (the spec's ``solver.newton`` block) and their defaults (its ``extrapolate``
#: is not among them: the engine's Newton always starts a step from the secant predictor)
_NEWTON_DEFAULTS = {"load_steps": (1.0,), "tol": 1e-8, "max_iterations": 50, "line_search": True, "adaptive": True,
                    "max_cuts": 12, "max_rotation": np.inf, "record_energy": True, "stability": "auto",
                    "critical_rtol": 1e-3}


def _load_factors(load_steps) -> tuple[int, np.ndarray | None]:
    """(N, None) for N equal load steps, (1, factors) for an increasing sequence of load factors
    ending at 1 that is not equally spaced (each factor one engine stage)."""
    if isinstance(load_steps, (int, np.integer)):
        if load_steps < 1:
            raise DesignError(f"load_steps must be >= 1, got {load_steps}", key="solver.newton.load_steps")
        return int(load_steps), None
    lam = np.asarray(load_steps, float).ravel()
    if lam.size == 0 or np.any(np.diff(lam) <= 0) or lam[0] <= 0 or lam[-1] != 1.0:
        raise DesignError("load_steps must be increasing load factors in (0, 1] ending at 1",
                          key="solver.newton.load_steps")
    n = lam.size
    if np.allclose(lam, np.arange(1, n + 1) / n, rtol=0.0, atol=1e-12):
        return n, None
    return 1, lam


def _newton_options(settings: dict, load_steps) -> tuple[dict, np.ndarray | None]:
    """solve_path options of a formfind stage solved by Newton (solve_newton's settings mapped:
    N load steps -> fixed steps of 1/N; ``adaptive`` halving up to ``max_cuts`` times -> ``min_step``;
    no translation cap, as solve_newton) and the stage's load-factor sequence (or None)."""
    bad = sorted(set(settings) - set(_NEWTON_DEFAULTS))
    if bad:
        raise DesignError(f"unknown newton setting {bad[0]!r}; allowed: {', '.join(sorted(_NEWTON_DEFAULTS))}",
                          key=f"solver.newton.{bad[0]}")
    s = {**_NEWTON_DEFAULTS, **settings}
    n, factors = _load_factors(s["load_steps"] if load_steps is None else load_steps)
    step = 1.0 / n
    # max_translation: solve_newton caps no nodal translation (only the spin, by max_rotation); the
    # engine's default cap (5 mean element lengths per iteration) cut the Newton corrections of a
    # flexible structure under a large load step (the Bathe-Bolourchi tip moves ~50 in = 5 elements in
    # its first step), so every iteration of that step moved a fraction of the way: 114 iterations
    # instead of 29, the same state (issue 14)
    opts = {"tol": float(s["tol"]), "max_iterations": int(s["max_iterations"]), "line_search": bool(s["line_search"]),
            "max_rotation": float(s["max_rotation"]), "max_translation": np.inf, "record_energy": bool(s["record_energy"]),
            "stability": s["stability"], "critical_rtol": float(s["critical_rtol"]),
            "initial_step": step, "max_step": step,
            "min_step": step / 2.0 ** int(s["max_cuts"]) if s["adaptive"] else step}
    return opts, factors


@dataclass
class _EngineStage:
    """Bookkeeping of one engine stage: the formfind stage it belongs to and the load-factor interval
    [lam0, lam1] of that stage it covers."""

    stage: int
    lam0: float = 0.0
    lam1: float = 1.0


def formfind_stages(problem: FormfindProblem, structure, layouts, targets: dict, gidx, progress=None):
    """The engine stages of ``problem`` on ``structure`` (from :func:`build_structure`):

    one :class:`~bendact_cli.mechanics.stages.Stage` per formfind stage (held nodes moved / turned to
    the stage's targets by ``Support(position, frame)``, the loads replaced by the stage's, self-weight
    included), solved by the problem's solver: ``"dr"`` (solve_dr with the problem's settings, the
    default snapshot steps, the ``progress`` callback) or ``"newton"`` (the engine's Newton with the
    settings mapped by :func:`_newton_options`). A Newton stage with unequal load factors is split into
    one engine stage per factor (targets and loads at the factor).
    Returns (stages, info) with info[k] the :class:`_EngineStage` of engine stage k. ``targets`` is
    updated in place to the last stage's targets.
    """
    by_name = {r.name: r for r in problem.rods}
    n_nodes = structure.n_nodes
    weight = _self_weight(problem, layouts, n_nodes)
    method = problem.solver.method
    if method not in ("dr", "newton"):
        raise DesignError(f"unknown solver {method!r}; allowed: dr, newton", key="solver.method")
    dr_options = None
    if method == "dr":
        dr_options = dict(problem.solver.settings)
        if not dr_options.get("snapshot_steps"):
            from bendact_cli.mechanics.solvers.dynamic_relaxation import DEFAULT_MAX_STEPS

            max_steps = dr_options.get("max_steps") or DEFAULT_MAX_STEPS[dr_options.get("mass", "stiffness")]
            dr_options["snapshot_steps"] = _default_snapshot_steps(int(max_steps))
    frame_base = structure.frames
    start = {g: [structure.positions[:, g].copy(), structure.frames[:, :, g].copy() if f is not None else None]
             for g, (p, f) in targets.items()}
    loads = tuple(problem.loads)
    P_start = np.zeros((6, n_nodes))
    stages, info = [], []
    for si, stage in enumerate(problem.stages or (StageInput("main"),)):
        for k, mo in enumerate(stage.motions):
            where = mo.label or f"stages[{si}].motions[{k}]"
            g = gidx(mo.rod, mo.node, where)
            if g not in targets:
                raise DesignError("only held nodes can be moved", key=where)
            pos, frame = targets[g]
            if mo.frame is not None:
                if frame is None:
                    raise DesignError("a rotation is prescribed at a node whose rotations are not all held",
                                      key=where)
                base = frame if mo.frame_base == "current" else frame_base[:, :, g]
                frame = mo.frame.resolve(base, by_name[mo.rod].a2_direction, where)
            if mo.move is not None:
                pos = pos + np.asarray(mo.move, float)
            if mo.position is not None:
                pos = np.asarray(mo.position, float)
            targets[g] = [pos, frame]
        if stage.loads is not None:
            loads = tuple(stage.loads)
        P = _nodal_loads(loads, n_nodes, gidx) + weight
        if method == "dr":
            opts = dict(dr_options)
            if progress is not None:
                opts["progress"] = (lambda step, residual, energy, _name=stage.name:
                                    progress(_name, step, residual, energy))
            factors, solver = (1.0,), "dr"
        else:
            opts, lam = _newton_options(problem.solver.settings, stage.load_steps)
            factors, solver = ((1.0,) if lam is None else tuple(lam)), "newton"
            if lam is not None:    # one engine stage per load factor, each in one step (halved if need be)
                opts = {**opts, "initial_step": 1.0, "max_step": 1.0,
                        "min_step": opts["min_step"] / opts["initial_step"]}
        lam0 = 0.0
        for lam1 in factors:
            sups = []
            for g, (pos, frame) in targets.items():
                rows = tuple(DOF_NAMES[r] for r in np.flatnonzero(structure.fixed[:, g]))
                p0, f0 = start[g]
                p_t = pos if lam1 == 1.0 else p0 + lam1 * (pos - p0)
                f_t = frame
                if frame is not None and lam1 != 1.0:   # along the geodesic from the stage start
                    f_t = rot.expm_so3(lam1 * rot.logm_so3(frame @ f0.T)) @ f0
                sups.append(Support(g, rows, position=p_t if np.any(structure.fixed[:3, g]) else None,
                                    frame=f_t))
            P_t = P if lam1 == 1.0 else P_start + lam1 * (P - P_start)
            name = stage.name if lam1 == 1.0 else f"{stage.name}@{lam1:g}"
            stages.append(Stage(name, supports=tuple(sups), loads=P_t, solver=solver, options=opts))
            info.append(_EngineStage(si, lam0, lam1))
            lam0 = lam1
        start = {g: [np.asarray(p, float).copy(), None if f is None else np.asarray(f, float).copy()]
                 for g, (p, f) in targets.items()}
        P_start = P
    return stages, info


def run_formfind(problem: FormfindProblem,
                 progress: Callable[[str, int, float, float], None] | None = None) -> FormfindResult:
    """Build the structure, run every stage on the staged engine, collect outputs.

    ``progress(stage, step, residual, kinetic_energy)`` (optional, DR only) is called after every
    DR step with the stage name, the stage's step, the relative residual and the total kinetic
    energy [J]; it must not raise.

    Raises DesignError for an impossible input; on non-convergence raises ConvergenceError whose
    ``result`` is the FormfindResult so far (history up to the failing step).
    """
    structure, layouts, targets, gidx = build_structure(problem)
    stages, info = formfind_stages(problem, structure, layouts, targets, gidx, progress)
    try:
        run = run_stages(structure, stages)
    except DesignError as exc:
        raise _formfind_error(exc) from None
    done = list(run.states)
    attempted = done + ([run.failed] if run.failed is not None else [])
    form_stages = problem.stages or (StageInput("main"),)
    hist_parts: list[dict] = []
    snapshots: list = [(0, structure.positions.copy())]
    outcomes: list[StageOutcome] = []
    step_offset = 0
    stage_offset = 0
    unit = "steps" if problem.solver.method == "dr" else "iterations"
    for k, st in enumerate(attempted):
        failed = k == len(done)
        es = info[k]
        # (no targets in formfind: the engine's target_error column is left out)
        h = {key: np.asarray(v) for key, v in (st.history or {}).items() if key != "target_error"}
        iterations = int(st.iterations)
        nh = len(next(iter(h.values()))) if h else 0
        local = np.asarray(h.get("step", np.arange(nh)), float)
        if "load_factor" in h and (es.lam0, es.lam1) != (0.0, 1.0):
            t = np.asarray(h["load_factor"], float)
            h["load_factor"] = np.where(t == 1.0, es.lam1, es.lam0 + t * (es.lam1 - es.lam0))
        counts = _converged_counts(st, h, nh)
        first_of_stage = k == 0 or info[k - 1].stage != es.stage
        if first_of_stage:
            stage_offset = 0
        h["stage"] = np.full(nh, es.stage)
        h["stage_step"] = local + stage_offset
        h["step"] = local + step_offset
        hist_parts.append(h)
        for s_, xs in _kept_snapshots(st, stages[k]):
            if s_ > 0 or k > 0:
                snapshots.append((int(s_) + step_offset, np.asarray(xs).copy()))
        advance = int(local[-1]) + 1 if nh else iterations
        step_offset += advance
        stage_offset += advance
        wall = float(st.wall_time)
        name = form_stages[es.stage].name
        if first_of_stage:
            outcomes.append(StageOutcome(name, True, 0, "", 0, 0.0))
        o = outcomes[-1]   # (a further load factor of the same stage adds to it)
        o.iterations += iterations
        o.wall_s += wall
        o.success, o.status = not failed, int(st.status) if failed else 0
        if failed or (first_of_stage and (es.lam0, es.lam1) == (0.0, 1.0)):
            o.message = str(st.message)     # the solver's own report
        else:                               # several load factors: the stage's totals
            o.message = f"converged: relative residual {float(st.residual):.2e} in {o.iterations} {unit}"
        if not failed and counts is not None and counts[-1] > 0:
            moved = bool(form_stages[es.stage].motions) or (es.stage == 0 and any(
                sp.position is not None or sp.frame is not None for sp in problem.supports))
            o.message += (f"; the tangent at the final state has {int(counts[-1])} negative eigenvalue(s): an "
                          "unstable equilibrium" + (" held by the prescribed motion" if moved else ""))
    last = attempted[-1]
    x, F = np.asarray(last.x), np.asarray(last.frames)
    # the model of the last stage attempted: its held values and loads at the end of the stage
    stg = stages[len(attempted) - 1]
    if run.failed is None:
        model = run.final.structure.model()
    else:
        model = _stage_structure(structure, stg).with_loads(stg.loads).model()
    history = _merge_history(hist_parts)
    result = _collect(problem, model, layouts, x, F, outcomes, history, snapshots)
    if run.failed is not None:
        res = run.failed
        last_r = _last_residual(history)
        result.success = False
        result.status = int(res.status) or 1
        o = outcomes[-1]
        result.message = (f"stage '{o.name}' did not converge after {o.iterations} {unit}"
                          + (f", last residual {last_r:.3e}" if last_r is not None else "")
                          + f" ({res.message})")
        raise ConvergenceError(result.message, result=result, residual=last_r)
    return result


def _converged_counts(state, h: dict, nh: int):
    """The engine's n₋ + n₀ of the tangent per converged Newton step (``negative_eigenvalues``) as the
    history column solve_newton wrote (the count at each converged iteration, NaN elsewhere); returns
    the counts (or None: DR, or not recorded)."""
    counts = getattr(state, "negative_eigenvalues", None)
    snaps = state.snapshots or []
    if counts is None or len(counts) == 0 or len(counts) != len(snaps) or "step" not in h:
        return None
    col = np.full(nh, np.nan)
    for (s_, _), c in zip(snaps, counts):
        rows = np.flatnonzero(h["step"] == s_)
        if rows.size:
            col[rows[0]] = c
    h["negative_eigenvalues"] = col
    return np.asarray(counts)


def _kept_snapshots(state, stage) -> list:
    """The snapshots of an engine stage formfind keeps: DR's (at the requested steps); Newton's at the
    converged states of its load steps t = k/N, not at the sub-steps of a halved step (solve_newton's
    rule)."""
    snaps = list(state.snapshots or [])
    if stage.solver != "newton" or not snaps:
        return snaps
    h = state.history or {}
    step, lam = np.asarray(h.get("step", ())), np.asarray(h.get("load_factor", ()), float)
    n = 1.0 / float(stage.options["initial_step"])
    kept = []
    for s_, xs in snaps:
        rows = np.flatnonzero(step == s_)
        t = lam[rows[0]] if rows.size else 1.0   # the converged row (the next step starts at the same count)
        if abs(t * n - round(t * n)) < 1e-9:
            kept.append((s_, xs))
    return kept


def _stage_structure(structure, stage):
    """The structure with the held values of ``stage`` (its supports' positions and frames)."""
    pp = structure.support_positions.copy()
    pf = structure.support_frames.copy()
    for sup in stage.supports:
        if sup.position is not None:
            held = structure.fixed[:3, sup.nodes]
            pp[held, sup.nodes] = np.asarray(sup.position, float)[held]
        if sup.frame is not None:
            pf[:, :, sup.nodes] = sup.frame
    return replace(structure, support_positions=pp, support_frames=pf)


def _formfind_error(exc: DesignError) -> DesignError:
    """The engine's bad-input errors in formfind's terms: a stage that leaves a mechanism is a support
    problem (key ``supports``); a stage key ``stages[i]...`` of an engine stage is formfind's stage."""
    import re

    if "mechanism" in exc.message:
        m = re.search(r"largest at node (\S+) (\w+)", exc.message)
        where = f", largest at node {m.group(1)} {m.group(2)}" if m else ""
        return DesignError(f"the supports and joints leave a mechanism (zero-stiffness mode{where}); "
                           "hold more DoFs or make a joint rigid", key="supports")
    return exc


def _last_residual(history: dict) -> float | None:
    r = history.get("residual_norm")
    if r is None or len(r) == 0:
        return None
    return float(np.asarray(r)[-1])


def _merge_history(parts: list[dict]) -> dict:
    if not parts:
        return {}
    keys: list[str] = []
    for p in parts:
        for k in p:
            if k not in keys:
                keys.append(k)
    out = {}
    for k in keys:
        cols = []
        for p in parts:
            n = len(p["stage"])
            v = p.get(k)
            cols.append(np.asarray(v, float) if v is not None and np.ndim(v) == 1 and len(v) == n
                        else np.full(n, np.nan))
        out[k] = np.concatenate(cols)
    return out


#: offsets from the chord below this fraction of the rod length count as on the chord
BRANCH_TOL = 1e-6


def _up_direction(problem, rod, e) -> Optional[np.ndarray]:
    """Unit vector (3,) normal to the chord direction ``e`` that heights are measured along.

    ``problem.up`` if given, else opposite to ``problem.gravity``, else the rod's a2 direction
    (its bending axis, the plane normal of a planar rod) x the chord: +y for a rod bent in the
    x-y plane about z with the chord along +x. None when that direction is along the chord."""
    for cand in (problem.up, None if problem.gravity is None else -np.asarray(problem.gravity, float),
                 np.cross(np.asarray(rod.a2_direction, float), e)):
        if cand is None:
            continue
        u = np.asarray(cand, float)
        nu = float(np.linalg.norm(u))
        if not nu > 0:
            continue
        u_perp = u - u.dot(e) * e
        if np.linalg.norm(u_perp) > 1e-6 * nu:
            return u_perp / np.linalg.norm(u_perp) + 0.0     # + 0.0: no negative zeros in outputs
    return None


def _branch(side: np.ndarray, length: float) -> str:
    """Name of the equilibrium branch from the signed offsets (n_inner,) [m] of the inner nodes
    along the up direction: "arch" (all above the chord), "hanging" (all below), "straight"
    (all on it), "mixed" (both sides: S- or W-shaped)."""
    tol = BRANCH_TOL * length
    above, below = bool(np.any(side > tol)), bool(np.any(side < -tol))
    if above and below:
        return "mixed"
    return "arch" if above else "hanging" if below else "straight"


def _angle_between(a, b) -> float:
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    return float(math.atan2(np.linalg.norm(np.cross(a, b)), float(np.dot(a, b))))


def _collect(problem, model, layouts, x, F, outcomes, history, snapshots) -> FormfindResult:
    by_name = {r.name: r for r in problem.rods}
    reactions = model.reactions(x, F)
    # ---------------- nodes
    rod_col, node_col, s_col = [], [], []
    for L in layouts:
        rod_col += [L.name] * len(L.nodes)
        node_col.append(np.arange(len(L.nodes)))
        s_col.append(np.concatenate([[0.0], np.cumsum(L.rest_length)]))
    nodes = {"rod": np.array(rod_col, dtype=object), "node": np.concatenate(node_col),
             "s": np.concatenate(s_col), "x": x[0], "y": x[1], "z": x[2]}
    for j, dname in enumerate(("a1", "a2", "a3")):
        for i, c in enumerate("xyz"):
            nodes[f"{dname}{c}"] = F[i, j]
    rv = rot.logm_so3(F)
    for i, c in enumerate("xyz"):
        nodes[f"rotvec_{c}"] = rv[i]
    for i, c in enumerate(("Rx", "Ry", "Rz", "RMx", "RMy", "RMz")):
        nodes[c] = reactions[i]
    # ---------------- elements
    elements = _element_table(model, layouts, x, F)
    # ---------------- summary
    summary: dict[str, tuple] = {}
    total_iters = int(sum(o.iterations for o in outcomes))
    success = all(o.success for o in outcomes) and len(outcomes) == len(problem.stages or (None,))
    summary["converged"] = (bool(success), "")
    summary["solver"] = (problem.solver.method, "")
    summary["steps" if problem.solver.method == "dr" else "iterations"] = (total_iters, "")
    summary["wall_time_solver"] = (float(sum(o.wall_s for o in outcomes)), "s")
    summary["curve_length"] = (_curve_length(x, layouts), "m")
    summary["target_length"] = (float(sum(np.sum(L.rest_length) for L in layouts)), "m")
    last_res = _last_residual(history)
    if last_res is not None:
        summary["residual_norm"] = (last_res, "")
    res = model.residual(x, F)
    summary["max_residual_force"] = (float(np.max(np.abs(res[:3]))), "N")
    summary["max_residual_moment"] = (float(np.max(np.abs(res[3:]))), "N m")
    summary["max_frame_orthonormality_error"] = (
        float(np.max(np.abs(np.einsum("kin,kjn->ijn", F, F) - np.eye(3)[:, :, None]))), "")
    summary["strain_energy"] = (float(model.strain_energy(x, F)), "J")
    for L in layouts:
        p = "" if len(layouts) == 1 else f"{L.name}."
        xr = x[:, L.nodes]
        chord = xr[:, -1] - xr[:, 0]
        c = np.linalg.norm(chord)
        n = len(L.nodes) - 1
        if n % 2 == 0:
            xm = xr[:, n // 2]
        else:
            xm = 0.5 * (xr[:, n // 2] + xr[:, n // 2 + 1])
        mid_chord = 0.5 * (xr[:, 0] + xr[:, -1])
        off = xm - mid_chord
        Lr = float(np.sum(L.rest_length))
        summary[f"{p}start_node_position"] = (xr[:, 0], "m")
        summary[f"{p}end_node_position"] = (xr[:, -1], "m")
        summary[f"{p}mid_node_position"] = (xm, "m")
        summary[f"{p}mid_offset_from_chord_midpoint"] = (off, "m")
        summary[f"{p}mid_offset_over_length"] = (off / Lr, "")
        if c > 0:
            e = chord / c
            perp = off - off.dot(e) * e
            up = _up_direction(problem, by_name[L.name], e)
            if up is not None:
                # signed: positive on the up side of the chord; the branch from all inner nodes
                inner = xr[:, 1:-1] - xr[:, :1]
                side = inner.T @ up
                summary[f"{p}midspan_height"] = (float(perp @ up), "m")
                summary[f"{p}up_direction"] = (up, "")
                summary[f"{p}branch"] = (_branch(side, Lr), "")
            summary[f"{p}midspan_distance_from_chord"] = (float(np.linalg.norm(perp)), "m")
            Fr = F[:, :, L.nodes]
            summary[f"{p}start_angle_to_chord"] = (math.degrees(_angle_between(Fr[:, 0, 0], chord)), "deg")
            summary[f"{p}end_angle_to_chord"] = (math.degrees(_angle_between(Fr[:, 0, -1], chord)), "deg")
        summary[f"{p}chord"] = (float(c), "m")
        el = elements
        sel = el["rod"] == L.name
        summary[f"{p}max_abs_curvature"] = (float(np.max(np.abs(np.vstack(
            [el["K2"][sel], el["K3"][sel]])))), "1/m")
        summary[f"{p}max_abs_shear_strain"] = (float(np.max(np.abs(np.vstack(
            [el["Gamma2"][sel], el["Gamma3"][sel]])))), "")
        sec = by_name[L.name].section
        summary[f"{p}shear_factor_alpha"] = (sec.shear_factor(Lr), "")
    for o in outcomes:
        summary[f"stage.{o.name}.{'steps' if problem.solver.method == 'dr' else 'iterations'}"] = (o.iterations, "")
    theory = _theory(problem, layouts, x, elements, summary)
    return FormfindResult(success=bool(success), status=0 if success else 1,
                          message="converged" if success else "not converged",
                          x=x, frames=F, reactions=reactions, layouts=layouts, stages=outcomes,
                          nodes=nodes, elements=elements, history=history, snapshots=snapshots,
                          summary=summary, theory=theory, model=model)


_RESULTANT_ALIASES = {
    "Gamma": ("Gamma", "strain", "strains", "Gamma_d", "gamma"),
    "K": ("K", "curvature", "curvatures", "K_d", "kappa"),
    "N": ("N", "force", "forces"),
    "M": ("M", "moment", "moments"),
}


def _element_table(model, layouts, x, F) -> dict:
    cols: dict[str, list] = {k: [] for k in ("rod", "element", "s", "Gamma1", "Gamma2", "Gamma3", "K1", "K2", "K3",
                                            "N", "V2", "V3", "T", "M2", "M3")}
    for g, L in zip(model.groups, layouts):
        xa, xb, Ra, Rb = model.element_states(x, F, g)
        res = g.section_resultants(xa, xb, Ra, Rb)
        arr = {}
        for key, aliases in _RESULTANT_ALIASES.items():
            for a in aliases:
                if a in res:
                    arr[key] = np.asarray(res[a])
                    break
            else:
                raise DesignError(f"element resultants lack {key!r} (have {sorted(res)})", key="mechanics")
        n = len(L.nodes) - 1
        cols["rod"].append(np.array([L.name] * n, dtype=object))
        cols["element"].append(np.arange(n))
        cols["s"].append(np.cumsum(L.rest_length) - 0.5 * L.rest_length)
        for i in range(3):
            cols[f"Gamma{i + 1}"].append(arr["Gamma"][i])
            cols[f"K{i + 1}"].append(arr["K"][i])
        for i, nm in enumerate(("N", "V2", "V3")):
            cols[nm].append(arr["N"][i])
        for i, nm in enumerate(("T", "M2", "M3")):
            cols[nm].append(arr["M"][i])
    return {k: np.concatenate(v) for k, v in cols.items()}


def _theory(problem, layouts, x, elements, summary) -> Optional[dict]:
    if problem.theory is None:
        return None
    name = problem.theory_rod or layouts[0].name
    L = next(l for l in layouts if l.name == name)
    xr = x[:, L.nodes]
    chord_v = xr[:, -1] - xr[:, 0]
    c = float(np.linalg.norm(chord_v))
    length = float(np.sum(L.rest_length))
    ref = (elastica_reference if problem.theory == "elastica" else circle_reference)(c, length)
    sel = elements["rod"] == name
    s = elements["s"][sel]
    K2, K3 = elements["K2"][sel], elements["K3"][sel]
    comp = "K2" if np.max(np.abs(K2)) >= np.max(np.abs(K3)) else "K3"
    kap = elements[comp][sel]
    sign = 1.0 if np.sum(kap) >= 0 else -1.0
    kt = sign * np.asarray(ref["kappa_at"](s), float)
    p = "" if len(layouts) == 1 else f"{name}."
    h_num = summary.get(f"{p}midspan_height", summary[f"{p}midspan_distance_from_chord"])[0]
    summary["theory"] = (problem.theory, "")
    summary["theory_midspan_height"] = (ref["height"], "m")
    summary["midspan_height_error_pct"] = (100.0 * (h_num - ref["height"]) / ref["height"], "%")
    summary["theory_end_angle"] = (math.degrees(ref["end_angle"]), "deg")
    kmax = float(np.max(np.abs(ref["kappa"])))
    summary["curvature_max_abs_error"] = (float(np.max(np.abs(kap - kt))), "1/m")
    summary["curvature_max_error_pct_of_peak"] = (100.0 * float(np.max(np.abs(kap - kt))) / kmax, "%")
    # theory curve placed in the plane of the chord and the mid offset
    e1 = chord_v / c
    off = np.asarray(summary[f"{p}mid_offset_from_chord_midpoint"][0])
    perp = off - off.dot(e1) * e1
    e2 = perp / np.linalg.norm(perp) if np.linalg.norm(perp) > 0 else np.array([0.0, 1.0, 0.0])
    curve = xr[:, :1] + e1[:, None] * ref["x"][None, :] + e2[:, None] * ref["y"][None, :]
    out = {"kind": problem.theory, "rod": name, "s": ref["s"], "kappa": sign * ref["kappa"], "curve": curve,
           "component": comp, "kappa_gauss": kt, "height": ref["height"], "end_angle": ref["end_angle"]}
    if problem.theory == "elastica":
        # transverse shear of the inextensible elastica: V = P sin(theta), thrust P = EI / lambda^2,
        # strain V / (G AQ) with the shear area paired with the bending stiffness (AQ3 for EI2)
        sec = next(r for r in problem.rods if r.name == name).section
        EI, GAQ, gcomp = ((sec.E * sec.I2, sec.G * sec.AQ3, "Gamma3") if comp == "K2"
                          else (sec.E * sec.I3, sec.G * sec.AQ2, "Gamma2"))
        P = EI / ref["lam"] ** 2
        g_num = elements[gcomp][sel]
        g_th = P * np.asarray(ref["sin_theta_at"](s)) / GAQ
        gsign = 1.0 if np.dot(g_num, g_th) >= 0 else -1.0
        out.update(shear_component=gcomp, shear_strain=gsign * P * ref["sin_theta"] / GAQ, thrust=P)
        summary["theory_thrust"] = (P, "N")
        summary["theory_max_shear_strain"] = (float(np.max(np.abs(P * ref["sin_theta"] / GAQ))), "")
        summary["shear_strain_max_abs_error"] = (float(np.max(np.abs(g_num - gsign * g_th))), "")
    return out
