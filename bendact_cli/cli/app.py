"""The ``bendact`` command-line application.

Each command lives in ``bendact_cli/cli/<name>.py`` and exposes ``register(app)``;
only the modules listed in :data:`COMMANDS` are offered, so the help lists just the
commands that work. A command's module is imported only when that command is asked
for (its run or its ``--help``): ``bendact --help`` reads the one-line summaries
below and imports no engine, no SciPy and no matplotlib.

The help and the usage errors are click's plain text (``rich_markup_mode=None`` on the app and on
every command): typer's rich renderer imports rich.markdown, markdown_it, rich.syntax and pygments at
its top, 0.1 s CPU of every ``--help`` (issue #14; README, "Plain help").
"""

from __future__ import annotations

import importlib

import typer

from bendact_cli import __version__
from bendact_cli.cli.common import STATE

#: commands in workflow order, with the one-line summary shown by ``bendact --help``
COMMANDS: dict[str, str] = {
    "archgen": "Tied-arch shape and self-stress state from elastica segments (thesis ch. 4).",
    "formfind": "Form-finding of Reissner-Simo rods by dynamic relaxation or Newton (thesis ch. 3).",
    "verify": "Activation, load cases and limit-state checks of a tied arch (thesis ch. 5-7).",
    "sweep": "Non-dimensional design diagrams over parameter grids (thesis ch. 5, 7).",
    "optimize": "Genetic-algorithm design of tied arches and an NSGA-II Pareto front (thesis ch. 6).",
    "prototype": "The 3D two-arch GFRP footbridge: staged erection and load tests (thesis ch. 7).",
}
COMMAND_MODULES: list[str] = list(COMMANDS)


class _LazyCommands(typer.core.TyperGroup):
    """Click group that imports a command's module on first use; the group's own help lists
    the summaries of :data:`COMMANDS` without importing any command."""

    _listing = False

    def list_commands(self, ctx) -> list[str]:
        return list(COMMANDS)

    def get_command(self, ctx, name: str):
        if name not in COMMANDS:
            return None
        if self._listing:
            # the summary as short_help: click's listing would otherwise cut a help text to the
            # terminal width with '...' (the summaries run to 86 characters)
            return typer.core.TyperCommand(name, help=COMMANDS[name], short_help=COMMANDS[name])
        if name in self.commands:
            return self.commands[name]
        sub = typer.Typer(add_completion=False, rich_markup_mode=None)
        importlib.import_module(f"bendact_cli.cli.{name}").register(sub)
        self.add_command(typer.main.get_command(sub), name)
        return self.commands[name]

    def get_help_option(self, ctx):
        """The group's ``--help``, unset (``False``) rather than ``None`` when not given: typer 0.29
        builds a pydantic TypeAdapter to coerce a ``None`` flag value, which imports pydantic
        (0.1-0.2 s) on every ``bendact COMMAND ...`` before the command's own ``--help`` runs."""
        option = super().get_help_option(ctx)
        if option is not None and option.default is None:
            option.default = False
        return option

    def format_help(self, ctx, formatter) -> None:
        self._listing = True
        try:
            super().format_help(ctx, formatter)
        finally:
            self._listing = False


app = typer.Typer(
    name="bendact",
    help="Design toolchain for bending-active structures: slender rods bent elastically into shape "
         "by cables and struts (Bessini 2021).",
    no_args_is_help=True,
    cls=_LazyCommands,
    add_completion=False,
    rich_markup_mode=None,  # click's plain help and usage errors: no typer.rich_utils (module docstring)
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def _version_callback(value: bool) -> None:
    if value:
        typer.echo(f"bendact {__version__}")
        raise typer.Exit(0)


@app.callback()
def main_callback(
    debug: bool = typer.Option(False, "--debug", help="Show tracebacks of errors."),
    version: bool = typer.Option(False, "--version", callback=_version_callback,
                                 is_eager=True, help="Show the version and exit."),
) -> None:
    """bendact: form-finding, tied-arch generation, nonlinear verification and design diagrams."""
    STATE["debug"] = debug


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
