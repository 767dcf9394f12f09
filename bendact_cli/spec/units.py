"""Physical quantities in specs: an SI number or a string with a unit.

A YAML value such as ``30 GPa``, ``23.72 kN m^2``, ``40 deg``, ``5 kN/m2`` or
``10 %`` is converted to a float in SI units (N, m, s, kg, Pa, rad) at the spec
boundary; a plain number is taken as already in SI (angles in radians).

The grammar of a unit expression: factors separated by spaces, ``*`` or ``·``;
one optional ``/`` after which every factor is in the denominator; a factor is a
unit symbol with an optional integer power, written ``m^2``, ``m2`` or ``m**2``.

Dimensions are exponent vectors over (mass, length, time, angle).  Angles are
kept as a separate base dimension so that ``Angle`` rejects ``"3 m"`` and
``Length`` rejects ``"40 deg"``.
"""

from __future__ import annotations

import functools
import math
import re
from typing import Annotated

from pydantic import BeforeValidator, Field

# (scale to SI, (M, L, T, angle))
_UNITS: dict[str, tuple[float, tuple[int, int, int, int]]] = {
    # length
    "m": (1.0, (0, 1, 0, 0)), "mm": (1e-3, (0, 1, 0, 0)), "cm": (1e-2, (0, 1, 0, 0)),
    "km": (1e3, (0, 1, 0, 0)), "in": (0.0254, (0, 1, 0, 0)), "ft": (0.3048, (0, 1, 0, 0)),
    # mass
    "kg": (1.0, (1, 0, 0, 0)), "g": (1e-3, (1, 0, 0, 0)), "t": (1e3, (1, 0, 0, 0)),
    # time
    "s": (1.0, (0, 0, 1, 0)), "ms": (1e-3, (0, 0, 1, 0)),
    # force
    "N": (1.0, (1, 1, -2, 0)), "kN": (1e3, (1, 1, -2, 0)), "MN": (1e6, (1, 1, -2, 0)),
    "lb": (4.4482216152605, (1, 1, -2, 0)), "lbf": (4.4482216152605, (1, 1, -2, 0)),
    "kip": (4448.2216152605, (1, 1, -2, 0)),
    # stress / pressure
    "Pa": (1.0, (1, -1, -2, 0)), "kPa": (1e3, (1, -1, -2, 0)), "MPa": (1e6, (1, -1, -2, 0)),
    "GPa": (1e9, (1, -1, -2, 0)), "psi": (6894.757293168361, (1, -1, -2, 0)),
    "ksi": (6894757.293168361, (1, -1, -2, 0)),
    # angle
    "rad": (1.0, (0, 0, 0, 1)), "deg": (math.pi / 180.0, (0, 0, 0, 1)),
    # dimensionless
    "%": (1e-2, (0, 0, 0, 0)),
}

#: Named dimensions accepted by :func:`parse_quantity`, with their SI unit for messages.
DIMENSIONS: dict[str, tuple[tuple[int, int, int, int], str]] = {
    "dimensionless": ((0, 0, 0, 0), "1"),
    "length": ((0, 1, 0, 0), "m"),
    "area": ((0, 2, 0, 0), "m^2"),
    "second_moment": ((0, 4, 0, 0), "m^4"),
    "mass": ((1, 0, 0, 0), "kg"),
    "mass_per_length": ((1, -1, 0, 0), "kg/m"),
    "density": ((1, -3, 0, 0), "kg/m^3"),
    "time": ((0, 0, 1, 0), "s"),
    "force": ((1, 1, -2, 0), "N"),
    "force_per_length": ((1, 0, -2, 0), "N/m"),
    "stress": ((1, -1, -2, 0), "Pa"),
    "pressure": ((1, -1, -2, 0), "Pa"),
    "moment": ((1, 2, -2, 0), "N m"),
    "flexural_stiffness": ((1, 3, -2, 0), "N m^2"),
    "axial_stiffness": ((1, 1, -2, 0), "N"),
    "unit_weight": ((1, -2, -2, 0), "N/m^3"),
    "acceleration": ((0, 1, -2, 0), "m/s^2"),
    "angle": ((0, 0, 0, 1), "rad"),
}

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_QUANTITY_RE = re.compile(rf"^\s*({_NUMBER})\s*(.*?)\s*$")
_FACTOR_RE = re.compile(r"^([A-Za-z%]+?)(?:(?:\^|\*\*)?(-?\d+))?$")


class UnitError(ValueError):
    """A value whose unit is unknown or of the wrong dimension."""


# a pure function of the string, kept per unit: an optimiser validates one spec per evaluation, with the
# same few units (errors are raised again each time, not cached)
@functools.lru_cache(maxsize=256)
def _parse_unit(expr: str) -> tuple[float, tuple[int, ...]]:
    expr = expr.replace("·", " ").replace("*", " ").replace(" ^", "^").replace("^ ", "^")
    # restore '**' powers mangled above: "m  2" cannot happen because '**' -> '  ' then digits;
    # accept that form explicitly
    expr = re.sub(r"([A-Za-z])\s\s(-?\d+)", r"\1^\2", expr)
    if expr.count("/") > 1:
        raise UnitError(f"unit '{expr}' has more than one '/'")
    numerator, _, denominator = expr.partition("/")
    scale, dims = 1.0, [0, 0, 0, 0]
    for part, sign in ((numerator, 1), (denominator, -1)):
        for token in part.split():
            match = _FACTOR_RE.match(token)
            if not match or match.group(1) not in _UNITS:
                # a symbol with trailing digits such as 'm2' or 'cm4'
                raise UnitError(f"unknown unit '{token}'")
            factor_scale, factor_dims = _UNITS[match.group(1)]
            power = int(match.group(2)) if match.group(2) else 1
            scale *= factor_scale ** (sign * power)
            for axis in range(4):
                dims[axis] += sign * power * factor_dims[axis]
    if denominator.strip() == "" and "/" in expr:
        raise UnitError(f"unit '{expr}' has nothing after '/'")
    return scale, tuple(dims)


def _a(word: str) -> str:
    return ("an " if word[:1] in "aeiou" else "a ") + word


def _dimension_name(dims: tuple[int, ...]) -> str:
    for name, (d, _) in DIMENSIONS.items():
        if d == dims and name not in ("pressure", "axial_stiffness"):
            return name
    return "M^{} L^{} T^{} angle^{}".format(*dims)


def parse_quantity(value: object, dimension: str) -> float:
    """Convert ``value`` to a float in SI units of ``dimension``.

    Parameters
    ----------
    value:
        An int/float (taken as SI) or a string ``"<number> <unit>"``.
    dimension:
        A key of :data:`DIMENSIONS`, e.g. ``"stress"``.

    Raises
    ------
    UnitError (a ``ValueError``) with a message saying what was expected.
    """
    expected, si_unit = DIMENSIONS[dimension]
    if isinstance(value, bool):
        raise UnitError(f"expected {_a(dimension)} (number in {si_unit} or string with a unit), got a boolean")
    if isinstance(value, (int, float)):
        try:
            number = float(value)
        except OverflowError:  # an int with hundreds of digits
            number = math.inf
        if not math.isfinite(number):
            raise UnitError(f"expected a finite {dimension}, got {value}")
        return _physical(number, value, dimension)
    if not isinstance(value, str):
        raise UnitError(f"expected {_a(dimension)} (number in {si_unit} or string such as '1 {si_unit}'), "
                        f"got {type(value).__name__}")
    match = _QUANTITY_RE.match(value)
    if not match:
        raise UnitError(f"cannot read '{value}' as {_a(dimension)}: write a number and a unit, e.g. '1 {si_unit}'")
    number = float(match.group(1))
    unit = match.group(2)
    if unit == "":
        scale, dims = 1.0, (0, 0, 0, 0)
        if expected != dims:
            if not math.isfinite(number):
                raise UnitError(f"'{value}' is not finite")
            return _physical(number, value, dimension)  # a bare number in a string is SI, as a YAML number
    else:
        scale, dims = _parse_unit(unit)
    if dims != expected:
        raise UnitError(f"'{value}' is {_a(_dimension_name(dims))}, expected {_a(dimension)} (SI unit {si_unit})")
    result = number * scale
    if not math.isfinite(result):
        raise UnitError(f"'{value}' is not finite")
    return _physical(result, value, dimension)


#: Largest magnitude of any quantity in SI units; beyond it a value is not physical (E = 1e308 Pa
#: would overflow every product it enters) and is refused with one message.
MAX_MAGNITUDE = 1e20
#: Smallest non-zero magnitude of a dimensional quantity in SI units (1e-30 m^4 is far below any
#: section).
MIN_MAGNITUDE = 1e-30


def _physical(result: float, value: object, dimension: str) -> float:
    size = abs(result)
    if size > MAX_MAGNITUDE or (dimension != "dimensionless" and 0.0 < size < MIN_MAGNITUDE):
        si_unit = DIMENSIONS[dimension][1]
        raise UnitError(f"{value!r} is not a physical {dimension.replace('_', ' ')} ({result:.3g} {si_unit}; "
                        f"magnitudes from {MIN_MAGNITUDE:g} to {MAX_MAGNITUDE:g} in SI units are accepted)")
    return result


def _quantity(dimension: str):
    def validate(value: object) -> float:
        return parse_quantity(value, dimension)

    validate.__name__ = f"parse_{dimension}"
    validate.dimension = dimension  # read by plausibility_warnings
    return BeforeValidator(validate)


Dimensionless = Annotated[float, _quantity("dimensionless")]
Length = Annotated[float, _quantity("length")]
Area = Annotated[float, _quantity("area")]
SecondMoment = Annotated[float, _quantity("second_moment")]
Mass = Annotated[float, _quantity("mass")]
MassPerLength = Annotated[float, _quantity("mass_per_length")]
Density = Annotated[float, _quantity("density")]
Time = Annotated[float, _quantity("time")]
Force = Annotated[float, _quantity("force")]
ForcePerLength = Annotated[float, _quantity("force_per_length")]
Stress = Annotated[float, _quantity("stress")]
Pressure = Annotated[float, _quantity("pressure")]
Moment = Annotated[float, _quantity("moment")]
FlexuralStiffness = Annotated[float, _quantity("flexural_stiffness")]
AxialStiffness = Annotated[float, _quantity("axial_stiffness")]
UnitWeight = Annotated[float, _quantity("unit_weight")]
Acceleration = Annotated[float, _quantity("acceleration")]
Angle = Annotated[float, _quantity("angle")]

# Strictly positive variants (stiffnesses, lengths, strengths ...)
PositiveDimensionless = Annotated[Dimensionless, Field(gt=0)]
PositiveLength = Annotated[Length, Field(gt=0)]
PositiveArea = Annotated[Area, Field(gt=0)]
PositiveSecondMoment = Annotated[SecondMoment, Field(gt=0)]
PositiveForce = Annotated[Force, Field(gt=0)]
PositiveStress = Annotated[Stress, Field(gt=0)]
PositivePressure = Annotated[Pressure, Field(gt=0)]
PositiveFlexuralStiffness = Annotated[FlexuralStiffness, Field(gt=0)]
PositiveAxialStiffness = Annotated[AxialStiffness, Field(gt=0)]
PositiveTime = Annotated[Time, Field(gt=0)]
NonNegativeLength = Annotated[Length, Field(ge=0)]
NonNegativeForce = Annotated[Force, Field(ge=0)]
NonNegativePressure = Annotated[Pressure, Field(ge=0)]
NonNegativeMassPerLength = Annotated[MassPerLength, Field(ge=0)]


# --------------------------------------------------------------------------- plausibility of bare numbers

#: Plausible magnitudes (SI) of a bare number (no unit written) by dimension: outside, the value is
#: still used as written (read in SI units) but a warning names its SI reading -- ``diameter: 12``
#: is 12 m, probably meant as 12 mm.  Zero is always plausible.
PLAUSIBLE: dict[str, tuple[float, float]] = {
    "length": (1e-4, 1e4),
    "area": (1e-9, 10.0),
    "second_moment": (1e-16, 10.0),
    "mass_per_length": (1e-4, 1e5),
    "density": (1.0, 3e4),
    "force": (1e-3, 1e9),
    "force_per_length": (1e-3, 1e8),
    "stress": (1e3, 1e12),
    "pressure": (1e-2, 1e8),
    "moment": (1e-4, 1e9),
    "flexural_stiffness": (1e-4, 1e12),
    "axial_stiffness": (1e-2, 1e12),
    "unit_weight": (1.0, 3e5),
    "acceleration": (1e-3, 1e3),
    "angle": (0.0, 2.0 * math.pi),
}

#: Field names whose lengths are cross-section dimensions (a tube's diameter, a wall thickness).
SECTION_LENGTHS = {"D", "De", "Di", "d", "diameter", "t", "thickness", "b", "h", "width", "depth"}
_SECTION_RANGE = (1e-4, 2.0)
#: Moduli and strengths of materials [Pa].
MATERIAL_STRESSES = {"E", "G", "fu", "fy", "fu_cable", "f_u", "f_y", "ft", "fc"}
_MATERIAL_RANGE = (1e5, 1e12)


def plausible_range(dimension: str, field: str) -> tuple[float, float] | None:
    """Plausible SI magnitudes of a bare number given for ``field`` of ``dimension`` (None: any)."""
    if dimension == "length" and field in SECTION_LENGTHS:
        return _SECTION_RANGE
    if dimension == "stress" and field in MATERIAL_STRESSES:
        return _MATERIAL_RANGE
    return PLAUSIBLE.get(dimension)


def _fmt_si(value: float, dimension: str) -> str:
    unit = DIMENSIONS[dimension][1]
    text = f"{value:g} {unit}"
    if dimension == "angle":
        text += f" = {math.degrees(value):.4g} deg"
    return text


def _hint(value: float, dimension: str) -> str:
    if dimension == "angle":
        return f"; write '{value:g} deg' if degrees were meant"
    if dimension == "length" and abs(value) > 1:
        return f"; write '{value:g} mm' if millimetres were meant"
    return "; write the value with its unit if another unit was meant"


def implausible_bare_number(value: float, dimension: str, field: str) -> str | None:
    """The warning text for a bare number outside the plausible range of its quantity, or None."""
    bounds = plausible_range(dimension, field)
    if bounds is None or value == 0.0 or not math.isfinite(value):
        return None
    lo, hi = bounds
    if lo <= abs(value) <= hi:
        return None
    return (f"the bare number {value:g} is read as {_fmt_si(value, dimension)}, implausible for a "
            f"{dimension.replace('_', ' ')} here (expected {lo:g} to {hi:g} {DIMENSIONS[dimension][1]})"
            + _hint(value, dimension))
