"""The application shell: --help, --version, error mapping (cli/app.py, cli/common.py)."""

import typer
from typer.testing import CliRunner

from bendact_cli import __version__
from bendact_cli.cli.app import app
from bendact_cli.cli.common import EXIT_INTERNAL, STATE, run_command
from bendact_cli.errors import ConvergenceError, DesignError, SpecError

runner = CliRunner()


def test_version():
    result = runner.invoke(app, ["--version"])
    assert result.exit_code == 0
    assert __version__ in result.output


def test_help_lists_only_registered_commands():
    from bendact_cli.cli.app import COMMAND_MODULES

    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    for name in COMMAND_MODULES:
        assert name in result.output


def _exit_code(body):
    try:
        run_command(body)
    except typer.Exit as exc:
        return exc.exit_code
    raise AssertionError("run_command must always exit")


def test_run_command_maps_errors_to_exit_codes(capsys):
    STATE["debug"] = False
    assert _exit_code(lambda: 0) == 0
    assert _exit_code(lambda: 1) == 1

    def spec_error():
        raise SpecError("must be > 0", key="rods[0].L0", line=3)

    def design_error():
        raise DesignError("no real elastica", key="theta_prev[1]")

    def not_converged():
        raise ConvergenceError("Newton did not converge (residual 1e-3)")

    def bug():
        raise ZeroDivisionError("oops")

    assert _exit_code(spec_error) == 2
    assert _exit_code(design_error) == 2
    assert _exit_code(not_converged) == 3
    assert _exit_code(bug) == EXIT_INTERNAL
    err = capsys.readouterr().err
    assert "rods[0].L0 (line 3): must be > 0" in err
    assert "theta_prev[1]: no real elastica" in err
    assert "Traceback" not in err


def test_errors_of_later_checks_get_the_line_of_their_key(capsys, write_yaml):
    """A check made after validation raises with a key only; run_command adds its YAML line from the
    spec the command loaded, also for an engine message passed on as 'key: text'."""
    from bendact_cli.spec.loading import read_yaml, remember_lines

    STATE["debug"] = False
    path = write_yaml("rod:\n  length: 4 m\ndeviators:\n  positions: [1 m, 5 m]\n")

    def later_check():
        remember_lines(read_yaml(path)[1])
        raise DesignError("deviator positions must lie inside the rod", key="deviators.positions")

    def as_text():
        remember_lines(read_yaml(path)[1])
        raise DesignError("deviators.positions[1]: beyond the rod end")

    def unknown_key():
        remember_lines(read_yaml(path)[1])
        raise DesignError("not in the spec", key="load_cases.x")

    assert _exit_code(later_check) == 2
    assert "deviators.positions (line 4): deviator positions" in capsys.readouterr().err
    assert _exit_code(as_text) == 2
    assert "deviators.positions[1] (line 4): beyond the rod end" in capsys.readouterr().err
    assert _exit_code(unknown_key) == 2
    assert "load_cases.x: not in the spec" in capsys.readouterr().err   # no line invented
