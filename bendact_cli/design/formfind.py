"""Form-finding of geometrically exact rods (thesis ch. 3): the procedure behind ``bendact formfind``.

Pure: builds a :class:`~bendact_cli.mechanics.model.Model` from plain parameters, runs the
stages with dynamic relaxation or Newton, and collects nodal, element and history arrays and
summary scalars.  No files, no printing, no spec objects (the command layer converts the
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
  the targets left by the previous stage.  DR imposes the targets at once (thesis §3.5.2);
  Newton steps them (and the stage's loads) through ``load_steps``.
* Loads of a stage replace those of the previous stage; Newton ramps only the change (the
  previous stage's loads are carried at full value by a constant-load group).
* ``initial_frames = "interpolate"``: the inner node frames of a rod are spherically interpolated
  between the target frames of its first and last node before the first stage (thesis §3.6.1).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence

import numpy as np

from bendact_cli.errors import ConvergenceError, DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.model import BeamSection, Model, ModelBuilder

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


@dataclass(frozen=True, eq=False)
class JointGroup:
    """Penalty joints between node pairs (ElementGroup protocol).

    Internal forces: n = k_t (x_b - x_a), f_a = -n, f_b = +n [N]; rotation error of the spatial
    relative rotation E = Lambda_b Q^T Lambda_a^T (Q = Lambda_a^T Lambda_b of the initial state):
    theta = log(E), m = k_r theta, m_a = -m, m_b = +m [N m] (moment balance holds since n is
    parallel to x_b - x_a). nodes (2, k); k_t (k,) [N/m]; k_r (k,) [N m/rad] (0: pinned); Q (3, 3, k).
    """

    nodes: np.ndarray
    k_t: np.ndarray
    k_r: np.ndarray
    Q: np.ndarray
    name: str = "joints"
    uses_rotations: bool = True
    batch_tiling = True

    def _tiled(self, m: int):
        reps = m // self.k_t.size if self.k_t.size else 1
        if reps == 1:
            return self.k_t, self.k_r, self.Q
        return np.tile(self.k_t, reps), np.tile(self.k_r, reps), np.tile(self.Q, (1, 1, reps))

    def _errors(self, xa, xb, Ra, Rb):
        kt, kr, Q = self._tiled(xa.shape[1])
        d = xb - xa
        E = np.einsum("ikn,jkn->ijn", Rb, Q)                      # Lambda_b Q^T
        E = np.einsum("ikn,jkn->ijn", E, Ra)                      # ... Lambda_a^T
        return d, rot.logm_so3(E), kt, kr

    def end_forces(self, xa, xb, Ra, Rb) -> np.ndarray:
        d, theta, kt, kr = self._errors(xa, xb, Ra, Rb)
        n = kt * d
        m = kr * theta
        out = np.empty((12, xa.shape[1]))
        out[0:3], out[3:6], out[6:9], out[9:12] = -n, -m, n, m
        return out

    def nodal_stiffness(self) -> np.ndarray:
        t = np.repeat(self.k_t[None, :], 3, axis=0)
        r = np.repeat(self.k_r[None, :], 3, axis=0)
        return np.concatenate([t, r, t, r], axis=0)

    def energy(self, xa, xb, Ra, Rb) -> np.ndarray:
        d, theta, kt, kr = self._errors(xa, xb, Ra, Rb)
        return 0.5 * (kt * np.einsum("in,in->n", d, d) + kr * np.einsum("in,in->n", theta, theta))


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


def _beam_group(nodes, section: BeamSection, rest_length, rest_curvature, rest_strain, name):
    from bendact_cli.mechanics.elements.beam_gem import BeamGEM

    return BeamGEM(nodes=nodes, section=section, rest_length=rest_length, rest_curvature=rest_curvature,
                   rest_strain=rest_strain, name=name)


def build_model(problem: FormfindProblem):
    """Model of the rods with the supports' holds and initial targets, plus the rod layout.

    Returns ``(model, layouts, targets)`` where targets = {(rod, node): [position (3,), frame (3,3) or None]}.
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

    groups = []
    for rod, L in zip(problem.rods, layouts):
        nodes = np.vstack([L.nodes[:-1], L.nodes[1:]])
        groups.append(_beam_group(nodes, rod.section.beam_section(), rod.rest_length, rod.rest_curvature,
                                  rod.rest_strain, rod.name))
    if problem.joints:
        groups.append(_joint_group(problem, groups, gidx, x, F))
    pp = np.full((3, n_nodes), np.nan)
    pf = np.full((3, 3, n_nodes), np.nan)
    model = Model(positions=x, frames=F, groups=tuple(groups), fixed=fixed, prescribed_positions=pp,
                  prescribed_frames=pf, nodal_loads=np.zeros((6, n_nodes)))
    check_rigid_body_modes(model, names=_node_names(layouts))
    return model, layouts, targets, gidx


def _joint_group(problem, beams, gidx, x, F) -> JointGroup:
    """Penalty joints; stiffness = factor x the stiffest element end stiffness at either node."""
    n = x.shape[1]
    node_kt = np.zeros(n)
    node_kr = np.zeros(n)
    for g in beams:
        k = np.asarray(g.nodal_stiffness())
        for end, rows in ((0, slice(0, 6)), (1, slice(6, 12))):
            idx = np.asarray(g.nodes)[end]
            np.maximum.at(node_kt, idx, k[rows][:3].max(axis=0))
            np.maximum.at(node_kr, idx, k[rows][3:].max(axis=0))
    pairs, kt, kr = [], [], []
    size = max(float(np.max(np.ptp(x, axis=1))), 1e-12)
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
        pairs.append((a, b))
        kt.append(j.stiffness_factor * max(node_kt[a], node_kt[b]))
        kr.append(j.stiffness_factor * max(node_kr[a], node_kr[b]) if j.kind == "rigid" else 0.0)
    nodes = np.array(pairs, int).T
    Q = np.einsum("kin,kjn->ijn", F[:, :, nodes[0]], F[:, :, nodes[1]])
    return JointGroup(nodes, np.array(kt), np.array(kr), Q)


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


@dataclass(frozen=True, eq=False)
class CarriedLoads:
    """Loads kept at full value from an earlier stage, as an element group (ElementGroup protocol).

    Its "internal" end forces are -P at the loaded nodes, so ``residual = lambda p_new - f_int``
    becomes ``P + lambda p_new - f_beams``: Newton then ramps only the stage's load change.
    nodes (2, k): each loaded node twice; loads (6, k) [N, N m] global.
    """

    nodes: np.ndarray
    loads: np.ndarray
    name: str = "carried_loads"
    uses_rotations: bool = False
    batch_tiling = True

    def end_forces(self, xa, xb, Ra, Rb) -> np.ndarray:
        k = self.loads.shape[1]
        reps = xa.shape[1] // k if k else 1
        out = np.zeros((12, xa.shape[1]))
        out[0:6] = -np.tile(self.loads, reps)
        return out

    def nodal_stiffness(self) -> np.ndarray:
        return np.zeros((12, self.loads.shape[1]))

    def energy(self, xa, xb, Ra, Rb) -> np.ndarray:
        return np.zeros(xa.shape[1])


def _carried(P: np.ndarray) -> CarriedLoads | None:
    nodes = np.flatnonzero(np.any(P != 0.0, axis=0))
    if nodes.size == 0:
        return None
    return CarriedLoads(np.vstack([nodes, nodes]), P[:, nodes].copy())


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


def _solve(model, x0, F0, solver: SolverInput, load_steps, snapshot_every, progress=None):
    if solver.method == "dr":
        from bendact_cli.mechanics.solvers.dynamic_relaxation import solve_dr

        settings = dict(solver.settings)
        if "snapshot_steps" not in settings or not settings["snapshot_steps"]:
            settings["snapshot_steps"] = snapshot_every
        if progress is not None:
            settings["progress"] = progress
        return solve_dr(model, x0, F0, **settings)
    if solver.method == "newton":
        from bendact_cli.mechanics.solvers.newton import solve_newton

        settings = dict(solver.settings)
        if load_steps is not None:
            settings["load_steps"] = load_steps
        return solve_newton(model, x0, F0, **settings)
    raise DesignError(f"unknown solver {solver.method!r}; allowed: dr, newton", key="solver.method")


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


def run_formfind(problem: FormfindProblem,
                 progress: Callable[[str, int, float, float], None] | None = None) -> FormfindResult:
    """Build the model, run every stage, collect outputs.

    ``progress(stage, step, residual, kinetic_energy)`` (optional, DR only) is called after every
    DR step with the stage name, the stage's step, the relative residual and the total kinetic
    energy [J]; it must not raise.

    Raises DesignError for an impossible input; on non-convergence raises ConvergenceError whose
    ``result`` is the FormfindResult so far (history up to the failing step).
    """
    model, layouts, targets, gidx = build_model(problem)
    x, F = model.positions.copy(), model.frames.copy()
    n_nodes = model.n_nodes
    stages = problem.stages or (StageInput("main"),)
    loads = tuple(problem.loads)
    max_steps = problem.solver.settings.get("max_steps")
    if max_steps is None and problem.solver.method == "dr":
        from bendact_cli.mechanics.solvers.dynamic_relaxation import DEFAULT_MAX_STEPS

        max_steps = DEFAULT_MAX_STEPS[problem.solver.settings.get("mass", "stiffness")]
    max_steps = int(max_steps or 200_000)
    snap_steps = _default_snapshot_steps(max_steps)
    hist_parts: list[dict] = []
    snapshots: list = [(0, x.copy())]
    outcomes: list[StageOutcome] = []
    step_offset = 0
    by_name = {r.name: r for r in problem.rods}
    current_model = model
    failure = None
    P_prev = np.zeros((6, n_nodes))
    P_weight = _self_weight(problem, layouts, n_nodes)
    for si, stage in enumerate(stages):
        # targets for this stage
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
                if mo.frame_base == "current":
                    frame = mo.frame.resolve(frame, by_name[mo.rod].a2_direction, where)
                else:
                    frame = mo.frame.resolve(model.frames[:, :, g], by_name[mo.rod].a2_direction, where)
            if mo.move is not None:
                pos = pos + np.asarray(mo.move, float)
            if mo.position is not None:
                pos = np.asarray(mo.position, float)
            targets[g] = [pos, frame]
        if stage.loads is not None:
            loads = tuple(stage.loads)
        pp = np.full((3, n_nodes), np.nan)
        pf = np.full((3, 3, n_nodes), np.nan)
        for g, (pos, frame) in targets.items():
            pp[:, g] = pos
            if frame is not None:
                pf[:, :, g] = frame
        P = _nodal_loads(loads, n_nodes, gidx) + P_weight
        current_model = model.with_prescribed(positions=pp, frames=pf)
        carried = _carried(P_prev) if problem.solver.method == "newton" else None
        if carried is not None:
            # Newton ramps the load change only; the previous stage's loads stay at full value
            current_model = current_model.with_groups(tuple(model.groups) + (carried,)).with_loads(P - P_prev)
        else:
            current_model = current_model.with_loads(P)
        P_prev = P
        t0 = time.perf_counter()
        stage_progress = None
        if progress is not None:
            stage_progress = (lambda step, residual, energy, _name=stage.name:
                              progress(_name, step, residual, energy))
        res = _solve(current_model, x, F, problem.solver, stage.load_steps, snap_steps, stage_progress)
        wall = time.perf_counter() - t0
        outcomes.append(StageOutcome(stage.name, bool(res.success), int(res.status), str(res.message),
                                     int(res.iterations), wall))
        h = {k: np.asarray(v) for k, v in (res.history or {}).items()}
        nh = len(next(iter(h.values()))) if h else 0
        local = np.asarray(h.get("step", np.arange(nh)), float)
        h["stage"] = np.full(nh, si)
        h["stage_step"] = local
        h["step"] = local + step_offset
        hist_parts.append(h)
        for st, xs in (res.snapshots or []):
            if st > 0 or si > 0:
                snapshots.append((int(st) + step_offset, np.asarray(xs).copy()))
        step_offset += int(local[-1]) + 1 if nh else int(res.iterations)
        x, F = np.asarray(res.x), np.asarray(res.frames)
        if not res.success:
            if int(res.status) == 2 and int(res.iterations) == 0 and "mechanism" in str(res.message):
                raise DesignError(_mechanism_message(current_model, layouts, x, F), key="supports")
            failure = (si, stage, res)
            break
    history = _merge_history(hist_parts)
    result = _collect(problem, current_model, layouts, x, F, outcomes, history, snapshots)
    if failure is not None:
        si, stage, res = failure
        last = _last_residual(history)
        result.success = False
        result.status = int(res.status) or 1
        result.message = (f"stage '{stage.name}' did not converge after {res.iterations} "
                          f"{'steps' if problem.solver.method == 'dr' else 'iterations'}"
                          + (f", last residual {last:.3e}" if last is not None else "")
                          + f" ({res.message})")
        raise ConvergenceError(result.message, result=result, residual=last)
    return result


def _mechanism_message(model, layouts, x, F) -> str:
    """Name the node and DoF of the zero-stiffness mode (Newton found a singular start tangent)."""
    from bendact_cli.mechanics.solvers.newton import find_mechanism

    names = _node_names(layouts)
    try:
        find_mechanism(model, x, F)
    except DesignError as exc:
        import re

        m = re.search(r"node (\d+) (\w+)", exc.message)
        if m and int(m.group(1)) < len(names):
            return (f"the supports and joints leave a mechanism (zero-stiffness mode, largest at node "
                    f"{names[int(m.group(1))]} {m.group(2)}); hold more DoFs or make a joint rigid")
        return exc.message
    return "the tangent stiffness is singular at the start: the supports and joints leave a mechanism"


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
