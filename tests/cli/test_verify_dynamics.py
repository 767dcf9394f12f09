"""`bendact verify` with the optional `dynamics` and `buckling` sections (issue #15): modes.csv, buckling.csv,
frequencies and αcr in result.json, comfort and αcr rows in checks.json, mode figures, bad input exit 2."""

import csv
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from tests.conftest import config_with_changes

runner = CliRunner()


def _run(tmp_path, figures=False, **changes):
    base = {"mesh.elements_per_segment": 4, "checks.cable_min_activation": 0.05}
    base.update(changes)
    spec = config_with_changes(tmp_path, "verify_section55.yaml", **base)
    out = tmp_path / "out"
    args = ["verify", str(spec), "-o", str(out)] + ([] if figures else ["--no-figures"])
    return runner.invoke(app, args), out


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def test_modes_buckling_and_checks_are_written(tmp_path):
    r, out = _run(tmp_path, figures=True, dynamics={"modes": 4, "deck_mass": "30 kg/m", "damping_ratio": 0.02},
                  buckling=True)
    assert r.exit_code == 0, r.output
    modes = _rows(out / "modes.csv")
    assert len(modes) == 4
    f = np.array([float(m["frequency [Hz]"]) for m in modes])
    assert np.all(np.diff(f) > 0) and f[0] > 5.0                 # a stiff 10 m arch: no comfort check needed
    doc = json.loads((out / "result.json").read_text())
    np.testing.assert_allclose(doc["summary"]["frequencies"]["value"], f, rtol=1e-9)
    assert doc["summary"]["frequencies"]["unit"] == "Hz"
    checks = {c["name"]: c for c in json.loads((out / "checks.json").read_text())["checks"]}
    assert checks["comfort_frequency_vertical"]["value"] == pytest.approx(f[0], rel=1e-9)
    assert checks["comfort_frequency_vertical"]["limit"] == 5.0
    buck = _rows(out / "buckling.csv")
    assert {b["case"] for b in buck} == {"sls_symmetric", "sls_half_span", "uls_symmetric"}
    for b in buck:
        alpha = float(b["alpha_cr [-]"])
        assert checks[f"buckling_alpha_cr:{b['case']}"]["value"] == pytest.approx(alpha, rel=1e-9)
        assert doc["summary"]["alpha_cr"][b["case"]]["value"] == pytest.approx(alpha, rel=1e-9)
        assert (b["second_order_needed"] == "true") == (alpha < 10)
    assert (out / "modes.png").stat().st_size > 1000 and (out / "buckling_modes.png").stat().st_size > 1000


def test_a_heavy_deck_lowers_the_frequency_and_triggers_the_comfort_check(tmp_path):
    """600 kg/m of deck: f1 below 5 Hz -> an acceleration row (Sétra/HiVoSS crowd) decides; the row's value is
    modes.csv's acceleration of that mode, and the verdict follows the 0.7 m/s² limit."""
    r, out = _run(tmp_path, dynamics={"modes": 3, "deck_mass": "600 kg/m", "damping_ratio": 0.02,
                                      "pedestrian_class": "I"})
    assert r.exit_code in (0, 1), r.output
    modes = _rows(out / "modes.csv")
    f1 = float(modes[0]["frequency [Hz]"])
    assert f1 < 5.0
    checks = {c["name"]: c for c in json.loads((out / "checks.json").read_text())["checks"]}
    need = [m for m in modes if m["comfort_required"] == "true"]
    assert need
    for m in need:
        c = checks[f"comfort_vertical:mode{m['mode']}"]
        assert c["value"] == pytest.approx(float(m["acceleration [m/s^2]"]), rel=1e-9)
        assert c["limit"] == 0.7 and c["passed"] == (c["value"] <= 0.7)
    assert "comfort_frequency_vertical" not in checks


@pytest.mark.parametrize("change, key", [
    ({"dynamics": {"damping_ratio": 0.5}}, "dynamics.damping_ratio"),
    ({"dynamics": {"pedestrian_class": "V"}}, "dynamics.pedestrian_class"),
    ({"dynamics": {"mass": "diagonal"}}, "dynamics.mass"),
    ({"dynamics": {"deck_mass": "-3 kg/m"}}, "dynamics.deck_mass"),
    ({"dynamics": {"modes": 0}}, "dynamics.modes"),
    ({"buckling": "sometimes"}, "buckling"),
])
def test_bad_dynamics_input_exit_2_names_the_key(tmp_path, change, key):
    r, out = _run(tmp_path, **change)
    assert r.exit_code == 2, r.output
    assert key in r.output
    assert not out.exists()
