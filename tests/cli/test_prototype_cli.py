"""`bendact prototype` end to end: success, bad input (exit 2 naming the key), non-convergence (exit 3)."""

import csv
import json
from pathlib import Path

import numpy as np
import yaml
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from tests.conftest import config_with_changes

runner = CliRunner()
CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _spec(tmp_path, **changes):
    return config_with_changes(tmp_path, "prototype_ch7.yaml", **changes)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_ch7_config_runs_exit_0_and_writes_the_tables(tmp_path):
    out = tmp_path / "out"
    r = runner.invoke(app, ["prototype", str(CONFIGS / "prototype_ch7.yaml"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    for name in ("result.json", "stages.csv", "table32_activation.csv", "table33_struts.csv",
                 "table34_37_load_cases.csv", "checks.csv", "nodes_erected.csv", "cut_list.csv", "bill_of_materials.csv",
                 "joints.csv", "joint_angles.csv", "drawing.dxf", "fig81_erection_stages.png",
                 "fig96_131_rod_section_forces.png", "fig99_131_member_axial_forces.png",
                 "fig114_132_deflected_shapes.png"):
        assert (out / name).exists(), name
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "ok" and doc["failed_stage"] is None
    assert doc["stages_done"][:3] == ["a", "b_activation", "b"] and "torsional" in doc["stages_done"]
    assert abs(doc["summary"]["width_ends"]["value"] - 0.8) < 1e-4
    t32 = _rows(out / "table32_activation.csv")
    row = next(r_ for r_ in t32 if r_["stage"] == "e" and r_["quantity"] == "N")
    assert float(row["thesis"]) == -1.09 and float(row["ours"]) < 0
    stages = _rows(out / "stages.csv")
    assert {r_["stage"] for r_ in stages} >= {"a", "b", "c", "d", "e", "symmetric"}
    braces = [r_ for r_ in stages if r_["member"] == "braces" and r_["stage"] == "e"]
    assert len(braces) == 4 and {r_["node_a"] for r_ in braces} == {"rod_left.6", "rod_right.6", "rod_left.18",
                                                                     "rod_right.18"}
    # fabrication data: unstressed cut lengths (rods 4.90 m; tensioned cables cut shorter than installed)
    cut = _rows(out / "cut_list.csv")
    rods = [r_ for r_ in cut if r_["kind"] == "rod"]
    assert len(rods) == 2 and all(abs(float(r_["cut_length [m]"]) - 4.90) < 1e-9 for r_ in rods)
    for r_ in cut:
        if r_["kind"] == "cable" and float(r_["force [N]"]) > 1.0:
            assert float(r_["cut_length [m]"]) < float(r_["installed_length [m]"])
    # the independent cut lengths (installed / (1 + N/EA), the rods' Reissner-Simo strains) agree
    for r_ in cut:
        if r_["independent_cut_length [m]"]:
            assert abs(float(r_["independent_cut_length [m]"]) - float(r_["cut_length [m]"])) < 1e-9
        else:                                     # slack: the state bounds the cut length only
            assert r_["kind"] == "cable" and float(r_["force [N]"]) == 0.0
    assert doc["summary"]["cut_length_check_max_difference"]["value"] < 1e-12
    bom = _rows(out / "bill_of_materials.csv")
    members = [r_ for r_ in bom if r_["kind"] != "joint"]
    assert abs(sum(float(r_["mass [kg]"]) for r_ in members) * 9.81 - doc["summary"]["weight_members"]["value"]) < 1.0
    joints = {r_["member"]: r_ for r_ in bom if r_["kind"] == "joint"}
    assert int(joints["joints_rod_level"]["pieces"]) == 10 and int(joints["joints_cable_level"]["pieces"]) == 5
    assert abs(float(joints["joints_rod_level"]["mass [kg]"]) - 11.0) < 1e-9      # 1.1 kg each (default)
    assert abs(doc["summary"]["weight_joints"]["value"] - (11.0 + 2.75) * 9.81) < 1e-9
    assert len(_rows(out / "joints.csv")) == 15
    angles = _rows(out / "joint_angles.csv")
    mid = [r_ for r_ in angles if r_["node"] == "rod_left.12" and {r_["member_a"], r_["member_b"]} == {"rod_left",
                                                                                                   "strut_mid"}]
    assert len(mid) == 1 and abs(float(mid[0]["angle [deg]"]) - 90.0) < 1e-6
    # the drawing reads back: the rods' polylines through the erected nodes (nodes_erected.csv)
    import ezdxf

    dxf = ezdxf.readfile(out / "drawing.dxf")
    nodes = {r_["node"]: np.array([float(r_["x [m]"]), float(r_["y [m]"]), float(r_["z [m]"])])
             for r_ in _rows(out / "nodes_erected.csv")}
    rods = sorted(dxf.blocks["ELEVATION"].query("LWPOLYLINE"), key=lambda e: e.dxf.handle)
    pts = np.array([(q[0], q[1]) for q in rods[0].get_points("xy")])
    want = np.array([nodes[f"rod_left.{k}"][:2] for k in range(25)])
    assert np.abs(pts - want).max() < 1e-9
    labels = {e.dxf.text for e in dxf.blocks["PLAN"].query("TEXT")}
    n_diagonals = sum(1 for r_ in stages if r_["member"] == "diagonals" and r_["stage"] == "e")
    assert n_diagonals > 0
    assert {"rod_left", "deviators_right[1]", "braces[3]", f"diagonals[{n_diagonals - 1}]", "strut_mid[0]"} <= labels
    assert f"diagonals[{n_diagonals}]" not in labels
    checks = _rows(out / "checks.csv")
    assert all(r_["pass"] == "true" for r_ in checks)


def _bad(tmp_path, key, **changes):
    out = tmp_path / "out"
    r = runner.invoke(app, ["prototype", str(_spec(tmp_path, **changes)), "-o", str(out), "--no-figures"])
    assert r.exit_code == 2, r.output
    assert key in r.output and "Traceback" not in r.output
    assert len(r.output.strip().splitlines()) <= 3
    assert not out.exists()                       # nothing written
    return r.output


def test_width_the_virtual_cables_cannot_reach_exit_2(tmp_path):
    # after activation the quarter sections are ~0.7 m apart: 0.6 m would need pushing cables
    text = _bad(tmp_path, "widths.quarters", **{"widths.quarters": "0.6 m"})
    assert "push" in text


def test_member_referencing_a_missing_node_exit_2(tmp_path):
    _bad(tmp_path, "extra_members[0].nodes",
         extra_members=[{"name": "brace_x", "kind": "strut", "nodes": [["rod_left.3", "rod_right.99"]]}])


def test_loads_off_the_deck_exit_2(tmp_path):
    cases = yaml.safe_load((CONFIGS / "prototype_ch7.yaml").read_text())["load_cases"]
    cases[1]["pallets"] = [3, 4]                  # four pallets: 0..3
    _bad(tmp_path, "load_cases[1].pallets", load_cases=cases)


def test_unknown_key_and_wrong_unit_exit_2(tmp_path):
    _bad(tmp_path, "widths.middle", **{"widths.middle": "1 m"})
    _bad(tmp_path, "cables.area", **{"cables.area": "7 mm"})


def test_non_convergence_exit_3_writes_the_stages_done(tmp_path):
    out = tmp_path / "out"
    spec = _spec(tmp_path, solver={"max_iterations": 1, "min_step": 0.5})
    r = runner.invoke(app, ["prototype", str(spec), "-o", str(out), "--no-figures"])
    assert r.exit_code == 3, r.output
    assert "not converged" in r.output
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "not_converged" and doc["failed_stage"] is not None
    done = doc["stages_done"]
    assert "a" in done and doc["failed_stage"] not in done
    assert {r_["stage"] for r_ in _rows(out / "stages.csv")} == set(done)


def test_a_failing_check_exit_1(tmp_path):
    # fu = 300 MPa: fud = 100 MPa < the ~110-140 MPa the activation and the loads give
    out = tmp_path / "out"
    r = runner.invoke(app, ["prototype", str(_spec(tmp_path, **{"rod.material.fu": "300 MPa"})), "-o", str(out),
                            "--no-figures", "--no-drawing", "-q"])
    assert r.exit_code == 1, r.output
    assert not (out / "drawing.dxf").exists() and (out / "cut_list.csv").exists()     # --no-drawing
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "checks_failed"
    rows = _rows(out / "checks.csv")
    failed = [r_ for r_ in rows if r_["pass"] == "false"]
    assert failed and all(float(r_["rod_utilisation_fud"]) > 1.0 for r_ in failed)
    assert any(r_["pass"] == "true" for r_ in rows)          # stage a (unstressed) passes


def test_drawing_can_be_turned_off_and_joint_masses_set(tmp_path):
    out = tmp_path / "out"
    spec = _spec(tmp_path, fabrication={"drawing": False, "joint_mass": {"rod_level": "2 kg", "cable_level": "500 g"}})
    r = runner.invoke(app, ["prototype", str(spec), "-o", str(out), "--no-figures", "-q"])
    assert r.exit_code == 0, r.output
    assert not (out / "drawing.dxf").exists() and (out / "joint_angles.csv").exists()
    bom = {r_["member"]: r_ for r_ in _rows(out / "bill_of_materials.csv")}
    assert abs(float(bom["joints_rod_level"]["mass [kg]"]) - 20.0) < 1e-9
    assert abs(float(bom["joints_cable_level"]["mass [kg]"]) - 2.5) < 1e-9


def test_bad_fabrication_options_exit_2(tmp_path):
    _bad(tmp_path, "fabrication.joint_mass.rod_level", fabrication={"joint_mass": {"rod_level": "-1 kg"}})
    _bad(tmp_path, "fabrication.drawings", fabrication={"drawings": True})
