"""End-to-end tests of ``bendact formfind`` through typer's CliRunner: success, exit 2 for bad
specs (nothing written), exit 3 for non-convergence (history written)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from bendact_cli.cli.app import app

CONFIGS = Path(__file__).resolve().parents[2] / "configs"
runner = CliRunner()

#: Simo & Vu-Quoc (1986), 8 elements: tip of the Bathe-Bolourchi bend under 600 lb [in]
BATHE_TIP_IN = (15.79, 47.23, 53.37)
#: the issue's tolerance on each tip coordinate [in]
BATHE_TIP_TOL_IN = 0.3


def invoke(*args):
    return runner.invoke(app, list(args), catch_exceptions=False)


def write_spec(tmp_path: Path, data: dict, name: str = "spec.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def bathe() -> dict:
    return yaml.safe_load((CONFIGS / "formfind_bathe_bolourchi.yaml").read_text())


def read_csv(path: Path) -> list[dict]:
    with open(path, newline="") as handle:
        return list(csv.DictReader(handle))


def test_bathe_bolourchi_newton_succeeds_and_writes_every_output(tmp_path):
    """Sec. 3.6.2, Table 3: Newton, 8 elements, 300/450/600 lb: tip within 0.3 in of (15.79, 47.23, 53.37)."""
    out = tmp_path / "out"
    result = invoke("formfind", str(CONFIGS / "formfind_bathe_bolourchi.yaml"), "--out", str(out))
    assert result.exit_code == 0, result.output
    for name in ("nodes.csv", "elements.csv", "history.csv", "result.json", "fig16_geometry.png",
                 "fig17_curvature.png", "fig22_coordinates.png", "fig24_shear_strains.png",
                 "fig18_length_history.png"):
        assert (out / name).is_file(), name
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "ok" and doc["summary"]["converged"] is True
    tip = [v / 0.0254 for v in doc["summary"]["end_node_position"]["value"]]
    assert tip == pytest.approx(BATHE_TIP_IN, abs=BATHE_TIP_TOL_IN)
    nodes = read_csv(out / "nodes.csv")
    assert len(nodes) == 9 and "x [m]" in nodes[0] and "a1x [-]" in nodes[0]
    elements = read_csv(out / "elements.csv")
    assert len(elements) == 8 and {"K2 [1/m]", "M2 [N m]", "V3 [N]", "Gamma1 [-]"} <= set(elements[0])
    history = read_csv(out / "history.csv")
    assert float(history[-1]["load_factor"]) == 1.0


def test_default_output_folder_is_outputs_formfind_stem(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    spec = write_spec(tmp_path, bathe(), "bend.yaml")
    result = invoke("formfind", str(spec), "--no-figures", "--quiet")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "outputs" / "formfind" / "bend" / "result.json").is_file()
    assert not list((tmp_path / "outputs" / "formfind" / "bend").glob("*.png"))


@pytest.mark.parametrize("change,fragment", [
    (lambda d: d["rods"][0].update(n_elemnts=8), "unknown key"),
    (lambda d: d["rods"][0]["section"].update(E="1e7 lb"), "rods[0].section.E"),
    (lambda d: d["rods"][0]["section"].update(I2="-0.08 in^4"), "greater than 0"),
    (lambda d: d["solver"]["newton"].update(tolerance=1e-8), "solver.newton.tolerance"),
    (lambda d: d["supports"][0].update(at="arm.start"), "unknown rod 'arm'"),
    (lambda d: d["supports"][0].update(frame={"matrix": [[1, 0, 0], [0, 1, 0], [0, 0, 2]]}), "not a rotation"),
    (lambda d: d["rods"][0].update(length="0 m"), "rods[0].length"),
], ids=["unknown-key", "bad-unit", "negative-stiffness", "unknown-solver-option", "bad-reference",
        "frame-not-rotation", "zero-length"])
def test_bad_spec_exits_2_and_writes_nothing(tmp_path, change, fragment):
    data = bathe()
    change(data)
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out))
    assert result.exit_code == 2
    assert fragment in result.output
    assert "Traceback" not in result.output
    assert len(result.output.strip().splitlines()) == 1
    assert not out.exists()


def test_rigid_body_motion_exits_2(tmp_path):
    data = bathe()
    data["supports"][0]["rotation"] = "free"
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out))
    assert result.exit_code == 2
    assert "rigid-body motion" in result.output
    assert not out.exists()


def test_missing_spec_file_exits_2(tmp_path):
    result = invoke("formfind", str(tmp_path / "nope.yaml"))
    assert result.exit_code == 2 and "not found" in result.output


def test_newton_iteration_limit_exits_3_with_history(tmp_path):
    data = bathe()
    data["solver"]["newton"].update(max_iterations=1, adaptive=False)
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out))
    assert result.exit_code == 3
    assert "did not converge" in result.output and "last residual" in result.output
    assert (out / "history.csv").is_file()
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "not_converged" and doc["summary"]["converged"] is False


@pytest.mark.parametrize("mass", ["stiffness", pytest.param("lumped", marks=pytest.mark.slow)])
def test_dr_mass_kinds_reach_the_same_elastica(tmp_path, mass):
    """The thesis's 3.6.1 elastica (straight start) by DR with either mass kind, through the CLI."""
    data = yaml.safe_load((CONFIGS / "formfind_elastica.yaml").read_text())
    data["solver"]["dr"]["mass"] = mass
    if mass == "stiffness":
        del data["solver"]["dr"]["beta"]
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out), "--no-figures")
    assert result.exit_code == 0, result.output
    doc = json.loads((out / "result.json").read_text())
    assert doc["summary"]["midspan_height_error_pct"]["value"] == pytest.approx(0.611, abs=0.002)


def test_dr_step_limit_exits_3_with_history_so_far(tmp_path):
    data = yaml.safe_load((CONFIGS / "formfind_elastica.yaml").read_text())
    data["solver"]["dr"]["max_steps"] = 7
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out))
    assert result.exit_code == 3
    assert "7 steps" in result.output and "last residual" in result.output
    history = read_csv(out / "history.csv")
    assert 1 <= len(history) <= 8
    assert "kinetic_translational [J]" in history[0]


def test_nodes_csv_of_a_run_is_a_valid_initial_geometry(tmp_path):
    """Chaining: the nodes.csv (positions and frames) of a run starts the next one; restarted from
    its own equilibrium Newton needs at most one iteration and stays put."""
    first = tmp_path / "first"
    assert invoke("formfind", str(CONFIGS / "formfind_elastica_newton.yaml"), "--out", str(first),
                  "--no-figures", "-q").exit_code == 0
    data = yaml.safe_load((CONFIGS / "formfind_elastica_newton.yaml").read_text())
    data["rods"][0]["geometry"] = {"nodes_csv": {"path": "first/nodes.csv"}}
    second = tmp_path / "second"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(second), "--no-figures", "-q")
    assert result.exit_code == 0, result.output
    a = json.loads((first / "result.json").read_text())["summary"]
    b = json.loads((second / "result.json").read_text())["summary"]
    assert b["iterations"]["value"] <= 1
    assert b["mid_node_position"]["value"] == pytest.approx(a["mid_node_position"]["value"], abs=1e-9)
    # a nodes.csv with another number of nodes is a bad input
    data["rods"][0]["n_elements"] = 12
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(tmp_path / "third"))
    assert result.exit_code == 2 and "has 11 nodes" in result.output
    assert not (tmp_path / "third").exists()


def test_dr_run_writes_the_dr_figures(tmp_path):
    """A short DR run (the 3.6.1 elastica on 6 elements from the L0 arc): exit 0, the DR figures
    (kinetic energies, shapes at several steps) and a history whose kinetic energy vanishes."""
    data = yaml.safe_load((CONFIGS / "formfind_elastica_newton.yaml").read_text())
    data["rods"][0]["n_elements"] = 6
    data["solver"] = {"method": "dr", "dr": {"max_steps": 20000}}
    out = tmp_path / "out"
    result = invoke("formfind", str(write_spec(tmp_path, data)), "--out", str(out), "-q")
    assert result.exit_code == 0, result.output
    for name in ("fig19_shapes.png", "fig21_kinetic_energy.png", "fig18_length_history.png"):
        assert (out / name).is_file(), name
    history = read_csv(out / "history.csv")
    peak = max(float(r["kinetic_translational [J]"]) for r in history)
    assert float(history[-1]["kinetic_translational [J]"]) < 1e-9 * peak
