"""Bare numbers implausible for their quantity give a warning naming the SI reading (issue 9):
spec/units.py plausible_range / implausible_bare_number, spec/loading.py plausibility_warnings."""

from __future__ import annotations

import glob
import json

import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from bendact_cli.spec.archgen import ArchgenSpec
from bendact_cli.spec.formfind import FormfindSpec
from bendact_cli.spec.loading import load_spec, plausibility_warnings, read_yaml, validate_data
from bendact_cli.spec.units import implausible_bare_number
from bendact_cli.spec.verify import VerifySpec
from tests.conftest import CONFIGS

MODELS = {"formfind": FormfindSpec, "verify": VerifySpec, "archgen": ArchgenSpec}
VERIFY = (CONFIGS / "verify_table24.yaml").read_text()
FORMFIND = (CONFIGS / "formfind_elastica.yaml").read_text()


# sweep specs hold no physical fields of their own (their base specs are checked as verify/archgen)
@pytest.mark.parametrize("path", sorted(p for p in glob.glob(str(CONFIGS / "*.yaml"))
                                        if p.rsplit("/", 1)[-1].split("_")[0] in MODELS))
def test_shipped_configs_give_no_warning(path):
    kind = path.rsplit("/", 1)[-1].split("_")[0]
    data, lines = read_yaml(path)
    spec = validate_data(data, MODELS[kind], lines)
    assert plausibility_warnings(spec, data, lines) == []


@pytest.mark.parametrize("text, old, new, key, si", [
    (VERIFY, "diameter: 10 mm", "diameter: 12", "cables.diameter", "12 m"),            # meant 12 mm
    (VERIFY, "diameter: 10 mm", "diameter: '10'", "cables.diameter", "10 m"),          # a bare string
    (VERIFY, "E: 110 GPa", "E: 110", "cables.E", "110 Pa"),                             # meant GPa
    (VERIFY, "T0: 11.678 kN", "T0: 1.0e+10", "activation.T0", "1e+10 N"),
    (VERIFY, "positions: [1 m, 2 m, 3 m]", "positions: [1 m, 20000, 3 m]", "deviators.positions[1]",
     "20000 m"),
    (FORMFIND, "E: 1.0e4 MPa", "E: 10000", "rods[0].section.E", "10000 Pa"),
    (FORMFIND, "frame: {tangent_angle: 30 deg}", "frame: {tangent_angle: 30}", "supports[0].frame.tangent_angle",
     "30 rad = 1719 deg"),
])
def test_implausible_bare_numbers_warn_with_key_line_and_si_reading(write_yaml, text, old, new, key, si):
    assert old in text
    path = write_yaml(text.replace(old, new))
    model = FormfindSpec if text is FORMFIND else VerifySpec
    data, lines = read_yaml(path)
    warnings = plausibility_warnings(validate_data(data, model, lines), data, lines)
    assert [w["key"] for w in warnings] == [key]
    w = warnings[0]
    assert w["line"] == next(i for i, ln in enumerate(path.read_text().splitlines(), 1) if new.split(":")[0].strip()
                             in ln and new.split(":")[-1].strip().split(",")[0].strip("[]'") in ln)
    assert f"read as {si}" in w["message"]


def test_values_with_units_and_plausible_bare_numbers_do_not_warn(write_yaml):
    for old, new in [("diameter: 10 mm", "diameter: 12 m"),       # a unit written: the user said so
                     ("diameter: 10 mm", "diameter: 0.012"),       # a plausible bare number
                     ("E: 110 GPa", "E: 1.1e+11")]:
        path = write_yaml(VERIFY.replace(old, new))
        data, lines = read_yaml(path)
        assert plausibility_warnings(validate_data(data, VerifySpec, lines), data, lines) == []


@pytest.mark.parametrize("value, dimension, field, warns", [
    (12.0, "length", "diameter", True), (0.012, "length", "diameter", False), (12.0, "length", "length", False),
    (3e4, "length", "start", True), (30.0, "stress", "E", True), (3e10, "stress", "E", False),
    (5e3, "stress", "sigma", False), (5e3, "stress", "E", True), (7.0, "angle", "angle", True), (-6.0, "angle", "angle", False),
    (0.0, "length", "diameter", False), (1e-12, "area", "A", True), (1e-4, "area", "A", False),
])
def test_plausible_ranges(value, dimension, field, warns):
    assert (implausible_bare_number(value, dimension, field) is not None) == warns


def test_cli_prints_the_warning_and_records_it_in_result_json(tmp_path):
    spec = tmp_path / "v.yaml"
    spec.write_text(VERIFY.replace("diameter: 10 mm", "diameter: 12"))
    res = CliRunner().invoke(app, ["verify", str(spec), "--out", str(tmp_path / "o"), "--no-figures", "-q"])
    assert res.exit_code in (0, 1), res.output  # a warning, not an error
    assert "warning: cables.diameter (line 13): the bare number 12 is read as 12 m" in res.output
    doc = json.loads((tmp_path / "o" / "result.json").read_text())
    assert [(w["key"], w["line"], w["value_si"], w["unit"]) for w in doc["warnings"]] == [
        ("cables.diameter", 13, 12.0, "m")]
    # a clean spec records no warnings
    res = CliRunner().invoke(app, ["verify", str(CONFIGS / "verify_table24.yaml"), "--out", str(tmp_path / "p"),
                                   "--no-figures", "-q"])
    assert "warning" not in res.output
    assert "warnings" not in json.loads((tmp_path / "p" / "result.json").read_text())
