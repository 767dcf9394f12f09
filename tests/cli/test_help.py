"""Every command's --help (issue #11): the same option names, short aliases and help texts across
commands, flags without a ``<bool>`` placeholder, commands in workflow order."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

from bendact_cli.cli.app import COMMANDS, app

runner = CliRunner()

WORKFLOW = ["archgen", "formfind", "verify", "sweep", "optimize", "prototype"]
#: options every command takes, and the commands that also take the parallel-run options
EVERY = {"--out": "-o", "--figures": None, "--quiet": "-q"}
PARALLEL = {"--workers": "-w", "--resume": None}


def _command(name: str):
    group = typer_group()
    return group.get_command(group.make_context("bendact", ["--help"], resilient_parsing=True), name)


def typer_group():
    import typer.main

    return typer.main.get_command(app)


def _options(name: str) -> dict:
    return {opt: p for p in _command(name).params if p.param_type_name == "option" for opt in p.opts}


def test_commands_are_listed_in_workflow_order():
    assert list(COMMANDS) == WORKFLOW
    out = runner.invoke(app, ["--help"]).output
    positions = [out.index(f" {name} ") for name in WORKFLOW]
    assert positions == sorted(positions)


@pytest.mark.parametrize("name", WORKFLOW)
def test_help_has_the_shared_options_and_no_bool_placeholder(name):
    result = runner.invoke(app, [name, "--help"])
    assert result.exit_code == 0, result.output
    text = result.output
    assert "<bool>" not in text
    assert "SPEC.yaml" in text
    for long in list(EVERY) + ["--no-figures", "--help"]:
        assert long in text, (name, long)
    options = _options(name)
    for long, short in {**EVERY, **(PARALLEL if name in ("sweep", "optimize") else {})}.items():
        assert long in options, (name, long)
        assert short is None or short in options[long].opts, (name, long, short)
    assert options["--figures"].secondary_opts == ["--no-figures"] and options["--figures"].default is True
    assert f"outputs/{name}/" in text          # the default output folder is spelled out (not eaten as markup)


def test_an_option_name_means_the_same_in_every_command():
    """Each long option has one short alias and one help text everywhere (up to the command's name and a
    command-specific detail after ': ', e.g. what --resume skips)."""
    seen: dict[str, tuple] = {}
    for name in WORKFLOW:
        for p in {id(p): p for p in _options(name).values()}.values():
            key = p.opts[0] if p.opts[0].startswith("--") else next(o for o in p.opts if o.startswith("--"))
            signature = (tuple(sorted(p.opts)), tuple(p.secondary_opts), p.is_flag,
                         (p.help or "").replace(name, "<command>").split(": ")[0])  # details after ': ' may differ
            if key in seen:
                assert seen[key][1] == signature, (key, seen[key][0], name)
            else:
                seen[key] = (name, signature)
    assert {"--out", "--figures", "--quiet", "--workers", "--resume"} <= set(seen)


def test_no_figures_and_quiet_work_in_every_spelling(tmp_path):
    """The shared spellings reach the command: archgen (which used to take only --out) writes no
    figure with --no-figures and prints nothing with -q."""
    from tests.conftest import CONFIGS

    out = tmp_path / "a"
    r = runner.invoke(app, ["archgen", str(CONFIGS / "archgen_table12.yaml"), "-o", str(out), "--no-figures", "-q"])
    assert r.exit_code == 0 and r.stdout == ""
    assert not list(out.glob("*.png")) and (out / "design.json").exists()
