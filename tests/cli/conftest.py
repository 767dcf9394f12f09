"""Fixtures of the CLI tests: one run of every command, shared by the report and result.json tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.conftest import CONFIGS, config_with_changes

#: command -> (config, dotted-path changes that keep the run short, or {}); each run writes its figures
RUNS = {
    "archgen": ("archgen_table12.yaml", {}),
    "formfind": ("formfind_elastica_newton.yaml", {}),
    "verify": ("verify_table24.yaml", {}),
    "sweep": ("sweep_fig38.yaml", {}),
    "optimize": ("optimize_tiny.yaml", {"algorithm.population": 4, "algorithm.max_generations": 2}),
    "prototype": ("prototype_ch7.yaml", {}),
}


@pytest.fixture(scope="session")
def command_runs(tmp_path_factory) -> dict[str, Path]:
    """command -> output folder of one run of it (through CliRunner, figures on); asserts the exit code
    (verify's Table 24 arch fails 5 of its checks: exit 1)."""
    from bendact_cli.cli.app import app

    runner = CliRunner()
    folders = {}
    for command, (config, changes) in RUNS.items():
        base = tmp_path_factory.mktemp(command)
        spec = config_with_changes(base, config, **changes) if changes else CONFIGS / config
        out = base / "out"
        result = runner.invoke(app, [command, str(spec), "--out", str(out), "--quiet"])
        assert result.exit_code == (1 if command == "verify" else 0), (command, result.output)
        folders[command] = out
    return folders
