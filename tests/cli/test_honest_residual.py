"""Honest solver reports (issue 10): tolerances below double precision are refused, and Newton reports
the residual it actually reached (it was capped at 0.999 tol when the forces hit the rounding floor)."""

from __future__ import annotations

import csv
import json

import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import app
from tests.conftest import CONFIGS

runner = CliRunner()
NEWTON = (CONFIGS / "formfind_elastica_newton.yaml").read_text()


@pytest.mark.parametrize("tol", ["1.0e-300", "1.0e-15", "0"])
def test_formfind_tolerance_below_double_precision_is_refused(tmp_path, tol):
    assert "tol: 1.0e-10" in NEWTON
    spec = tmp_path / "s.yaml"
    spec.write_text(NEWTON.replace("tol: 1.0e-10", f"tol: {tol}"))
    res = runner.invoke(app, ["formfind", str(spec), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "solver.newton.tol (line" in res.output and "1e-14" in res.output, res.output


def test_verify_tolerance_below_double_precision_is_refused(tmp_path):
    text = (CONFIGS / "verify_table24.yaml").read_text() + "solver: {tol: 1.0e-300}\n"
    spec = tmp_path / "v.yaml"
    spec.write_text(text)
    res = runner.invoke(app, ["verify", str(spec), "--out", str(tmp_path / "o")])
    assert res.exit_code == 2 and "solver.tol (line" in res.output, res.output


@pytest.mark.parametrize("tol", [1e-10, 1e-14])
def test_newton_reports_the_residual_it_reached(tmp_path, tol):
    """The reported residual is the last one of the history, never a value made up from tol."""
    spec = tmp_path / "s.yaml"
    spec.write_text(NEWTON.replace("tol: 1.0e-10", f"tol: {tol!r}"))
    out = tmp_path / "o"
    res = runner.invoke(app, ["formfind", str(spec), "--out", str(out), "--no-figures", "-q"])
    assert res.exit_code == 0, res.output
    reported = json.loads((out / "result.json").read_text())["summary"]["residual_norm"]["value"]
    with open(out / "history.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    column = next(k for k in rows[0] if k.startswith("residual"))
    assert reported == pytest.approx(float(rows[-1][column]), rel=1e-9)
    assert reported != pytest.approx(0.999 * tol, rel=1e-6)
