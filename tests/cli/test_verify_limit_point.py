"""`bendact verify` past a critical point (issue 9): exit 3 with a message naming the kind and the load
factor of the critical point, result.json not_converged with the stable load reached; below it the
ordinary outcome (checks pass / fail) is unchanged."""

import json
import re
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from bendact_cli.cli.app import app

runner = CliRunner()
CONFIGS = Path(__file__).resolve().parents[2] / "configs"


def _table24(tmp_path, q_k, name="spec.yaml"):
    data = yaml.safe_load((CONFIGS / "verify_table24.yaml").read_text())
    data["loads"]["q_k"] = q_k
    data["loads"]["sls_patterns"] = []        # the ULS case is the one that reaches the critical point
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.mark.parametrize("q_k, lam_c", [("100 kN/m^2", 0.7175), ("200 kN/m^2", 0.3588)])
def test_table24_arch_past_its_bifurcation_exits_3_naming_it(tmp_path, q_k, lam_c):
    """Both loads pass the arch's antisymmetric bifurcation (71.75 kN/m^2 x ULS factor x loaded width):
    exit 3, the message names 'bifurcation at load factor ...' of the ULS case; result.json records the
    stable load factor reached (below the critical one). Before the fix 200 kN/m^2 exited 1 with the arch
    inverted, reported as an ordinary state."""
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(_table24(tmp_path, q_k)), "-o", str(out), "--no-figures"])
    assert r.exit_code == 3, r.output
    text = " ".join(r.output.split())
    m = re.search(r"(bifurcation|limit point) at load factor ([0-9.]+) \(± ([0-9.e-]+)", text)
    assert m and m.group(1) == "bifurcation" and "uls_symmetric" in text, text
    assert abs(float(m.group(2)) - lam_c) < 2e-3
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "not_converged" and "bifurcation" in doc["message"]
    reached = doc["summary"]["load_factor_reached"]["value"]
    assert reached <= float(m.group(2)) and float(m.group(2)) - reached <= 2 * float(m.group(3)) + 1e-5


def test_below_the_critical_load_the_outcome_is_unchanged(tmp_path):
    """q_k = 50 kN/m^2 (0.70 of the critical ULS load): an ordinary state, the checks decide (exit 1)."""
    out = tmp_path / "out"
    r = runner.invoke(app, ["verify", str(_table24(tmp_path, "50 kN/m^2")), "-o", str(out), "--no-figures"])
    assert r.exit_code == 1, r.output
    assert "bifurcation" not in r.output and "limit point" not in r.output
