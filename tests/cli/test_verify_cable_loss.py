"""`bendact verify` with a `cable_loss` block (issue #15): a cable lost from a loaded case is a nonlinear stage of
the staged engine (the cable removed, its activation undone: its pull released), not a linear model; plus the
linear Newmark amplification. Table 24 arch: losing the outer cable under the frequent load keeps a (far
displaced: the rod springs back, ~0.43 m) equilibrium; with the pull doubled (the pseudo-static factor 2) it
does not — the check fails, exit 1, with the engine's message."""

import csv
import json

import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from tests.conftest import config_with_changes

runner = CliRunner()


def _spec(tmp_path, **cable_loss):
    return config_with_changes(tmp_path, "verify_table24.yaml", **{
        "mesh.elements_per_segment": 4, "loads.sls_patterns": ["symmetric"], "loads.uls_patterns": [],
        "cable_loss": cable_loss})


def test_outer_cable_loss_is_reported_as_a_nonlinear_staged_removal(tmp_path):
    """Since the one-Newton engine (session 4) the amplified removal converges too: the arch keeps an
    equilibrium, but it is the unbent rod — the other cables carried tension and are now slack, so the
    structure does not survive (cable_loss_slack fails, exit 1); the rod itself stays far below its capacity."""
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(_spec(tmp_path, case="sls_symmetric", cables=[0])), "-o", str(out),
                            "--no-figures"])
    assert r.exit_code == 1, r.output
    with open(out / "cable_loss.csv", newline="") as fh:
        (row,) = list(csv.DictReader(fh))
    assert row["cable"] == "cables[0]" and row["static_equilibrium"] == "true"
    assert row["amplified_equilibrium"] == "true" and row["survives"] == "false"
    # the rod loses its activation: displacements of the order of the rise (f = 0.32 m), mostly downward
    assert 0.2 < float(row["static_displacement [m]"]) < 1.0
    assert 0.2 < float(row["max_deflection [m]"]) <= float(row["amplified_displacement [m]"]) + 1e-12
    assert set(row["failing"].split()) == {"cables[2]", "cables[3]", "(slack)"}
    assert row["slack"].split() == ["cables[2]", "cables[3]"]
    assert 0.0 < float(row["rod_utilisation [-]"]) < 1.0 and row["rod_at"].startswith("rod[")
    # the cable's force before the loss is the case's outer cable force (cables.csv)
    with open(out / "cables.csv", newline="") as fh:
        before = [c for c in csv.DictReader(fh) if c["stage"] == "sls_symmetric" and c["cable"] == "0"]
    assert float(row["force [N]"]) == pytest.approx(float(before[0]["force [N]"]), rel=1e-6)
    # linear Newmark amplification of a sudden loss: about 2 (a damped linear system: at most 2); but other
    # cables slacken in it, so no member report of the linear peak is given
    assert 1.8 < float(row["linear_daf [-]"]) <= 2.0
    assert float(row["linear_min_tension [N]"]) < 0 and row["dynamic_rod_utilisation [-]"] == ""
    checks = {c["name"]: c for c in json.loads((out / "checks.json").read_text())["checks"]}
    assert checks["cable_loss_equilibrium:cables[0]"]["passed"] is True
    assert checks["cable_loss_slack:cables[0]"]["passed"] is False and checks["cable_loss_slack:cables[0]"]["value"] == 2
    assert checks["cable_loss_rod:cables[0]"]["passed"] is True
    assert checks["cable_loss_rod:cables[0]"]["value"] == pytest.approx(float(row["rod_utilisation [-]"]), rel=1e-9)
    assert json.loads((out / "result.json").read_text())["summary"]["cable_loss_survived"] == "0 of 1"


@pytest.mark.parametrize("block, key", [({"case": "nope"}, "cable_loss.case"), ({"case": "sls_symmetric", "cables": [9]}, "cable_loss.cables"),
                                         ({"factor": 5}, "cable_loss.factor")])
def test_bad_cable_loss_block_exit_2_names_key(tmp_path, block, key):
    r = runner.invoke(app, ["verify", str(_spec(tmp_path, **block)), "-o", str(tmp_path / "o")])
    assert r.exit_code == 2 and key in r.output, r.output
