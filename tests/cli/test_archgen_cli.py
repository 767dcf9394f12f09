"""``bendact archgen`` end to end: success on every shipped config, and each exit code."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted((ROOT / "configs").glob("archgen_*.yaml"))

BASE = """kind: archgen
method: direct
n_sections: 5
theta_inflexion0: 40 deg
phi: [-15 deg, -7.5 deg, -7.5 deg, -15 deg]
alpha: [-70 deg, -95 deg, 275 deg, -60 deg]
theta_prev: [30 deg, 10 deg, -2.5 deg, -15 deg]
output: {points_per_segment: 11, figures: false}
"""


def _run(tmp_path, text, name="spec.yaml"):
    spec = tmp_path / name
    spec.write_text(text)
    out = tmp_path / "out"
    result = runner.invoke(app, ["archgen", str(spec), "--out", str(out)])
    return result, out


def _read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=object)


def test_shipped_configs_cover_the_thesis_examples():
    names = {p.stem for p in CONFIGS}
    assert {f"archgen_table{t}" for t in (12, 13, 16, 19, 20, 21)} <= names


@pytest.mark.parametrize("config", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_config_runs_and_writes_all_outputs(tmp_path, config):
    out = tmp_path / config.stem
    result = runner.invoke(app, ["archgen", str(config), "--out", str(out)])
    assert result.exit_code == 0, result.output
    files = {p.name for p in out.iterdir()}
    assert {"design.json", "rod.csv", "cables.csv", "deviators.csv", "result.json"} <= files
    assert {"fig31_force_polygon.png", "fig28_elastica_family.png"} <= files
    assert any(f.startswith("fig3") and f.endswith("_elevation.png") for f in files)
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "ok" and doc["command"] == "archgen"
    assert doc["summary"]["span"]["unit"] == "m"


def test_outputs_content_and_units(tmp_path):
    result, out = _run(tmp_path, BASE + "scale: {critical_length: 4 m, EI: 23.72 kN m^2}\n")
    assert result.exit_code == 0, result.output
    header, rows = _read_csv(out / "rod.csv")
    assert header == ["section", "s [m]", "x [m]", "y [m]", "theta [rad]", "kappa [1/m]", "N [N]", "V [N]",
                      "M [N m]", "omega [-]"]
    assert len(rows) == 5 * 11
    header, rows = _read_csv(out / "deviators.csv")
    assert "force [N]" in header and "length [m]" in header and len(rows) == 4
    design = json.loads((out / "design.json").read_text())
    assert design["format"] == "bendact-archgen-design" and design["format_version"] == 1
    assert design["variables"]["lc0"]["value"] == pytest.approx(4.0)
    assert design["variables"]["EI"]["value"][0] == pytest.approx(23.72e3)
    assert design["variables"]["T_over_T0"]["value"][1] == pytest.approx(0.9430, abs=1e-3)   # Table 12
    assert design["variables"]["phi"]["status"] == ["prescribed"] * 4
    assert design["variables"]["k"]["status"][1] == "computed"
    assert len(design["joints"]) == 4 and len(design["sections"]) == 5
    span = design["geometry"]["span"]
    assert design["rod_nodes"][0][-1] == pytest.approx(span)
    for j in design["joints"]:
        assert np.hypot(*np.subtract(j["cable_node"], j["rod_node"])) == pytest.approx(j["deviator_length"])


@pytest.mark.parametrize("text,key", [
    (BASE.replace("theta_prev: [30 deg", "theta_prev: [45 deg"), "theta_prev[0]"),            # no real elastica
    (BASE.replace("alpha: [-70 deg", "alpha: [-165 deg"), "alpha[0]"),                        # sin(beta) = 0
    (BASE + "EI: -1\n", "EI"),                                                                 # EI <= 0
    (BASE + "T0: -2\n", "T0"),                                                                 # T0 <= 0
    (BASE.replace("n_sections: 5", "n_sections: 1"), "n_sections"),                           # n < 2
    (BASE.replace("phi: [-15 deg, ", "phi: ["), "phi"),                                        # wrong count
    (BASE.replace("theta_inflexion0: 40 deg", "theta_inflexion0: 40 m"), "theta_inflexion0"),  # unit
    (BASE + "colour: red\n", "colour"),                                                        # unknown key
    (BASE.replace("method: direct", "method: constrained") + "constraints: [equal_section_lengths]\n",
     "equal_section_lengths"),                                                                 # over-determined
    (BASE.replace("theta_prev: [30 deg", "theta_prev: [unknown"), "theta_prev[0]]"),           # under-determined
    # angles outside their physical ranges (README "Angle ranges")
    (BASE.replace("theta_prev: [30 deg, 10 deg", "theta_prev: [30 deg, 370 deg"), "theta_prev[1]"),
    (BASE.replace("phi: [-15 deg, -7.5 deg, -7.5 deg", "phi: [-15 deg, -7.5 deg, -367.5 deg"), "phi[2]"),
    (BASE.replace("alpha: [-70 deg", "alpha: [650 deg"), "alpha[0]"),
    (BASE.replace("theta_inflexion0: 40 deg", "theta_inflexion0: -40 deg"), "theta_inflexion0"),
    (BASE.replace("method: direct", "method: constrained").replace("theta_prev: [30 deg", "theta_prev: [{guess: 200 deg}")
     + "constraints: [{rise_to_span: 0.1}]\n", "theta_prev[0]"),
    (BASE.replace("method: direct", "method: constrained")
     .replace("theta_prev: [30 deg", "theta_prev: [{bracket: [20 deg, 190 deg]}") + "constraints: [{rise_to_span: 0.1}]\n",
     "theta_prev[0]"),
])
def test_bad_input_exits_2_names_the_key_and_writes_nothing(tmp_path, text, key):
    result, out = _run(tmp_path, text)
    assert result.exit_code == 2, result.output
    assert key in result.output
    assert "Traceback" not in result.output
    assert not out.exists()


def test_no_root_in_bracket_exits_2(tmp_path):
    text = """kind: archgen
method: constrained
symmetric: true
n_sections: 4
theta_inflexion0: 40 deg
phi: [-15 deg, -7.5 deg]
alpha: [105 deg]
theta_prev: [{bracket: [20 deg, 30 deg]}]
constraints: [equal_stiffness, equal_section_lengths]
"""
    result, out = _run(tmp_path, text)
    assert result.exit_code == 2, result.output
    assert "no root" in result.output and "theta_prev[0]" in result.output
    assert not out.exists()


def test_root_finder_failure_exits_3_with_result_json_only(tmp_path):
    text = """kind: archgen
method: constrained
symmetric: true
n_sections: 4
theta_inflexion0: 40 deg
phi: [-15 deg, -7.5 deg]
alpha: [105 deg]
theta_prev: [unknown]
constraints: [equal_stiffness, {rise_to_span: 3}]
"""
    result, out = _run(tmp_path, text)
    assert result.exit_code == 3, result.output
    assert "root finding" in result.output
    assert {p.name for p in out.iterdir()} == {"result.json"}
    assert json.loads((out / "result.json").read_text())["status"] == "not_converged"


def test_spec_file_missing_exits_2(tmp_path):
    result = runner.invoke(app, ["archgen", str(tmp_path / "nope.yaml")])
    assert result.exit_code == 2


# Issue 9: designs whose drawn geometry cannot exist exit 2 with one line naming the entity.
# (a) a wrapped section crossing its cable, (b) phi_1 of the wrong sign reversing two cable
# segments, (c) cable segment 1 running backwards (1.9 T0 unbalanced at its nodes).
@pytest.mark.parametrize("old,new,entity,what", [
    ("theta_prev: [30 deg, 10 deg", "theta_prev: [30 deg, -30 deg", "section[2]", "crosses cable segment 2"),
    ("phi: [-15 deg,", "phi: [57.5 deg,", "cable[1]", "runs backwards"),
    ("theta_prev: [30 deg,", "theta_prev: [27.5 deg,", "cable[1]", "1.89 T0 unbalanced"),
], ids=["a_wrapped_section_crosses_cable", "b_two_cables_reversed", "c_cable_runs_backwards"])
def test_impossible_geometry_exits_2_names_the_entity_and_writes_nothing(tmp_path, old, new, entity, what):
    assert old in BASE
    result, out = _run(tmp_path, BASE.replace(old, new))
    assert result.exit_code == 2, result.output
    errors = [line for line in result.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and len(result.output.strip().splitlines()) == 1, result.output
    assert errors[0].startswith(f"error: {entity}: impossible geometry") and what in errors[0]
    assert "Traceback" not in result.output
    assert not out.exists()


def test_constrained_root_with_impossible_geometry_exits_2(tmp_path):
    """rise/span 0.08 is reached only by a root (EI1 ~ 0.011) whose cable segment 1 runs backwards."""
    text = """kind: archgen
method: constrained
symmetric: true
n_sections: 5
theta_inflexion0: 40 deg
phi: [-15 deg, -7.5 deg]
alpha: [-60 deg, -80 deg]
EI: [0.10132118364233778, unknown, 0.5]
constraints: [perpendicular_deviators, {rise_to_span: 0.08}]
output: {figures: false}
"""
    result, out = _run(tmp_path, text)
    assert result.exit_code == 2, result.output
    assert "cable[1]: every root found" in result.output and "runs backwards" in result.output
    assert not out.exists()
    result, out = _run(tmp_path, text.replace("0.08", "0.075"))
    assert result.exit_code == 0, result.output
    assert "warning" not in result.output
    doc = json.loads((out / "design.json").read_text())
    assert doc["warnings"] == [] and json.loads((out / "result.json").read_text())["warnings"] == []


TABLE19 = (ROOT / "configs" / "archgen_table19.yaml").read_text()


def test_reported_out_of_range_root_exits_2_naming_the_unknown(tmp_path):
    """Table 19 with rise/span 0.12 from the guess theta^0_1 = -20 deg: the only root found was
    -1816.27 deg (= 343.73 deg, a rod kinking by 30 deg at two joints), written before the fix; now
    exit 2 naming theta_prev[0], nothing written.  From 30 deg the root in range (32.545 deg) is written."""
    old_unknown = "theta_prev: [{guess: 30 deg, bracket: [20 deg, 39.9 deg]}]"
    old_cons = "constraints: [equal_stiffness, equal_section_lengths]"
    assert old_unknown in TABLE19 and old_cons in TABLE19
    text = (TABLE19.replace(old_unknown, "theta_prev: [{guess: -20 deg}]")
            .replace(old_cons, "constraints: [equal_stiffness, {rise_to_span: 0.12}]")
            + "output: {figures: false}\n").replace("output:\n  elevation_figure: fig35_elevation.png\n", "")
    result, out = _run(tmp_path, text)
    assert result.exit_code == 2, result.output
    line = result.output.strip()
    assert line.startswith("error: theta_prev[0]") and "outside its physical range (-180, 180) deg" in line
    assert len(line.splitlines()) == 1 and not out.exists()
    result, out = _run(tmp_path, text.replace("guess: -20 deg", "guess: 30 deg"))
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "design.json").read_text())
    theta = doc["variables"]["theta_prev"]["value"]
    assert np.degrees(theta[0]) == pytest.approx(32.5449, abs=1e-4)
    assert all(-np.pi < t < np.pi for t in theta + doc["variables"]["theta_next"]["value"] + doc["variables"]["phi"]["value"])
