"""Shared plumbing of the commands: exit codes, error reporting, output folders, consoles.

Exit codes (documented in the README):

* 0 -- success (for ``verify``: every check passes)
* 1 -- ``verify`` only: at least one limit-state check fails
* 2 -- bad input: the spec or the requested structure is invalid; nothing is written
* 3 -- a solver did not converge; the partial history is written
* 4 -- internal error (a bug): please report it with the ``--debug`` traceback
"""

from __future__ import annotations

import importlib
import os
import re
import sys
import traceback
from pathlib import Path
from typing import Any, Callable

import typer

from bendact_cli.errors import BendactError, EXIT_BAD_INPUT

EXIT_INTERNAL = 4


class LazyModule:
    """A module imported on its first attribute access: ``np = LazyModule("numpy")``.

    The command modules are imported for their ``--help`` too, which must not pay for NumPy
    (about 0.2 s of a 0.3 s budget, issue #14); their functions use ``np.`` as usual and the
    first use imports it. Nothing is added to ``sys.modules`` before that use."""

    __slots__ = ("_name", "_module")

    def __init__(self, name: str):
        self._name = name
        self._module = None

    def __getattr__(self, attr: str):
        module = self._module
        if module is None:
            module = self._module = importlib.import_module(self._name)
        return getattr(module, attr)

    def __repr__(self) -> str:
        state = "loaded" if self._module is not None else "not loaded yet"
        return f"<lazy module {self._name!r} ({state})>"


class LazyConsole:
    """A rich ``Console(**options)`` made on its first use: ``console = LazyConsole(highlight=False)``.

    Every command module imports the shared consoles at its top, and ``--help`` must not pay for
    rich (rich.console and what it imports: ~0.03-0.04 s CPU, issue #14; the help is click's plain
    text). Attribute reads, writes and deletions and ``with console:`` go to the Console, so
    ``console.print``, ``console.status`` and ``Progress(console=console)`` behave as with the Console
    itself."""

    def __init__(self, **options: Any):
        object.__setattr__(self, "_options", options)
        object.__setattr__(self, "_console", None)

    def _get(self):
        made = object.__getattribute__(self, "_console")
        if made is None:
            from rich.console import Console

            made = Console(**object.__getattribute__(self, "_options"))
            object.__setattr__(self, "_console", made)
        return made

    def __getattr__(self, attr: str):
        return getattr(self._get(), attr)

    def __setattr__(self, attr: str, value: Any) -> None:
        setattr(self._get(), attr, value)

    def __delattr__(self, attr: str) -> None:
        delattr(self._get(), attr)

    # special methods are looked up on the type, not through __getattr__: rich's Live (progress bars)
    # enters its console (``with self.console:``)
    def __enter__(self):
        return self._get().__enter__()

    def __exit__(self, *exc_info: Any):
        return self._get().__exit__(*exc_info)

    def __repr__(self) -> str:
        made = object.__getattribute__(self, "_console")
        return f"<lazy console ({'made' if made is not None else 'not made yet'})>"


def escape(text: str) -> str:
    """``rich.markup.escape`` (square brackets in a message are not markup), imported on first use."""
    from rich.markup import escape as rich_escape

    return rich_escape(text)


STATE: dict[str, Any] = {"debug": False}

console = LazyConsole(highlight=False)
err_console = LazyConsole(stderr=True, highlight=False)


def is_interactive() -> bool:
    """True on a terminal outside CI: only then are progress bars shown."""
    return sys.stdout.isatty() and not os.environ.get("CI")


def default_out_dir(command: str, spec_path: str | Path) -> Path:
    """``outputs/<command>/<spec stem>/`` relative to the working directory."""
    return Path("outputs") / command / Path(spec_path).stem


def resolve_out_dir(command: str, spec_path: str | Path, out: Path | None,
                    inputs: tuple[str | Path, ...] = ()) -> Path:
    """The output folder of a run, checked before any work (:func:`bendact_cli.io.writers.check_out_dir`:
    exit 2 if it is a file, below a file, unwritable, holds other files or contains the spec or
    one of ``inputs``)."""
    from bendact_cli.io.writers import check_out_dir

    path = out if out is not None else default_out_dir(command, spec_path)
    return check_out_dir(path, inputs=(spec_path, *inputs), key="--out")


def fail(message: str, code: int = EXIT_BAD_INPUT) -> None:
    """Print a one-line error and exit with ``code``."""
    err_console.print(f"[bold red]error:[/] {message}", soft_wrap=True)
    raise typer.Exit(code)


def run_command(body: Callable[[], int | None]) -> None:
    """Run a command body, mapping errors to one-line messages and exit codes.

    ``body`` returns the exit code (``None`` means 0).  A :class:`BendactError`
    prints its one-line message and exits with its code; any other exception is
    a bug (exit 4), shown with a traceback only under ``--debug``.
    """
    from bendact_cli.spec.loading import WARNING_HANDLER, line_of, remember_lines

    remember_lines(None)
    WARNING_HANDLER[0] = lambda text: err_console.print(f"[bold yellow]warning:[/] {escape(text)}", soft_wrap=True)
    try:
        code = body() or 0
    except typer.Exit:
        raise
    except BendactError as exc:
        if STATE["debug"]:
            traceback.print_exc()
        if exc.line is None and exc.exit_code == EXIT_BAD_INPUT:
            if exc.key is None:  # an engine message passed on as text: "deviators.positions: ..."
                named = re.match(r"^([A-Za-z_]\w*(?:\.[A-Za-z_]\w*|\[\d+\])*): (.+)$", exc.message)
                if named and line_of(named.group(1)) is not None:
                    exc.key, exc.message = named.group(1), named.group(2)
            exc.line = line_of(exc.key)  # a check made after validation: find its key's line
        err_console.print(f"[bold red]error:[/] {escape(exc.one_line())}", soft_wrap=True)
        raise typer.Exit(exc.exit_code) from None
    except KeyboardInterrupt:
        err_console.print("interrupted")
        raise typer.Exit(130) from None
    except Exception as exc:  # noqa: BLE001 - last line of defence against tracebacks
        if STATE["debug"]:
            traceback.print_exc()
        err_console.print(f"[bold red]internal error:[/] {type(exc).__name__}: {exc} "
                          "(run with --debug for the traceback)", soft_wrap=True)
        raise typer.Exit(EXIT_INTERNAL) from None
    raise typer.Exit(code)


# --------------------------------------------------------------------------- shared options
# One definition per option that several commands take, so that the name, the short alias and the
# help read the same in every command's --help (issue #11).

def spec_argument(command: str):
    """The spec file every command takes first."""
    return typer.Argument(..., metavar="SPEC.yaml", show_default=False, help=f"The {command} spec (YAML).")


def out_option(command: str):
    return typer.Option(None, "--out", "-o", show_default=False,
                        help=f"Output folder, replaced as a whole by the run (default: outputs/{command}/<spec name>/).")


def figures_option():
    return typer.Option(True, "--figures/--no-figures", show_default=False,
                        help="Write the PNG figures (the default) or skip them.")


def quiet_option():
    return typer.Option(False, "--quiet", "-q",
                        help="Nothing on stdout (no progress, no summary); warnings and errors still go to stderr.")


def workers_option():
    # default None (= 1): an explicit --workers given with --scheduler / --cluster is refused
    return typer.Option(None, "--workers", "-w", show_default="1",
                        help="Worker processes on this machine (the results do not depend on it).")


def scheduler_option():
    return typer.Option(None, "--scheduler", metavar="ADDRESS",
                        help="Run the work on a running Dask scheduler (tcp://host:8786; needs the 'cluster' extra).")


def cluster_option():
    return typer.Option(None, "--cluster", metavar="local:N",
                        help="Start a Dask LocalCluster of N worker processes for the run.")


def resume_option(what: str):
    return typer.Option(False, "--resume", help=f"Continue an interrupted run: {what}.")
