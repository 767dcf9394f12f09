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


# --------------------------------------------------------------------------- hostile input (issue 10)
import time  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Optional, Union  # noqa: E402

from pydantic import model_validator  # noqa: E402

from bendact_cli.spec.loading import line_of, parse_key, read_yaml  # noqa: E402

BOMB = "a: &a [x, x, x, x, x, x, x, x, x]\n" + "".join(
    f"{c}: &{c} [{', '.join([f'*{p}'] * 9)}]\n" for p, c in zip("abcdefgh", "bcdefghi"))


@pytest.mark.parametrize("text, words", [
    (BOMB, "once its aliases are expanded"),                                            # 9^9 values from 600 bytes
    ("a: " + "[" * 3000 + "]" * 3000 + "\n", "nested more than 50"),
    ("a: " + "{b: " * 60 + "1" + "}" * 60 + "\n", "nested more than 50"),
    ("a: &a [*a]\n", "recursive"),
    ("a: &a\n  b: *a\n", "recursive"),
    ("? [1, 2]\n: x\n", "plain value"),
])
def test_hostile_yaml_is_refused_before_expansion(write_yaml, text, words):
    t0 = time.process_time()
    with pytest.raises(SpecError, match=words):
        read_yaml(write_yaml(text))
    # not a speed assertion: an expansion of 9^9 values would not end at all (guards the harness)
    assert time.process_time() - t0 < 60


def test_a_moderate_use_of_aliases_is_fine(write_yaml):
    data, _ = read_yaml(write_yaml("a: &a [1, 2, 3]\nb: [*a, *a, *a]\n"))
    assert data["b"] == [[1, 2, 3]] * 3


@pytest.mark.parametrize("path, words", [("/dev/zero", "not a regular file"), ("/dev/urandom", "not a regular file"),
                                         ("/", "is a folder")])
def test_devices_and_folders_are_not_read(path, words):
    if not Path(path).exists():
        pytest.skip(f"no {path}")
    with pytest.raises(SpecError, match=words):
        read_yaml(path)


def test_large_and_binary_specs_are_refused(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("kind: demo\n" + "# x\n" * 300_000)
    with pytest.raises(SpecError, match="more than the limit of 1 MB"):
        read_yaml(big)
    many = tmp_path / "many.yaml"
    many.write_text("kind: demo\nvalues: [" + ", ".join(["1.5"] * 60_000) + "]\n")  # 300 kB
    with pytest.raises(SpecError, match="more than the limit of 50,000"):
        read_yaml(many)
    binary = tmp_path / "bin.yaml"
    binary.write_bytes(bytes(range(256)))
    with pytest.raises(SpecError, match="binary"):
        read_yaml(binary)
    latin = tmp_path / "latin.yaml"
    latin.write_bytes("kind: caf\xe9\n".encode("latin-1"))
    with pytest.raises(SpecError, match="not UTF-8"):
        read_yaml(latin)


def test_merge_keys_are_accepted_and_mapped_to_lines(write_yaml):
    text = ("kind: demo\nrods:\n  - n_elements: 4\n    section: &gfrp {E: 25 GPa, D: 5 cm}\n"
            "  - n_elements: 6\n    section:\n      <<: *gfrp\n      E: 26 GPa\n")
    spec = load_text(write_yaml, text)
    assert spec.rods[1].section.E == 26e9 and spec.rods[1].section.D == pytest.approx(0.05)
    _, lines = read_yaml(write_yaml(text))
    assert lines[("rods", 1, "section", "E")] == 8       # its own key
    assert lines[("rods", 1, "section", "D")] == 4       # merged: the line of its definition
    bad = text.replace("      E: 26 GPa\n", "      E: 26 m\n")
    with pytest.raises(SpecError) as info:
        load_text(write_yaml, bad)
    assert (info.value.key, info.value.line) == ("rods[1].section.E", 8)


def test_duplicate_keys_name_their_path(write_yaml):
    with pytest.raises(SpecError) as info:
        load_text(write_yaml, "kind: demo\nrods:\n  - n_elements: 4\n    n_elements: 5\n    section: {E: 1, D: 1}\n")
    assert (info.value.key, info.value.line) == ("rods[0].n_elements", 4)


class Frame(SpecModel):
    angle: Angle


class Holder(SpecModel):
    tangent_angle: Optional[Union[Frame, Angle]] = None
    stiffness: Optional[Union[Stress, list[Stress]]] = None
    a: Optional[int] = None
    b: Optional[int] = None

    @model_validator(mode="after")
    def _pair(self):
        if self.a is not None and self.b is not None and self.b < self.a:
            raise ValueError("b: must not be smaller than a")
        return self


@pytest.mark.parametrize("text, key, words", [
    ("tangent_angle: 3 m\n", "tangent_angle", "'3 m' is a length, expected an angle"),
    ("tangent_angle: {angle: 3 m}\n", "tangent_angle.angle", "'3 m' is a length"),
    ("tangent_angle: {angel: 3 deg}\n", "tangent_angle.angel|tangent_angle.angle", "key"),
    ("stiffness: soft\n", "stiffness", "cannot read 'soft' as a stress"),
    ("stiffness: [1 GPa, soft]\n", "stiffness[1]", "cannot read 'soft'"),
    ("a: 3\nb: 2\n", "b", "must not be smaller than a"),
])
def test_union_branches_and_model_checks_report_the_key_as_written(write_yaml, text, key, words):
    with pytest.raises(SpecError) as info:
        load_spec(write_yaml(text), Holder)
    err = info.value
    assert err.key in key.split("|"), err.one_line()
    assert words in err.message
    assert "function-" not in err.one_line() and "[" not in (err.key or "").replace(f"[{1}]", "")
    assert err.line is not None


def test_keys_of_later_checks_find_their_line(write_yaml):
    path = write_yaml(GOOD)
    load_text(lambda t: path, GOOD)
    assert parse_key("rods[0].section.E") == ("rods", 0, "section", "E")
    assert line_of("rods[0].section.E") == 4
    assert line_of("rods[0].section.nothing") == 4     # deepest given part
    assert line_of("nothing.here") is None
