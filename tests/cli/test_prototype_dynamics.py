"""`bendact prototype` with `dynamics` and `buckling` (issue #15): modes of the erected footbridge (3D),
comfort and αcr rows in dynamics_checks.csv that decide the exit code, frequencies in result.json."""

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from tests.conftest import config_with_changes

runner = CliRunner()


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_modes_comfort_and_buckling_of_the_footbridge(tmp_path):
    spec = config_with_changes(tmp_path, "prototype_ch7.yaml",
                               dynamics={"modes": 12, "deck_mass": "20 kg/m", "damping_ratio": 0.015},
                               buckling=True)
    out = tmp_path / "out"
    r = runner.invoke(app, ["prototype", str(spec), "-o", str(out), "--no-figures", "-q"])
    assert r.exit_code in (0, 1), r.output
    modes = _rows(out / "modes.csv")
    f = np.array([float(m["frequency [Hz]"]) for m in modes])
    assert len(f) == 12 and np.all(np.diff(f) > 0)
    labels = [m["label"] for m in modes]
    assert "lateral" in labels and "vertical" in labels            # a 3D bridge: both families appear
    doc = json.loads((out / "result.json").read_text())
    np.testing.assert_allclose(doc["summary"]["frequencies"]["value"], f, rtol=1e-9)
    checks = _rows(out / "dynamics_checks.csv")
    names = [c["check"] for c in checks]
    assert {"buckling_alpha_cr:symmetric", "buckling_alpha_cr:pallets"} <= set(names)
    alpha = {c["check"].split(":")[1]: float(c["value"]) for c in checks if c["check"].startswith("buckling")}
    for case, a in alpha.items():
        assert doc["summary"]["alpha_cr"][case]["value"] == pytest.approx(a, rel=1e-9)
    # the symmetric sandbag case (pallets + bags) is closer to buckling than the pallets alone
    assert alpha["symmetric"] < alpha["pallets"]
    all_pass = all(c["pass"] == "true" for c in checks)
    assert (r.exit_code == 0) == (all_pass and doc["status"] == "ok")


def test_bad_damping_ratio_exit_2(tmp_path):
    spec = config_with_changes(tmp_path, "prototype_ch7.yaml", dynamics={"damping_ratio": 0.0})
    r = runner.invoke(app, ["prototype", str(spec), "-o", str(tmp_path / "out")])
    assert r.exit_code == 2 and "dynamics.damping_ratio" in r.output


def test_cable_loss_from_the_symmetric_case(tmp_path):
    """Losing a deck diagonal is survived (DAF of the linear response near 2, stable nonlinear static
    equilibrium with the pull x 2); losing an outer arch cable is not (the damaged arch is unstable: its
    deviator pivots): the equilibrium check fails and the exit code is 1."""
    # the previous default layout (deck X cables, quarter braces only, stress-free links at c): the shipped
    # one's deck braces carry the loss of any cable (test_shipped_layout_survives_the_loss_of_any_cable)
    spec = config_with_changes(tmp_path, "prototype_ch7.yaml", diagonals="both",
                               layout={"braces": "quarters", "links_stage": "c", "link_length": "stress_free"},
                               cable_loss={"case": "symmetric", "cables": ["diagonals[9]", "cables_left[0]"],
                                           "damping_ratio": 0.015})
    out = tmp_path / "out"
    r = runner.invoke(app, ["prototype", str(spec), "-o", str(out), "--no-figures", "-q"])
    assert r.exit_code == 1, r.output
    rows = {row["cable"]: row for row in _rows(out / "cable_loss.csv")}
    d, c = rows["diagonals[9]"], rows["cables_left[0]"]
    assert d["amplified_equilibrium"] == "true" and c["amplified_equilibrium"] == "false"
    assert 1.5 < float(d["linear_daf [-]"]) <= 2.0
    assert float(d["amplified_displacement [m]"]) > float(d["static_displacement [m]"]) > 0
    checks = {row["check"]: row for row in _rows(out / "dynamics_checks.csv")}
    assert checks["cable_loss_equilibrium:diagonals[9]"]["pass"] == "true"
    assert checks["cable_loss_equilibrium:cables_left[0]"]["pass"] == "false"
    assert json.loads((out / "result.json").read_text())["status"] == "checks_failed"


def test_shipped_layout_keeps_equilibrium_and_reports_the_failing_members(tmp_path):
    """With the deck braces of the shipped layout, each main cable and each diagonal lost from the symmetric
    case leaves a stable equilibrium under twice the released pull; but losing an outer arch cable buckles
    braces (compression beyond N_b,Rd) and slackens cables that carried tension, and losing an outer-bay
    diagonal slackens another: those fail (exit 1). The inner arch cables and the inner diagonals are lost
    with no member failing; their linear response stays valid (every other cable taut) and its member report at
    the peak is given. Left and right mirror each other."""
    spec = config_with_changes(tmp_path, "prototype_ch7.yaml", cable_loss={"case": "symmetric", "cables": ["each"]})
    out = tmp_path / "out"
    r = runner.invoke(app, ["prototype", str(spec), "-o", str(out), "--no-figures", "-q"])
    assert r.exit_code == 1, r.output
    rows = {row["cable"]: row for row in _rows(out / "cable_loss.csv")}
    assert set(rows) >= {"cables_left[0]", "cables_right[3]", "diagonals[7]"}
    assert all(row["amplified_equilibrium"] == "true" for row in rows.values())
    dafs = [float(row["linear_daf [-]"]) for row in rows.values() if row["linear_daf [-]"]]
    assert dafs and all(1.0 < d <= 2.0 for d in dafs)  # a sudden release at most doubles the static response
    outer = rows["cables_left[0]"]
    assert outer["survives"] == "false" and "(buckling)" in outer["failing"] and "(slack)" in outer["failing"]
    assert float(outer["strut_utilisation [-]"]) > 1.0 and f"{outer['strut_at']} (buckling)" in outer["failing"]
    for side in ("left", "right"):
        inner = rows[f"cables_{side}[1]"]
        assert inner["survives"] == "true" and inner["failing"] == ""
        assert 0 < float(inner["rod_utilisation [-]"]) < 1 and float(inner["strut_utilisation [-]"]) < 1
        assert float(inner["linear_min_tension [N]"]) > 0 and 0 < float(inner["dynamic_rod_utilisation [-]"]) < 1
    for a, b in (("cables_left[0]", "cables_right[0]"), ("cables_left[1]", "cables_right[1]")):
        for col in ("rod_utilisation [-]", "strut_utilisation [-]", "max_deflection [m]"):
            assert float(rows[a][col]) == pytest.approx(float(rows[b][col]), rel=1e-6)
    checks = {row["check"]: row for row in _rows(out / "dynamics_checks.csv")}
    assert checks["cable_loss_struts:cables_left[0]"]["pass"] == "false"
    assert checks["cable_loss_slack:cables_left[0]"]["pass"] == "false"
    assert all(checks[f"cable_loss_{k}:cables_left[1]"]["pass"] == "true" for k in ("rod", "struts", "slack", "cables"))
    doc = json.loads((out / "result.json").read_text())
    n = len(rows)
    assert doc["summary"]["cable_loss_equilibrium_kept"] == f"{n} of {n}"
    assert doc["summary"]["cable_loss_survived"] == f"{sum(row['survives'] == 'true' for row in rows.values())} of {n}"


@pytest.mark.parametrize("cables, key", [(["hangers[0]"], "cable_loss.cables[0]"),
                                         (["diagonals", "diagonals[99]"], "cable_loss.cables[1]")])
def test_unknown_cable_exit_2(tmp_path, cables, key):
    spec = config_with_changes(tmp_path, "prototype_ch7.yaml", cable_loss={"cables": cables})
    r = runner.invoke(app, ["prototype", str(spec), "-o", str(tmp_path / "out"), "--no-figures"])
    assert r.exit_code == 2 and key in r.output, r.output
