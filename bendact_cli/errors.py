"""The one exception family of bendact.

Every error a user can cause maps to an exit code:

========================  ====  =============================================
exception                 code  meaning
========================  ====  =============================================
``SpecError``             2     the spec file is malformed or a value is invalid
``DesignError``           2     an engine finds the requested structure impossible
``ConvergenceError``      3     a solver did not converge (partial result attached)
========================  ====  =============================================

This module has no dependencies so that the pure engines can raise these errors.
"""

from __future__ import annotations

from typing import Any

EXIT_OK = 0
EXIT_CHECK_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_NOT_CONVERGED = 3


class BendactError(Exception):
    """Base class: an error with a one-line message for the user.

    Parameters
    ----------
    message:
        What is wrong and what is allowed, in one line.
    key:
        The spec key path or engine variable the error is about (e.g.
        ``"rods[0].n_elements"`` or ``"theta_prev[2]"``), or ``None``.
    """

    exit_code = EXIT_BAD_INPUT

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.message = message
        self.key = key
        self.line: int | None = None  # the YAML line of ``key``, attached where it is known

    def one_line(self) -> str:
        """The message as shown to the user: ``key (line N): message`` on a single line."""
        where = self.key or ""
        if self.line is not None:
            where = f"{where} (line {self.line})" if where else f"line {self.line}"
        text = f"{where}: {self.message}" if where else self.message
        return " ".join(text.split())


class SpecError(BendactError):
    """Invalid spec: the key path (and YAML line, where known) is in ``key``."""

    exit_code = EXIT_BAD_INPUT

    def __init__(self, message: str, key: str | None = None, line: int | None = None):
        super().__init__(message, key)
        self.line = line


class DesignError(BendactError):
    """The requested structure is impossible (no real elastica, a mechanism, ...)."""

    exit_code = EXIT_BAD_INPUT


class ConvergenceError(BendactError):
    """A solver did not converge.

    ``result`` carries the partial solver result (history so far) so that the
    command layer can still write it; ``residual`` is the last residual norm.
    """

    exit_code = EXIT_NOT_CONVERGED

    def __init__(self, message: str, result: Any = None, residual: float | None = None,
                 key: str | None = None):
        super().__init__(message, key)
        self.result = result
        self.residual = residual
