"""Spec of ``bendact archgen``: a tied arch from elastica segments (thesis ch. 4).

Example (configs/archgen_table12.yaml)::

    kind: archgen
    name: table12
    method: direct                # direct | perpendicular | symmetric | constrained
    n_sections: 5
    T0: 1                         # force in cable 0 (model units; default 1)
    theta_inflexion0: 40 deg      # or k0: 0.3420 (k0 = sin(theta0/2))
    phi: [-15 deg, -7.5 deg, -7.5 deg, -15 deg]
    alpha: [-70 deg, -95 deg, 275 deg, -60 deg]
    theta_prev: [30 deg, 10 deg, -2.5 deg, -15 deg]
    EI: 0.10132118364233778       # one value for every section, or a list (default 1/pi^2)
    scale: {critical_length: 4 m, EI: 23.72 kN m^2}
    output: {points_per_segment: 101, elevation_figure: fig32_elevation.png}

Array entries may be ``unknown`` or ``{guess: 30 deg, bracket: [20 deg, 39 deg]}`` (method
``constrained``): they are solved for so that the listed constraints hold.  Every key is
documented in the README (section ``bendact archgen``).
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, Optional, Union

import numpy as np
from pydantic import AfterValidator, BeforeValidator, Field, ValidationError, model_validator

from bendact_cli.spec.common import SpecModel
from bendact_cli.spec.units import parse_quantity

DEFAULT_EI = 1.0 / math.pi**2


def _unknown_model(dimension: str):
    def conv(v):
        return parse_quantity(v, dimension)

    Q = Annotated[float, BeforeValidator(conv)]

    class Unknown(SpecModel):
        """An unknown value: optional initial ``guess`` and search ``bracket`` [lo, hi]."""

        guess: Optional[Q] = None
        bracket: Optional[tuple[Q, Q]] = None

        @model_validator(mode="after")
        def _order(self):
            if self.bracket is not None and not self.bracket[0] < self.bracket[1]:
                raise ValueError("bracket must be [lo, hi] with lo < hi")
            return self

    Unknown.__name__ = f"Unknown_{dimension}"
    return Unknown


UnknownAngle = _unknown_model("angle")
UnknownStiffness = _unknown_model("flexural_stiffness")
UnknownDimensionless = _unknown_model("dimensionless")
UnknownForce = _unknown_model("force")


def _entry(dimension: str, unknown_cls):
    def before(v: Any):
        if isinstance(v, str) and v.strip().lower() == "unknown":
            return unknown_cls()
        if isinstance(v, dict):
            try:
                return unknown_cls.model_validate(v)
            except ValidationError as exc:
                err = exc.errors(include_url=False)[0]
                where = ".".join(str(p) for p in err.get("loc", ()))
                msg = err.get("msg", "invalid").removeprefix("Value error, ")
                raise ValueError(f"unknown entry {{guess, bracket}}: {where + ': ' if where else ''}{msg}") from None
        return parse_quantity(v, dimension)

    return Annotated[Union[float, unknown_cls], BeforeValidator(before)]


AngleEntry = _entry("angle", UnknownAngle)
StiffnessEntry = _entry("flexural_stiffness", UnknownStiffness)
DimensionlessEntry = _entry("dimensionless", UnknownDimensionless)
ForceEntry = _entry("force", UnknownForce)



def _in_range(lo: float, hi: float, what: str):
    """AfterValidator: a given angle, and the guess and bracket of an unknown one, lie in (lo, hi) [rad]
    (the physical ranges of the thesis's definitions, section 4.3.1; README "Angle ranges")."""
    def check(v):
        vals = [v] if isinstance(v, float) else \
            ([v.guess] if v.guess is not None else []) + (list(v.bracket) if v.bracket is not None else [])
        for x in vals:
            if not lo < x < hi:
                raise ValueError(f"{what} must lie in ({math.degrees(lo):g}, {math.degrees(hi):g}) deg "
                                 f"(got {math.degrees(x):.6g} deg)")
        return v

    return AfterValidator(check)


# phi: angle between consecutive cables; theta_prev: rod-cable angle; alpha: a direction (the thesis's
# Table 12 prints 275 deg), one turn either way; theta_inflexion0: rod-cable angle at A of an arch
PhiEntry = Annotated[AngleEntry, _in_range(-math.pi, math.pi, "the angle between two cables")]
AlphaEntry = Annotated[AngleEntry, _in_range(-2 * math.pi, 2 * math.pi, "the deviator direction alpha")]
ThetaEntry = Annotated[AngleEntry, _in_range(-math.pi, math.pi, "the rod-cable angle")]
Theta0Entry = Annotated[AngleEntry, _in_range(0.0, math.pi, "the rod-cable angle at A")]

ConstraintName = Literal["perpendicular_deviators", "equal_stiffness", "equal_section_lengths",
                         "equal_projected_spacing"]


class RiseToSpan(SpecModel):
    rise_to_span: Annotated[float, BeforeValidator(lambda v: parse_quantity(v, "dimensionless")),
                            Field(gt=0)]


class SpanTarget(SpecModel):
    span: Annotated[float, BeforeValidator(lambda v: parse_quantity(v, "length")), Field(gt=0)]


class RiseTarget(SpecModel):
    rise: Annotated[float, BeforeValidator(lambda v: parse_quantity(v, "length")), Field(gt=0)]


Constraint = Union[ConstraintName, RiseToSpan, SpanTarget, RiseTarget]

_L = Annotated[float, BeforeValidator(lambda v: parse_quantity(v, "length")), Field(gt=0)]
_EI = Annotated[float, BeforeValidator(lambda v: parse_quantity(v, "flexural_stiffness")), Field(gt=0)]
_F = Annotated[float, BeforeValidator(lambda v: parse_quantity(v, "force")), Field(gt=0)]


class ScaleSpec(SpecModel):
    """Scaling (section 4.4): at most one length key and at most one force key."""

    critical_length: Optional[_L] = None
    """lc_0 of the physical structure [m]."""
    span: Optional[_L] = None
    """span of the physical structure [m]."""
    EI: Optional[_EI] = None
    """EI_0 of the physical structure [N m^2] (then T0 = pi^2 EI_0 / lc_0^2, eq. 64)."""
    T0: Optional[_F] = None
    """force in cable 0 of the physical structure [N] (then EI_0 = T0 lc_0^2 / pi^2, eq. 63)."""

    @model_validator(mode="after")
    def _one_each(self):
        if self.critical_length is not None and self.span is not None:
            raise ValueError("give either critical_length or span, not both")
        if self.EI is not None and self.T0 is not None:
            raise ValueError("give either EI or T0, not both")
        return self


class OutputSpec(SpecModel):
    points_per_segment: int = Field(default=101, ge=2, le=10001)
    """samples per elastica section in rod.csv and the figures (both ends included)."""
    figures: bool = True
    elevation_figure: str = "elevation.png"
    force_polygon_figure: str = "fig31_force_polygon.png"
    elastica_family_figure: str = "fig28_elastica_family.png"

    @model_validator(mode="after")
    def _png(self):
        for name in (self.elevation_figure, self.force_polygon_figure, self.elastica_family_figure):
            if not name.endswith(".png") or "/" in name or "\\" in name:
                raise ValueError(f"figure names must be plain file names ending in .png (got {name!r})")
        return self


class ArchgenSpec(SpecModel):
    """Top-level spec of ``bendact archgen``."""

    kind: Literal["archgen"]
    name: Optional[str] = None
    description: Optional[str] = None
    method: Literal["direct", "perpendicular", "symmetric", "constrained"] = "direct"
    n_sections: int = Field(ge=2, le=200)
    symmetric: Optional[bool] = None
    """constrained only: solve a symmetric structure (even/odd from n_sections); default false."""
    T0: ForceEntry = 1.0
    k0: Optional[DimensionlessEntry] = None
    theta_inflexion0: Optional[Theta0Entry] = None
    phi: Optional[list[PhiEntry]] = None
    alpha: Optional[list[AlphaEntry]] = None
    theta_prev: Optional[list[ThetaEntry]] = None
    EI: Optional[Union[StiffnessEntry, list[StiffnessEntry]]] = None
    constraints: list[Constraint] = Field(default_factory=list)
    sense_reversal: Literal["wrap", "error"] = "wrap"
    scale: Optional[ScaleSpec] = None
    output: OutputSpec = Field(default_factory=OutputSpec)

    @model_validator(mode="after")
    def _consistency(self):
        if (self.k0 is None) == (self.theta_inflexion0 is None):
            raise ValueError("give exactly one of k0 and theta_inflexion0")
        if isinstance(self.k0, float) and not 0 < self.k0 < 1:
            raise ValueError(f"k0 must be in (0, 1) (got {self.k0:g})")
        if isinstance(self.theta_inflexion0, float) and not 0 < self.theta_inflexion0 < math.pi:
            raise ValueError("theta_inflexion0 must be in (0, 180 deg)")
        names = [c if isinstance(c, str) else next(iter(c.model_dump())) for c in self.constraints]
        if self.method in ("direct", "perpendicular") and self.constraints:
            raise ValueError(f"constraints are not used with method {self.method}; use method constrained "
                             "(or symmetric for perpendicular_deviators)")
        if self.method == "symmetric" and any(n != "perpendicular_deviators" for n in names):
            raise ValueError("method symmetric accepts only the constraint perpendicular_deviators; "
                             "use method constrained for the others")
        if self.method == "constrained" and not self.constraints:
            raise ValueError("method constrained needs at least one constraint")
        if self.symmetric is not None and self.method != "constrained":
            raise ValueError("'symmetric' is only used with method constrained (method symmetric implies it)")
        if self.scale is not None and self.scale.span is not None and any(n == "span" for n in names):
            raise ValueError("a span constraint and scaling by span contradict each other")
        return self

    # ---- conversion to the engine's problem ---------------------------------------------------
    @property
    def symmetry(self) -> str:
        sym = self.method == "symmetric" or (self.method == "constrained" and bool(self.symmetric))
        if not sym:
            return "none"
        return "even" if self.n_sections % 2 == 0 else "odd"

    def constraint_list(self) -> list[tuple[str, Any]]:
        out = [("perpendicular_deviators", None)] if self.method == "perpendicular" else []
        for c in self.constraints:
            if isinstance(c, str):
                out.append((c, None))
            else:
                (k, v), = c.model_dump().items()
                out.append((k, float(v)))
        return out


def _split(entries, name, guesses, brackets):
    """Array of floats with NaN for unknowns; records guesses / brackets by engine name."""
    if entries is None:
        return None
    if not isinstance(entries, list):
        entries = [entries]
    vals = []
    for j, e in enumerate(entries):
        if isinstance(e, float):
            vals.append(e)
        else:
            vals.append(np.nan)
            key = f"{name}[{j}]"
            if e.guess is not None:
                guesses[key] = e.guess
            if e.bracket is not None:
                brackets[key] = tuple(e.bracket)
    return np.array(vals, dtype=float)


def _scalar(entry, name, guesses, brackets, convert=lambda v: v):
    """A scalar entry: float, or NaN with its guess / bracket recorded under ``name``."""
    if isinstance(entry, float):
        return entry
    if entry.guess is not None:
        guesses[name] = convert(entry.guess)
    if entry.bracket is not None:
        brackets[name] = tuple(convert(b) for b in entry.bracket)
    return np.nan


def problem_from_spec(spec: ArchgenSpec):
    """Convert a validated spec into (ArchProblem, Scale | None, points_per_segment)."""
    from bendact_cli.design.archgen import ArchProblem, Scale

    guesses: dict = {}
    brackets: dict = {}
    values: dict = {}
    for name in ("phi", "alpha", "theta_prev"):
        arr = _split(getattr(spec, name), name, guesses, brackets)
        if arr is not None:
            values[name] = arr
    EI = spec.EI if spec.EI is not None else DEFAULT_EI
    values["EI"] = _split(EI, "EI", guesses, brackets)
    values["T0"] = _scalar(spec.T0, "T0", guesses, brackets)
    if spec.k0 is not None:
        k0 = _scalar(spec.k0, "k0", guesses, brackets)
    else:
        th = _scalar(spec.theta_inflexion0, "k0", guesses, brackets, convert=lambda t: math.sin(t / 2))
        k0 = math.sin(th / 2) if not math.isnan(th) else np.nan
    values["k0"] = k0
    scale = None
    length_factor = 1.0
    scale_cl = None
    if spec.scale is not None:
        s = spec.scale
        length_by = "critical_length" if s.critical_length is not None else ("span" if s.span is not None else None)
        force_by = "EI" if s.EI is not None else ("T0" if s.T0 is not None else None)
        scale = Scale(length_by, s.critical_length if length_by == "critical_length" else s.span,
                      force_by, s.EI if force_by == "EI" else s.T0)
        if length_by == "critical_length":
            scale_cl = s.critical_length      # span / rise constraints: factor = lc_0 target / lc_0
    problem = ArchProblem(n_sections=spec.n_sections, symmetry=spec.symmetry, values=values,
                          constraints=tuple(spec.constraint_list()), guesses=guesses, brackets=brackets,
                          sense_reversal=spec.sense_reversal, length_factor=length_factor,
                          scale_critical_length=scale_cl)
    return problem, scale, spec.output.points_per_segment
