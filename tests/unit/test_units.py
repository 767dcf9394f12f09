"""Unit conversion at the spec boundary (spec/units.py)."""

import math

import pytest
from hypothesis import given, strategies as st

from bendact_cli.spec.units import UnitError, parse_quantity

CASES = [
    ("30 GPa", "stress", 30e9),
    ("400 MPa", "stress", 400e6),
    ("23.72 kN m^2", "flexural_stiffness", 23720.0),
    ("23.72 kN*m^2", "flexural_stiffness", 23720.0),
    ("40 deg", "angle", 40 * math.pi / 180),
    ("0.5 rad", "angle", 0.5),
    ("5 kN/m^2", "pressure", 5000.0),
    ("5 kN/m2", "pressure", 5000.0),
    ("10 %", "dimensionless", 0.1),
    ("0.0208 cm^4", "second_moment", 0.0208e-8),
    ("1 cm2", "area", 1e-4),
    ("2 kN/m", "force_per_length", 2000.0),
    ("1e7 psi", "stress", 1e7 * 6894.757293168361),
    ("100 in", "length", 2.54),
    ("600 lb", "force", 600 * 4.4482216152605),
    ("1 kN m", "moment", 1000.0),
    ("50 mm", "length", 0.05),
    ("-2.5 deg", "angle", -2.5 * math.pi / 180),
]


@pytest.mark.parametrize("text, dimension, expected", CASES)
def test_unit_strings_convert_to_si(text, dimension, expected):
    assert parse_quantity(text, dimension) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize("value, dimension", [
    ("3 m", "angle"), ("40 deg", "length"), ("30 GPa", "force"), ("3 furlong", "length"),
    ("abc", "length"), (True, "length"), (None, "length"), ("1 kN/m/s", "force"),
    (float("nan"), "length"), ("5 kN/", "force"),
])
def test_wrong_units_are_rejected_with_a_message(value, dimension):
    with pytest.raises(UnitError) as info:
        parse_quantity(value, dimension)
    assert str(info.value)


@given(st.floats(min_value=-1e12, max_value=1e12, allow_nan=False).filter(lambda v: v == 0 or abs(v) >= 1e-30))
def test_plain_numbers_are_si(value):
    assert parse_quantity(value, "stress") == value


@pytest.mark.parametrize("value, dimension", [
    (1e308, "stress"), ("1.0e308", "stress"), ("1e25 Pa", "stress"), (-1e21, "force"), (10 ** 400, "length"),
    ("1e-40 m", "length"), (1e-35, "second_moment"), ("1e19 GPa", "stress"), (1e21, "dimensionless"),
])
def test_non_physical_magnitudes_are_refused_with_one_message(value, dimension):
    with pytest.raises(UnitError, match="not a physical|finite") as info:
        parse_quantity(value, dimension)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("value, dimension", [(0.0, "stress"), (1e-30, "length"), (1e20, "force"),
                                              (1e-300, "dimensionless"), ("2e-31", "dimensionless")])
def test_magnitudes_at_the_edges_are_accepted(value, dimension):
    assert parse_quantity(value, dimension) == float(value)


@given(st.floats(min_value=1e-6, max_value=1e6))
def test_unit_string_round_trip(value):
    assert parse_quantity(f"{value!r} kN", "force") == pytest.approx(value * 1e3, rel=1e-12)
