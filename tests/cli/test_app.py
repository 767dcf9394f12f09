"""The application shell: --help, --version, error mapping (cli/app.py, cli/common.py)."""

import pytest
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


_IMPORTS_OF = """
import contextlib, io, sys
sys.argv = ["bendact"] + sys.argv[1:]
from bendact_cli.cli.app import main
try:
    with contextlib.redirect_stdout(io.StringIO()):
        main()
except SystemExit:
    pass
print(" ".join(sorted(sys.modules)))
"""


def _modules_imported_by(*argv):
    """Modules loaded by ``bendact ARGV`` in a fresh interpreter (start-up cost, issue #14)."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _IMPORTS_OF, *argv], capture_output=True, text=True, check=True)
    return set(out.stdout.split())


def test_top_level_help_imports_no_command_engine_or_numeric_library():
    """``bendact --help`` lists the commands from their summaries alone: no command module, no
    spec/engine module, no numpy/scipy/matplotlib/pydantic (what made it take 1.3-2.7 s), and no rich:
    the help is click's plain text (``rich_markup_mode=None``)."""
    mods = _modules_imported_by("--help")
    heavy = {m for m in mods if m.split(".")[0] in ("numpy", "scipy", "matplotlib", "pydantic", "yaml", *RICH_HELP)
             or m == "typer.rich_utils"}
    ours = {m for m in mods if m.startswith("bendact_cli.") and m not in
            ("bendact_cli.cli", "bendact_cli.cli.app", "bendact_cli.cli.common", "bendact_cli.errors")}
    assert not heavy and not ours, sorted(heavy | ours)


#: typer's rich help renderer and what it imports at its top (typer.rich_utils: rich.console,
#: rich.markdown with markdown_it, rich.traceback and rich.syntax with pygments; 0.1 s of a 0.25-0.34 s
#: --help before issue #14 goal 3): bendact's help is click's plain formatter, its consoles are made
#: on first use (cli/common.py LazyConsole), so no --help imports any of them
RICH_HELP = ("rich", "markdown_it", "mdurl", "pygments")

#: what ``bendact COMMAND --help`` must not import: numeric and plotting libraries, the spec models
#: (pydantic validation of a spec nobody gave), the engines (issue #14: 0.4-1 s of start-up),
#: pydantic itself (typer 0.29 imports it to coerce a parameter value, 0.1-0.2 s; --help needs none)
#: and the rich help renderer
HEAVY_FOR_HELP = ("numpy", "scipy", "matplotlib", "yaml", "pymoo", "dask", "pydantic", *RICH_HELP)


@pytest.mark.parametrize("command", ["archgen", "formfind", "verify", "sweep", "optimize", "prototype"])
def test_a_command_help_imports_only_that_command(command):
    """``bendact COMMAND --help`` loads that command's module only: no other command, no engine
    (design/mechanics), no spec model, no plots, no NumPy/SciPy (scipy.special came in through the
    sweep's evaluator registration) or matplotlib, and no pydantic: typer builds its pydantic
    coercion of a parameter only when a value is processed, which the group's unset --help used to be."""
    from bendact_cli.cli.app import COMMANDS

    mods = _modules_imported_by(command, "--help")
    assert f"bendact_cli.cli.{command}" in mods
    assert not {f"bendact_cli.cli.{c}" for c in COMMANDS if c != command} & mods
    heavy = {m for m in mods if m.split(".")[0] in HEAVY_FOR_HELP or m == "typer.rich_utils"
             or m.startswith(("bendact_cli.design", "bendact_cli.mechanics", "bendact_cli.spec", "bendact_cli.plots"))}
    assert not heavy, sorted(heavy)


def test_the_import_counter_sees_a_heavy_import():
    """The counter is not blind: running a command (not its help) imports the engine and NumPy, and
    rich once it prints (here the one-line error)."""
    mods = _modules_imported_by("archgen", "/nonexistent/spec.yaml")
    assert "bendact_cli.spec.loading" in mods and "yaml" in mods
    assert "rich.console" in mods


def test_a_lazy_console_is_made_on_first_use_and_behaves_as_the_console(monkeypatch):
    """The shared consoles (cli/common.py) make their rich Console on first use; printing, a status,
    a progress bar and monkeypatching an attribute go to that Console."""
    import io

    from rich.console import Console
    from rich.progress import Progress

    from bendact_cli.cli.common import LazyConsole, console, err_console

    assert isinstance(console, LazyConsole) and isinstance(err_console, LazyConsole)
    buffer = io.StringIO()
    lazy = LazyConsole(file=buffer, width=60, color_system=None, highlight=False)
    assert "not made yet" in repr(lazy)
    lazy.print("[bold]12[/] kN at [1]")
    made = lazy._get()
    assert isinstance(made, Console) and made.width == 60 and "made" in repr(lazy)
    assert buffer.getvalue() == "12 kN at [1]\n"        # markup applied, width and colours as given
    with lazy.status("working"):
        pass
    with Progress(console=lazy, transient=True) as progress:
        progress.add_task("sweep", total=2)
    monkeypatch.setattr(lazy, "print", lambda *a, **k: buffer.write("patched\n"))
    lazy.print("x")
    assert buffer.getvalue().endswith("patched\n") and made.print is lazy.print
    monkeypatch.undo()
    lazy.print("back")
    assert buffer.getvalue().endswith("back\n")


def test_help_summaries_are_in_workflow_order_and_every_command_runs_its_own_help():
    from bendact_cli.cli.app import COMMANDS

    result = runner.invoke(app, ["--help"])
    positions = [result.output.index(f" {name} ") for name in COMMANDS]
    assert positions == sorted(positions)
    for name in COMMANDS:
        sub = runner.invoke(app, [name, "--help"])
        assert sub.exit_code == 0 and "Usage" in sub.output, (name, sub.output)
        assert "--install-completion" not in sub.output, name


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
