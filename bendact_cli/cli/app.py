"""The ``bendact`` command-line application.

Each command lives in ``bendact_cli/cli/<name>.py`` and exposes ``register(app)``;
only the modules listed in :data:`COMMAND_MODULES` are offered, so the help lists
just the commands that work.
"""

from __future__ import annotations

import importlib
from typing import Optional

import typer

from bendact_cli import __version__
from bendact_cli.cli.common import STATE

COMMAND_MODULES: list[str] = ["archgen", "verify", "sweep", "formfind", "optimize"]

app = typer.Typer(
    name="bendact",
    help="Design toolchain for bending-active structures: slender rods bent elastically into shape "
         "by cables and struts (Bessini 2021).",
    no_args_is_help=True,
    add_completion=False,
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
    version: Optional[bool] = typer.Option(None, "--version", callback=_version_callback,
                                           is_eager=True, help="Show the version and exit."),
) -> None:
    """bendact: form-finding, tied-arch generation, nonlinear verification and design diagrams."""
    STATE["debug"] = debug


for _name in COMMAND_MODULES:
    importlib.import_module(f"bendact_cli.cli.{_name}").register(app)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
