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


# --------------------------------------------------------------------------- plain help (issue #14 goal 3)
# The help is click's plain formatter (``rich_markup_mode=None`` in cli/app.py): these tests check
# that nothing a user reads is lost with the rich panels.

def _words(text: str) -> list[str]:
    """The alphanumeric words of a help page, in order: independent of layout (panels, columns,
    where a line wraps, a hyphen split at a line end) and of ANSI styling."""
    import re

    return re.findall(r"[A-Za-z0-9_]+", re.sub(r"\x1b\[[0-9;]*m", "", text))


def _flat(text: str) -> str:
    return "".join(text.split())


@pytest.mark.parametrize("name", WORKFLOW)
def test_help_shows_every_declared_parameter_with_its_help(name):
    """Every option name (long, short, the --no- form), every argument's name, every help text and
    every shown default of the command's declared parameters is in its --help."""
    import re

    result = runner.invoke(app, [name, "--help"])
    assert result.exit_code == 0, result.output
    text = result.output
    params = _command(name).params
    assert params
    for p in params:
        assert not getattr(p, "hidden", False), (name, p.name)
        if p.param_type_name == "argument":
            assert p.metavar and p.metavar in text, (name, p.name)
        else:
            for opt in [*p.opts, *p.secondary_opts]:
                assert re.search(rf"(?<![\w-]){re.escape(opt)}(?![\w-])", text), (name, opt)
        assert p.help and _flat(p.help) in _flat(text), (name, p.name)
        if isinstance(getattr(p, "show_default", None), str):
            assert f"[default: ({p.show_default})]" in text, (name, p.name)
    assert "[required]" in text  # SPEC.yaml


@pytest.mark.parametrize("name", WORKFLOW)
def test_plain_help_has_every_word_of_the_rich_help(name):
    """The same command rendered by typer's rich help (what bendact showed before) has no word the
    plain help lacks: same options, types, defaults, texts -- only the layout differs."""
    import importlib

    import typer

    rich_app = typer.Typer(add_completion=False, rich_markup_mode="rich",
                           context_settings={"help_option_names": ["-h", "--help"]})
    importlib.import_module(f"bendact_cli.cli.{name}").register(rich_app)
    rich = runner.invoke(rich_app, ["--help"], env={"COLUMNS": "200"}, prog_name="x")
    plain = runner.invoke(app, [name, "--help"])
    assert rich.exit_code == 0 and plain.exit_code == 0
    assert "╭" in rich.output and "╭" not in plain.output   # the two renderers really differ

    def body(text):  # the usage line names the program differently
        return _words(text.split("\n", 2)[-1] if "Usage:" in text.split("\n", 2)[1] else text)

    from collections import Counter

    # bendact's rich help hid typer's "<bool>" type of the on/off flags (an empty metavar); so does click
    missing = Counter(body(rich.output.replace("<bool>", ""))) - Counter(body(plain.output))
    assert not missing, missing


def test_top_level_help_lists_every_summary_in_full():
    """click's listing cuts a command's help to the terminal width with '...'; the summaries are
    given as short help so that each is shown whole, wrapped."""
    from bendact_cli.cli.app import COMMANDS

    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for name, summary in COMMANDS.items():
        assert _flat(summary) in _flat(result.output), name
    assert "..." not in result.output.split("Commands:")[1]
    for opt in ("--debug", "--version", "-h", "--help"):
        assert opt in result.output


@pytest.mark.parametrize("name", WORKFLOW)
def test_a_usage_error_is_exit_2_with_one_line_naming_the_option(name):
    """Unknown option, bad value, missing argument or option value: exit 2, one 'Error:' line naming
    what is wrong on stderr (after the usage, if click gives it), nothing on stdout, no traceback."""
    cases = [([name, "spec.yaml", "--no-such-option"], "--no-such-option"),
             ([name], "SPEC.yaml"),
             ([name, "spec.yaml", "--out"], "--out")]
    if name in ("sweep", "optimize"):
        cases.append(([name, "spec.yaml", "--workers", "many"], "--workers"))
    for argv, named in cases:
        result = runner.invoke(app, argv)
        assert result.exit_code == 2, (argv, result.output)
        assert result.stdout == ""
        errors = [line for line in result.stderr.splitlines() if line.startswith("Error:")]
        assert len(errors) == 1 and named in errors[0], (argv, result.stderr)
        assert "Traceback" not in result.stderr and "╭" not in result.stderr


def test_an_unknown_command_is_exit_2_with_one_line():
    result = runner.invoke(app, ["formfnd", "spec.yaml"])
    assert result.exit_code == 2
    errors = [line for line in result.stderr.splitlines() if line.startswith("Error:")]
    assert errors == ["Error: No such command 'formfnd'."], result.stderr
