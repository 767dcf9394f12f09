"""Spec loading: errors name the key path and the YAML line (spec/loading.py)."""

from typing import Literal

import pytest

from bendact_cli.errors import SpecError
from bendact_cli.spec.common import SpecModel
from bendact_cli.spec.loading import format_key, load_spec
from bendact_cli.spec.units import Angle, PositiveLength, Stress


class Section(SpecModel):
    E: Stress
    D: PositiveLength


class Rod(SpecModel):
    n_elements: int
    section: Section


class Spec(SpecModel):
    kind: Literal["demo"]
    rods: list[Rod]
    angle: Angle = 0.0


GOOD = "kind: demo\nrods:\n  - n_elements: 4\n    section: {E: 30 GPa, D: 5 cm}\nangle: 30 deg\n"


def load_text(write_yaml, text):
    return load_spec(write_yaml(text), Spec)


def test_valid_spec_converts_units(write_yaml):
    spec = load_text(write_yaml, GOOD)
    assert spec.rods[0].section.E == 30e9
    assert spec.rods[0].section.D == pytest.approx(0.05)
    assert spec.angle == pytest.approx(0.5235987755982988)


@pytest.mark.parametrize("text, key, line, words", [
    ("kind: demo\nrods:\n  - n_elements: 4\n    section: {E: 30 GPa, D: 5 cm, G: 3}\n",
     "rods[0].section.G", 4, "allowed keys: D, E"),
    ("kind: demo\nrods:\n  - n_elements: 4\n    section:\n      E: 30 m\n      D: 5 cm\n",
     "rods[0].section.E", 5, "expected a stress"),
    ("kind: demo\nrods:\n  - n_elements: 4\n    section:\n      E: 30 GPa\n      D: -5 cm\n",
     "rods[0].section.D", 6, "greater than 0"),
    ("kind: demo\n", "rods", 1, "missing"),
    ("kind: other\nrods: []\n", "kind", 1, "'demo'"),
])
def test_errors_name_key_and_line(write_yaml, text, key, line, words):
    with pytest.raises(SpecError) as info:
        load_text(write_yaml, text)
    err = info.value
    assert err.key == key
    assert err.line == line
    assert words in err.one_line()
    assert "\n" not in err.one_line()


def test_duplicate_keys_are_rejected(write_yaml):
    with pytest.raises(SpecError, match="duplicate key 'kind'"):
        load_text(write_yaml, "kind: demo\nkind: demo\nrods: []\n")


def test_yaml_syntax_error_has_line(write_yaml):
    with pytest.raises(SpecError) as info:
        load_text(write_yaml, "kind: [demo\n")
    assert info.value.line is not None


def test_missing_and_empty_files(tmp_path, write_yaml):
    with pytest.raises(SpecError, match="not found"):
        load_spec(tmp_path / "nope.yaml", Spec)
    with pytest.raises(SpecError, match="empty"):
        load_spec(write_yaml(""), Spec)
    with pytest.raises(SpecError, match="mapping"):
        load_spec(write_yaml("- 1\n- 2\n"), Spec)


def test_format_key():
    assert format_key(("rods", 0, "section", "E")) == "rods[0].section.E"
    assert format_key(()) == ""
