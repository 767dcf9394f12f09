"""One run per output folder through the commands (issue 10): a re-run that does not converge
replaces every file of the previous run, a spec inside the output folder is never overwritten."""

from __future__ import annotations

import json

from typer.testing import CliRunner

from bendact_cli.cli.app import app
from tests.conftest import CONFIGS

runner = CliRunner()


def test_a_rerun_that_does_not_converge_leaves_no_file_of_the_previous_run(tmp_path):
    text = (CONFIGS / "formfind_elastica_newton.yaml").read_text()
    good = tmp_path / "good.yaml"
    good.write_text(text)
    out = tmp_path / "out"
    res = runner.invoke(app, ["formfind", str(good), "--out", str(out), "-q"])
    assert res.exit_code == 0, res.output
    first = {p.name for p in out.iterdir()}
    assert any(name.endswith(".png") for name in first)
    bad = tmp_path / "bad.yaml"
    assert "max_iterations: 60" in text
    bad.write_text(text.replace("max_iterations: 60", "max_iterations: 1"))
    res = runner.invoke(app, ["formfind", str(bad), "--out", str(out), "-q"])
    assert res.exit_code == 3, res.output
    second = {p.name for p in out.iterdir()}
    assert not any(name.endswith(".png") for name in second)          # no figure of the first run
    doc = json.loads((out / "result.json").read_text())
    assert doc["status"] == "not_converged" and doc["spec_path"] == str(bad)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging left


def test_a_spec_inside_the_output_folder_is_never_overwritten(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    spec = out / "result.json"  # a spec named result.json, its folder given as --out
    spec.write_text((CONFIGS / "archgen_table12.yaml").read_text())
    before = spec.read_text()
    for command in ("archgen", "verify", "formfind", "sweep"):
        res = runner.invoke(app, [command, str(spec), "--out", str(out)])
        assert res.exit_code == 2, res.output
        assert "--out" in res.output or "line" in res.output
        assert spec.read_text() == before
    res = runner.invoke(app, ["archgen", str(spec), "--out", str(out)])
    assert "lies in the output folder" in res.output


def test_outputs_follow_the_umask_through_a_command(tmp_path):
    import os
    import stat

    previous = os.umask(0o022)
    try:
        res = runner.invoke(app, ["archgen", str(CONFIGS / "archgen_table12.yaml"), "--out", str(tmp_path / "o")])
        assert res.exit_code == 0, res.output
        assert {stat.S_IMODE(p.stat().st_mode) for p in (tmp_path / "o").iterdir()} == {0o644}
    finally:
        os.umask(previous)
