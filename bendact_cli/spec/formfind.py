"""Spec of ``bendact formfind``: geometrically exact rods (thesis ch. 3) found by DR or Newton.

Every key, its unit and its default is documented on the fields below and in the
README section ``## bendact formfind``.  Quantities are SI numbers or strings with a
unit (``"10.725 m"``, ``"0.0208 cm^4"``, ``"30 deg"``); vectors are lists of three.

Node references (``at:``) are written ``"<rod>.<where>"`` with ``<where>`` one of
``start``, ``end``, ``mid`` (the middle node, needs an even number of elements) or a
node index ``0..n_elements``; with a single rod, ``"start"`` alone is accepted.

Axes (``axis:`` of a rotation) are a global direction ``x``/``y``/``z`` (or ``-x``...),
a list of three numbers, or a director of the node's current frame: ``tangent``
(= ``a1``), ``a2``, ``a3``.
"""

from __future__ import annotations

import math
import re
from typing import Annotated, Literal, Optional, Union

from pydantic import Field, field_validator, model_validator

from bendact_cli.spec.common import SpecModel
from bendact_cli.spec.units import (
    Acceleration,
    Angle,
    Density,
    Force,
    Length,
    Moment,
    PositiveArea,
    PositiveLength,
    PositiveSecondMoment,
    PositiveStress,
    PositiveTime,
)

Vec3 = tuple[float, float, float]
Point3 = tuple[Length, Length, Length]
Force3 = tuple[Force, Force, Force]
Moment3 = tuple[Moment, Moment, Moment]
Angle3 = tuple[Angle, Angle, Angle]

_DIRECTORS = ("tangent", "a1", "a2", "a3")
_GLOBAL_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
_AT_RE = re.compile(r"^(?:(?P<rod>[A-Za-z_][\w-]*)\.)?(?P<where>start|end|mid|\d+)$")
_DOF_NAMES = {"translation": ("ux", "uy", "uz"), "rotation": ("wx", "wy", "wz")}


def _nonzero(v: Vec3, what: str) -> Vec3:
    if math.sqrt(sum(c * c for c in v)) < 1e-12:
        raise ValueError(f"{what} must be a non-zero vector")
    return v


AxisSpec = Union[Literal["x", "y", "z", "-x", "-y", "-z", "tangent", "a1", "a2", "a3"], Vec3]


def axis_vector(axis: AxisSpec) -> tuple[str, Vec3 | None]:
    """``("global", (x, y, z))`` or ``("director", index 0..2)`` for an axis spec."""
    if isinstance(axis, str):
        if axis in _DIRECTORS:
            return "director", {"tangent": 0, "a1": 0, "a2": 1, "a3": 2}[axis]
        sign = -1.0 if axis.startswith("-") else 1.0
        return "global", tuple(sign * c for c in _GLOBAL_AXES[axis.lstrip("-")])
    return "global", tuple(axis)


# ----------------------------------------------------------------------------------------------
# geometry
# ----------------------------------------------------------------------------------------------
class StraightGeometry(SpecModel):
    """A straight centreline from ``start`` to ``end`` [m]."""

    start: Point3
    end: Point3

    @model_validator(mode="after")
    def _distinct(self):
        if math.dist(self.start, self.end) <= 0.0:
            raise ValueError("start and end must be different points")
        return self


class ArcGeometry(SpecModel):
    """A circular arc in the plane normal to ``normal``, in one of three forms:

    * ``end`` + ``sweep``: the arc joins ``start`` and ``end`` and its tangent turns by ``sweep``;
    * ``end`` + ``length`` + ``turn``: the arc of that length [m] joining ``start`` and ``end``,
      turning ``cw`` or ``ccw`` about ``normal``;
    * ``tangent`` + ``radius`` + ``sweep``: the arc leaves ``start`` along ``tangent``.

    ``sweep`` [rad or "45 deg"] is signed: positive turns the tangent counter-clockwise about
    ``normal``.
    """

    start: Point3
    sweep: Optional[Angle] = Field(default=None, description="signed angle the tangent turns [rad]")
    normal: Vec3 = (0.0, 0.0, 1.0)
    end: Optional[Point3] = None
    tangent: Optional[Vec3] = None
    radius: Optional[PositiveLength] = None
    length: Optional[PositiveLength] = None
    turn: Optional[Literal["cw", "ccw"]] = None

    @model_validator(mode="after")
    def _one_form(self):
        _nonzero(self.normal, "normal")
        if self.sweep is not None and not (0.0 < abs(self.sweep) < 2.0 * math.pi):
            raise ValueError("sweep must be non-zero and smaller than 360 deg in magnitude")
        if self.end is not None:
            if math.dist(self.start, self.end) <= 0.0:
                raise ValueError("start and end must be different points")
            if self.tangent is not None or self.radius is not None:
                raise ValueError("with 'end', give 'sweep' or 'length' + 'turn', not 'tangent'/'radius'")
            if (self.sweep is None) == (self.length is None):
                raise ValueError("with 'end', give exactly one of 'sweep' and 'length'")
            if self.length is not None:
                if self.turn is None:
                    raise ValueError("'length' needs 'turn: cw' or 'turn: ccw'")
                if not self.length > math.dist(self.start, self.end):
                    raise ValueError("arc length must be longer than the distance from start to end")
        else:
            if self.tangent is None or self.radius is None or self.sweep is None:
                raise ValueError("give 'end' (+ 'sweep' or 'length'), or 'tangent' + 'radius' + 'sweep'")
            if self.length is not None or self.turn is not None:
                raise ValueError("'length'/'turn' are only allowed with 'end'")
            _nonzero(self.tangent, "tangent")
        if self.turn is not None and self.length is None:
            raise ValueError("'turn' is only used with 'length'")
        return self

    def signed_sweep(self) -> float:
        """The sweep angle [rad] (solved from the length for the length form)."""
        if self.sweep is not None:
            return self.sweep
        n = math.sqrt(sum(c * c for c in self.normal))
        d = [b - a for a, b in zip(self.start, self.end)]
        dn = sum(di * ni / n for di, ni in zip(d, self.normal))
        c = math.sqrt(max(sum(di * di for di in d) - dn * dn, 0.0))
        ratio = c / self.length                     # sin(phi)/phi with phi = sweep/2
        lo, hi = 1e-12, math.pi
        for _ in range(200):                        # bisection: sin(x)/x decreases on (0, pi)
            mid = 0.5 * (lo + hi)
            if math.sin(mid) / mid > ratio:
                lo = mid
            else:
                hi = mid
        phi = 0.5 * (lo + hi)
        return (2.0 * phi) * (1.0 if self.turn == "ccw" else -1.0)


class NodesCsv(SpecModel):
    """Nodes and frames from the ``nodes.csv`` of an earlier formfind run (path relative to the
    spec file); ``rod``: which rod of that file (default: the only one, or this rod's name)."""

    path: str = Field(min_length=1)
    rod: Optional[str] = None


_GEOMETRY_KINDS = ("straight", "arc", "points", "nodes_csv")


class Geometry(SpecModel):
    """Exactly one of ``straight``, ``arc``, ``points`` or ``nodes_csv``."""

    straight: Optional[StraightGeometry] = None
    arc: Optional[ArcGeometry] = None
    points: Optional[list[Point3]] = Field(default=None, min_length=2)
    nodes_csv: Optional[NodesCsv] = None

    @model_validator(mode="after")
    def _exactly_one(self):
        given = [k for k in _GEOMETRY_KINDS if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of 'straight', 'arc', 'points', 'nodes_csv'"
                             + (f" (got {', '.join(given)})" if given else ""))
        return self

    @property
    def kind(self) -> str:
        return next(k for k in _GEOMETRY_KINDS if getattr(self, k) is not None)


# ----------------------------------------------------------------------------------------------
# section
# ----------------------------------------------------------------------------------------------
class Section(SpecModel):
    """Cross-section and material.

    Give either the six explicit properties ``A, AQ2, AQ3, J, I2, I3`` or a ``shape``
    with its dimensions; and ``E`` with either ``G`` or ``E_over_G``.

    Axes: ``I2`` is the second moment about the director a2 (bending with EI2 turns the
    tangent about a2), ``AQ3`` the shear area for shear along a3 (paired with EI2 in the
    thesis's shear factor alpha = 12 E I2 / (G AQ3 L0^2)).  For a ``rectangle``, ``b`` is
    the side along a2 and ``h`` the side along a3, so I2 = b h^3 / 12.
    """

    shape: Optional[Literal["rectangle", "chs", "circle"]] = None
    b: Optional[PositiveLength] = Field(default=None, description="rectangle side along a2 [m]")
    h: Optional[PositiveLength] = Field(default=None, description="rectangle side along a3 [m]")
    De: Optional[PositiveLength] = Field(default=None, description="CHS outer diameter [m]")
    t: Optional[PositiveLength] = Field(default=None, description="CHS wall thickness [m]")
    D: Optional[PositiveLength] = Field(default=None, description="solid circle diameter [m]")
    A: Optional[PositiveArea] = None
    AQ2: Optional[PositiveArea] = None
    AQ3: Optional[PositiveArea] = None
    J: Optional[PositiveSecondMoment] = None
    I2: Optional[PositiveSecondMoment] = None
    I3: Optional[PositiveSecondMoment] = None
    E: PositiveStress
    G: Optional[PositiveStress] = None
    E_over_G: Optional[Annotated[float, Field(gt=0)]] = None
    density: Optional[Annotated[Density, Field(ge=0)]] = Field(
        default=None, description="kg/m^3, only used for the self-weight (top-level 'gravity')")

    @model_validator(mode="after")
    def _consistent(self):
        explicit = [k for k in ("A", "AQ2", "AQ3", "J", "I2", "I3") if getattr(self, k) is not None]
        if self.shape is None:
            if len(explicit) != 6:
                missing = [k for k in ("A", "AQ2", "AQ3", "J", "I2", "I3") if getattr(self, k) is None]
                raise ValueError("give all of A, AQ2, AQ3, J, I2, I3 or a 'shape' "
                                 f"(rectangle, chs, circle); missing {', '.join(missing)}")
            for k in ("b", "h", "De", "t", "D"):
                if getattr(self, k) is not None:
                    raise ValueError(f"'{k}' is only allowed with a 'shape'")
        else:
            if explicit:
                raise ValueError(f"give either a 'shape' or explicit properties, not both "
                                 f"(got {', '.join(explicit)})")
            need = {"rectangle": ("b", "h"), "chs": ("De", "t"), "circle": ("D",)}[self.shape]
            others = {"b", "h", "De", "t", "D"} - set(need)
            for k in need:
                if getattr(self, k) is None:
                    raise ValueError(f"shape '{self.shape}' needs {', '.join(need)}; '{k}' is missing")
            for k in sorted(others):
                if getattr(self, k) is not None:
                    raise ValueError(f"'{k}' does not belong to shape '{self.shape}' "
                                     f"(needs {', '.join(need)})")
            if self.shape == "chs" and not (2.0 * self.t < self.De):
                raise ValueError("CHS wall thickness t must be smaller than De/2")
        if (self.G is None) == (self.E_over_G is None):
            raise ValueError("give exactly one of 'G' and 'E_over_G'")
        return self

    @property
    def shear_modulus(self) -> float:
        return self.G if self.G is not None else self.E / self.E_over_G


# ----------------------------------------------------------------------------------------------
# frames, supports, motions, loads
# ----------------------------------------------------------------------------------------------
class Rotation(SpecModel):
    """A rotation by ``angle`` [rad or "30 deg"] about ``axis`` (see module docstring)."""

    axis: AxisSpec
    angle: Angle

    @field_validator("axis")
    @classmethod
    def _axis_nonzero(cls, v):
        if not isinstance(v, str):
            _nonzero(v, "axis")
        return v


class TangentAngle(SpecModel):
    """A frame whose tangent a1 makes ``angle`` [rad or "30 deg"] with ``reference`` in the plane
    normal to ``plane_normal`` (counter-clockwise about it), a2 = ``plane_normal``, then turned by
    ``twist`` [rad] about a1."""

    angle: Angle
    plane_normal: Vec3 = (0.0, 0.0, 1.0)
    reference: Vec3 = (1.0, 0.0, 0.0)
    twist: Angle = 0.0

    @model_validator(mode="after")
    def _independent(self):
        _nonzero(self.plane_normal, "plane_normal")
        _nonzero(self.reference, "reference")
        n, r = self.plane_normal, self.reference
        cross = (n[1] * r[2] - n[2] * r[1], n[2] * r[0] - n[0] * r[2], n[0] * r[1] - n[1] * r[0])
        if math.sqrt(sum(c * c for c in cross)) < 1e-9 * math.sqrt(sum(c * c for c in n)) * math.sqrt(
                sum(c * c for c in r)):
            raise ValueError("reference must not be parallel to plane_normal")
        return self


class FrameSpec(SpecModel):
    """A target frame, given in exactly one way.

    * ``tangent_angle``: ``{angle: 30 deg, plane_normal: [0, 0, 1], reference: [1, 0, 0], twist: 0}``
      (see TangentAngle; a plain angle is accepted for the x-y plane);
    * ``rotate``: a list of rotations applied in order to the node's initial frame
      (e.g. ``[{axis: z, angle: 30 deg}]`` tilts the tangent 30 deg about z);
    * ``tangent`` (+ optional ``a2``): the director a1 and an approximate a2 (made
      orthogonal to a1; default the rod's ``a2_direction``);
    * ``rotation_vector`` [rad]: the absolute frame exp(hat(v)) (identity: a1 = x, a2 = y, a3 = z);
    * ``matrix``: the 3x3 matrix of the directors as columns (must be a rotation).
    """

    tangent_angle: Optional[Union[TangentAngle, Angle]] = None
    rotate: Optional[list[Rotation]] = Field(default=None, min_length=1)
    tangent: Optional[Vec3] = None
    a2: Optional[Vec3] = None
    rotation_vector: Optional[Angle3] = None
    matrix: Optional[tuple[Vec3, Vec3, Vec3]] = None

    @model_validator(mode="after")
    def _one_way(self):
        given = [k for k in ("tangent_angle", "rotate", "tangent", "rotation_vector", "matrix")
                 if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of 'tangent_angle', 'rotate', 'tangent', 'rotation_vector', "
                             "'matrix'" + (f" (got {', '.join(given)})" if given else ""))
        if self.a2 is not None and self.tangent is None:
            raise ValueError("'a2' is only allowed together with 'tangent'")
        if self.tangent is not None:
            _nonzero(self.tangent, "tangent")
        if self.matrix is not None:
            m = self.matrix
            # columns are directors: check orthonormality and det = +1 (tolerance 1e-6)
            cols = [[m[r][c] for r in range(3)] for c in range(3)]
            for i in range(3):
                for j in range(3):
                    dot = sum(cols[i][k] * cols[j][k] for k in range(3))
                    if abs(dot - (1.0 if i == j else 0.0)) > 1e-6:
                        raise ValueError("matrix is not a rotation: its columns are not orthonormal")
            det = (m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                   - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                   + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]))
            if det < 0:
                raise ValueError("matrix is not a rotation: it is a reflection (determinant -1)")
        return self


HoldSpec = Union[Literal["fixed", "free"], list[str]]


def _check_hold(value, kind: str):
    if isinstance(value, list):
        allowed = _DOF_NAMES[kind]
        bad = [v for v in value if v not in allowed]
        if bad:
            raise ValueError(f"unknown {kind} component(s) {bad}; allowed: {', '.join(allowed)}")
        if len(set(value)) != len(value):
            raise ValueError(f"repeated {kind} component in {value}")
    return value


def _all_held(value) -> bool:
    return value == "fixed" or (isinstance(value, list) and len(set(value)) == 3)


def _check_at(value: str) -> str:
    if not _AT_RE.match(value):
        raise ValueError(f"'{value}' is not a node reference; write '<rod>.start', '<rod>.end', "
                         "'<rod>.mid' or '<rod>.<node index>'")
    return value


class Support(SpecModel):
    """End condition of one node.

    ``translation``/``rotation``: ``fixed`` (all three held), ``free``, or a list of the
    held spatial components (``[ux, uz]``, ``[wx, wy]``).  A held translation keeps the
    node at ``position`` (default: its initial position); a fully held rotation keeps the
    node frame at ``frame`` (default: its initial frame).  A partly held rotation holds the
    named components of the rotation increment (the frame may only turn about the others).
    """

    at: str
    translation: HoldSpec = "fixed"
    rotation: HoldSpec = "fixed"
    position: Optional[Point3] = None
    frame: Optional[FrameSpec] = None

    _at = field_validator("at")(classmethod(lambda cls, v: _check_at(v)))

    @field_validator("translation")
    @classmethod
    def _tr(cls, v):
        return _check_hold(v, "translation")

    @field_validator("rotation")
    @classmethod
    def _rot(cls, v):
        return _check_hold(v, "rotation")

    @model_validator(mode="after")
    def _targets_need_holds(self):
        if self.position is not None and self.translation == "free":
            raise ValueError("'position' given for a node whose translation is free")
        if self.frame is not None and not _all_held(self.rotation):
            raise ValueError("'frame' needs rotation: fixed")
        return self


class Motion(SpecModel):
    """A prescribed motion of a held node during a stage.

    ``rotate``: rotations applied in order to the node's frame at the start of the
    stage (axes ``tangent``/``a2``/``a3`` are the directors at that moment);
    ``frame``: an absolute target frame instead (same forms as a support frame, where
    ``rotate`` there refers to the node's initial frame);
    ``move`` [m]: a displacement of the held position; ``position`` [m]: an absolute target
    (with a partly held translation only the held components are prescribed).
    """

    at: str
    rotate: Optional[list[Rotation]] = Field(default=None, min_length=1)
    frame: Optional[FrameSpec] = None
    move: Optional[Point3] = None
    position: Optional[Point3] = None

    _at = field_validator("at")(classmethod(lambda cls, v: _check_at(v)))

    @model_validator(mode="after")
    def _something(self):
        if self.rotate is not None and self.frame is not None:
            raise ValueError("give either 'rotate' or 'frame', not both")
        if self.move is not None and self.position is not None:
            raise ValueError("give either 'move' or 'position', not both")
        if all(getattr(self, k) is None for k in ("rotate", "frame", "move", "position")):
            raise ValueError("a motion needs at least one of 'rotate', 'frame', 'move', 'position'")
        return self


class PointLoad(SpecModel):
    """A point force [N] and/or moment [N m] at a node, in global components."""

    at: str
    force: Force3 = (0.0, 0.0, 0.0)
    moment: Moment3 = (0.0, 0.0, 0.0)

    _at = field_validator("at")(classmethod(lambda cls, v: _check_at(v)))


LoadSteps = Union[Annotated[int, Field(ge=1, le=10000)], list[Annotated[float, Field(gt=0, le=1)]]]


def _check_steps(v):
    if isinstance(v, list):
        if not v:
            raise ValueError("load_steps must not be empty")
        if any(b <= a for a, b in zip(v, v[1:])):
            raise ValueError("load_steps must increase")
        if abs(v[-1] - 1.0) > 1e-12:
            raise ValueError("the last load step must be 1.0")
    return v


class Stage(SpecModel):
    """One stage: the prescribed motions applied (from the state the previous stage left)
    and the loads active during it (the loads of a stage replace the previous stage's).
    ``load_steps`` (Newton): the fractions of the stage's motion and load at which
    equilibrium is found, e.g. ``[0.5, 0.75, 1.0]``, or a number of equal steps."""

    name: str = Field(min_length=1)
    motions: list[Motion] = Field(default_factory=list)
    loads: Optional[list[PointLoad]] = None
    load_steps: Optional[LoadSteps] = None

    _steps = field_validator("load_steps")(classmethod(lambda cls, v: _check_steps(v)))


# ----------------------------------------------------------------------------------------------
# rods and solver
# ----------------------------------------------------------------------------------------------
class Rod(SpecModel):
    """One rod of ``n_elements`` two-node Reissner-Simo elements.

    ``length`` [m]: target (unstressed) centreline length L0, split into equal element
    rest lengths; default the length of the initial geometry.
    ``a2_direction``: the global direction the section's a2 director points to (made
    orthogonal to the tangent); default z, or y if the rod is along z.
    ``rest_shape``: ``straight`` (no rest curvature), ``initial`` (the initial geometry
    is unstressed in bending and torsion: rest curvature K0 from its frames), or a
    geometry block (``{arc: ...}``) giving the unstressed shape.
    ``initial_frames``: ``geometry`` (node frames follow the initial centreline) or
    ``interpolate`` (inner frames are spherically interpolated between the target frames
    of the rod's first and last node, thesis §3.6.1).
    """

    name: str = Field(default="rod", pattern=r"^[A-Za-z_][\w-]*$")
    n_elements: int = Field(ge=1, le=20_000)  # all rods together: at most 20 000 (FormfindSpec)
    length: Optional[PositiveLength] = None
    geometry: Geometry
    section: Section
    a2_direction: Optional[Vec3] = None
    rest_shape: Union[Literal["straight", "initial"], Geometry] = "straight"
    initial_frames: Literal["geometry", "interpolate"] = "geometry"

    @field_validator("a2_direction")
    @classmethod
    def _a2(cls, v):
        return v if v is None else _nonzero(v, "a2_direction")


class DRSettings(SpecModel):
    """Dynamic relaxation (eqs. 39-48).

    ``dt`` [s]: time step (the fictitious masses scale with dt^2, so the path does not depend on
    it); ``beta``: factor on the rotational inertias (eq. 40b); ``mass_factor``: safety factor on
    the masses (2 = stable for any element, 1 = thesis eq. 40); ``mass``: ``stiffness``
    (default: a coupled mass matrix proportional to the rods' material stiffness, refactorised
    at every kinetic-damping reset: tens of steps instead of ~10^4, see ``solve_dr``; ``beta``
    is then unused and may not be given) or ``lumped`` (the nodal masses and inertias of eqs.
    40-41, the thesis's method); ``damping``: ``kinetic``
    (velocities reset at kinetic-energy peaks) or ``viscous`` (eq. 43, mass-proportional
    ``viscous_damping`` c [1/s]); ``max_steps``: step limit (exit 3 when reached; default 5000
    with the coupled mass, 200000 with lumped masses); ``stall_resets``: stop early (exit 3, with
    what to try) when the residual has not halved over that many kinetic-damping resets (default
    50 with the coupled mass, ``off`` with lumped masses, whose residual is not monotone over
    hundreds of resets); stop when both
    kinetic energies are below ``energy_tol`` [J] (default 1e-12 x the peak kinetic energy) and
    the relative residual is below ``residual_tol``; ``snapshot_steps``: steps whose shapes are
    kept for fig19_shapes.png (default 0, 1, 2, 5, 10, 20, 50, ...); ``history_every``: record
    every k-th step in history.csv; ``record_energy``: also record the strain energy;
    ``max_step_rotation`` [rad]: cap of a node's rotation per step (default 0.05 with
    lumped masses, 0.5 with the coupled mass); ``inertia_update_every``: steps
    between updates of the state-dependent masses and inertias.
    """

    dt: PositiveTime = 1.0
    beta: Annotated[float, Field(gt=0)] = 1.0
    mass_factor: Annotated[float, Field(gt=0)] = 2.0
    mass: Literal["stiffness", "lumped"] = "stiffness"
    damping: Literal["kinetic", "viscous"] = "kinetic"
    viscous_damping: Optional[Annotated[float, Field(gt=0)]] = None
    max_steps: Optional[Annotated[int, Field(ge=1, le=100_000_000)]] = None
    stall_resets: Optional[Union[Annotated[int, Field(ge=1)], Literal["off"]]] = None
    energy_tol: Optional[Annotated[float, Field(gt=0)]] = None
    residual_tol: Annotated[float, Field(ge=1e-14, lt=1)] = 1e-6  # double precision reaches ~1e-15
    snapshot_steps: list[Annotated[int, Field(ge=0)]] = Field(default_factory=list)
    history_every: Annotated[int, Field(ge=1)] = 1
    record_energy: bool = False
    max_step_rotation: Optional[Annotated[float, Field(gt=0)]] = None
    inertia_update_every: Annotated[int, Field(ge=1)] = 50

    @model_validator(mode="after")
    def _viscous(self):
        if self.viscous_damping is not None and self.damping != "viscous":
            raise ValueError("'viscous_damping' is only used with damping: viscous")
        if self.mass == "stiffness" and "beta" in self.model_fields_set:
            raise ValueError("'beta' (rotational inertia factor) is not used with mass: stiffness")
        return self


class NewtonSettings(SpecModel):
    """Newton on the same discrete equations.

    ``load_steps``: default stepping of every stage (list of increasing fractions ending
    at 1.0, or a number of equal steps); ``tol``: relative residual; ``max_iterations``
    per step; ``line_search``; ``adaptive`` step halving on failure.
    """

    load_steps: LoadSteps = 1
    tol: Annotated[float, Field(ge=1e-14, lt=1)] = 1e-8  # double precision reaches ~1e-15
    max_iterations: Annotated[int, Field(ge=1, le=10000)] = 50
    line_search: bool = True
    adaptive: bool = True

    _steps = field_validator("load_steps")(classmethod(lambda cls, v: _check_steps(v)))


class Solver(SpecModel):
    """``method``: ``dr`` or ``newton``; the settings of the chosen method."""

    method: Literal["dr", "newton"] = "dr"
    dr: DRSettings = Field(default_factory=DRSettings)
    newton: NewtonSettings = Field(default_factory=NewtonSettings)


class TheoryReference(SpecModel):
    """Closed-form reference drawn in fig17 and reported in result.json.

    ``elastica``: the inflexional elastica between the end supports of the rod with
    inflexions at the ends (pinned-pinned Euler arch), chord = the supports' distance and
    length = the rod's L0; ``circle``: a circular arc of the rod's L0 over the same chord.
    """

    kind: Literal["elastica", "circle"]
    rod: Optional[str] = None


class Joint(SpecModel):
    """A connection of two nodes that coincide in the initial geometry (``between: [a.end, b.start]``).

    ``kind``: ``rigid`` (translations and the relative orientation of the two initial frames kept,
    so kinks are allowed) or ``pinned`` (translations only); modelled by a penalty element whose
    stiffness is ``stiffness_factor`` x that of the stiffest adjacent element end.
    """

    between: tuple[str, str]
    kind: Literal["rigid", "pinned"] = "rigid"
    stiffness_factor: Annotated[float, Field(ge=10, le=1e8)] = 1e3

    @field_validator("between")
    @classmethod
    def _refs(cls, v):
        for at in v:
            _check_at(at)
        if v[0] == v[1]:
            raise ValueError("a joint needs two different nodes")
        return v


class ReferencePoints(SpecModel):
    """Reference nodal coordinates [m] (e.g. an implicit solution, thesis Fig. 22), drawn in
    fig22_coordinates.png and compared node by node (same node count) in result.json."""

    label: str = "reference"
    points: list[Point3] = Field(min_length=1)


class FormfindSpec(SpecModel):
    """Top level of a formfind spec."""

    title: str = ""
    rods: list[Rod] = Field(min_length=1)
    supports: list[Support] = Field(min_length=1)
    loads: list[PointLoad] = Field(default_factory=list)
    stages: list[Stage] = Field(default_factory=list)
    solver: Solver = Field(default_factory=Solver)
    theory: Optional[TheoryReference] = None
    reference: Optional[ReferencePoints] = None
    joints: list[Joint] = Field(default_factory=list)
    gravity: Optional[tuple[Acceleration, Acceleration, Acceleration]] = Field(
        default=None, description="acceleration vector [m/s^2] of the self-weight, e.g. [0, 0, -9.81]")
    report_length_unit: Literal["m", "mm", "cm", "in", "ft"] = Field(
        default="m", description="unit used for lengths in the printed summary only")
    up: Optional[Vec3] = Field(
        default=None, description="direction of positive heights (midspan_height, branch); default: "
                                  "opposite to gravity, else the rod's a2 direction x its chord")

    @field_validator("up")
    @classmethod
    def _up(cls, v):
        return v if v is None else _nonzero(v, "up")

    @model_validator(mode="after")
    def _references(self):
        names = [r.name for r in self.rods]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"rod names must be unique; repeated: {', '.join(dup)}")
        by_name = {r.name: r for r in self.rods}

        def check(at: str, where: str) -> None:
            resolve_at(at, by_name, where)

        seen = {}
        for i, s in enumerate(self.supports):
            check(s.at, f"supports[{i}].at")
            key = resolve_at(s.at, by_name, f"supports[{i}].at")
            if key in seen:
                raise ValueError(f"supports[{i}].at: node '{s.at}' already has a support (supports[{seen[key]}])")
            seen[key] = i
        for i, load in enumerate(self.loads):
            check(load.at, f"loads[{i}].at")
        stage_names = [st.name for st in self.stages]
        if len(set(stage_names)) != len(stage_names):
            raise ValueError("stage names must be unique")
        for j, st in enumerate(self.stages):
            for i, m in enumerate(st.motions):
                key = resolve_at(m.at, by_name, f"stages[{j}].motions[{i}].at")
                if key not in seen:
                    raise ValueError(f"stages[{j}].motions[{i}].at: node '{m.at}' has no support; "
                                     "only held nodes can be moved")
                sup = self.supports[seen[key]]
                if (m.rotate is not None or m.frame is not None) and not _all_held(sup.rotation):
                    raise ValueError(f"stages[{j}].motions[{i}]: a rotation is prescribed at '{m.at}' "
                                     "but its support does not hold the rotation (rotation: fixed)")
                if (m.move is not None or m.position is not None) and sup.translation == "free":
                    raise ValueError(f"stages[{j}].motions[{i}]: a displacement is prescribed at "
                                     f"'{m.at}' but its support does not hold the translation")
            for i, load in enumerate(st.loads or []):
                check(load.at, f"stages[{j}].loads[{i}].at")
        for i, j in enumerate(self.joints):
            a = resolve_at(j.between[0], by_name, f"joints[{i}].between[0]")
            b = resolve_at(j.between[1], by_name, f"joints[{i}].between[1]")
            if a == b:
                raise ValueError(f"joints[{i}]: both ends are node {a[0]}.{a[1]}")
        if self.gravity is not None:
            for i, r in enumerate(self.rods):
                if r.section.density is None:
                    raise ValueError(f"rods[{i}].section.density is needed for the self-weight ('gravity')")
        if self.theory is not None:
            if self.theory.rod is not None and self.theory.rod not in by_name:
                raise ValueError(f"theory.rod: unknown rod '{self.theory.rod}'; rods: {', '.join(names)}")
            if self.theory.rod is None and len(self.rods) > 1:
                raise ValueError("theory.rod: name the rod the theory reference applies to")
        total = sum(r.n_elements for r in self.rods)
        if total > 20_000:  # memory and time grow with it: refuse before any work (about 0.5 GB at the limit)
            raise ValueError(f"rods: {total} elements in all, more than the limit of 20000")
        return self


def resolve_at(at: str, rods_by_name: dict, where: str = "at") -> tuple[str, int]:
    """``"rod.end"`` -> ``("rod", n_elements)``; raises ValueError naming ``where``."""
    m = _AT_RE.match(at)
    if not m:
        raise ValueError(f"{where}: '{at}' is not a node reference")
    rod_name = m.group("rod")
    if rod_name is None:
        if len(rods_by_name) != 1:
            raise ValueError(f"{where}: '{at}' must name the rod ('<rod>.{at}') when there are several rods")
        rod_name = next(iter(rods_by_name))
    if rod_name not in rods_by_name:
        raise ValueError(f"{where}: unknown rod '{rod_name}'; rods: {', '.join(rods_by_name)}")
    n = rods_by_name[rod_name].n_elements
    w = m.group("where")
    if w == "start":
        idx = 0
    elif w == "end":
        idx = n
    elif w == "mid":
        if n % 2:
            raise ValueError(f"{where}: '{at}': rod '{rod_name}' has an odd number of elements ({n}), "
                             "so there is no middle node; give a node index")
        idx = n // 2
    else:
        idx = int(w)
        if idx > n:
            raise ValueError(f"{where}: node index {idx} is beyond the last node ({n}) of rod '{rod_name}'")
    return rod_name, idx
