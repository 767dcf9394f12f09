"""Output writing shared by every command.

A command collects its outputs in a :class:`RunOutput`; nothing touches the
output folder until :meth:`RunOutput.commit`, which writes each file to a
temporary name in the folder and renames it into place (``result.json`` last).
A run that fails before ``commit`` therefore leaves no half-written result, and
an interrupted commit leaves at worst some complete files without a new
``result.json``.

CSV headers carry their units (``"x [m]"``), JSON summary values are
``{"value": ..., "unit": ...}`` objects.
"""

from __future__ import annotations

import datetime as _dt
import io
import json
import math
import os
import platform
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from bendact_cli import __version__

RESULT_FILE = "result.json"


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, paths and non-finite floats into JSON-safe values."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, Path):
        return str(obj)
    if hasattr(obj, "model_dump"):
        return to_jsonable(obj.model_dump(mode="json"))
    return obj


def quantity(value: Any, unit: str) -> dict[str, Any]:
    """A summary value with its unit: ``{"value": 3.996, "unit": "m"}``."""
    return {"value": to_jsonable(value), "unit": unit}


def _csv_field(text: str) -> str:
    if any(c in text for c in ',"\n\r'):
        return '"' + text.replace('"', '""') + '"'
    return text


def _format_value(value: Any) -> str:
    if isinstance(value, (bool, np.bool_)):
        return str(bool(value)).lower()
    if isinstance(value, (float, np.floating)):
        return "" if not math.isfinite(float(value)) else f"{float(value):.10g}"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return _csv_field(str(value))


def _format_column(values: Any) -> np.ndarray:
    """One column as an object array of CSV fields, vectorised for numeric dtypes."""
    a = np.asarray(values).reshape(-1) if np.ndim(values) else np.asarray([values])
    if a.dtype.kind == "f":
        finite = np.isfinite(a)
        text = np.char.mod("%.10g", np.where(finite, a, 0.0)).astype(object)
        text[~finite] = ""
        return text
    if a.dtype.kind == "b":
        return np.where(a, "true", "false").astype(object)
    if a.dtype.kind in "iu":
        return a.astype(str).astype(object)
    return np.array([_format_value(v) for v in a], dtype=object)


def csv_text(columns: Mapping[str, Any]) -> str:
    """Render equal-length columns as CSV: floats with 10 significant digits, NaN as an empty
    field, booleans ``true``/``false``, minimal quoting.  Vectorised (1e6 rows in about 2 s)."""
    names = list(columns)
    cols = [_format_column(columns[name]) for name in names]
    lengths = {len(c) for c in cols}
    if len(lengths) > 1:
        raise ValueError(f"CSV columns have different lengths: "
                         f"{dict(zip(names, (len(c) for c in cols)))}")
    header = ",".join(_csv_field(str(n)) for n in names)
    body = "\n".join(",".join(row) for row in zip(*cols))
    return header + "\n" + (body + "\n" if body else "")


def json_text(obj: Any) -> str:
    return json.dumps(to_jsonable(obj), indent=2, allow_nan=False) + "\n"


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


class RunOutput:
    """Staged outputs of one run, written to ``out_dir`` only on :meth:`commit`.

    >>> out = RunOutput("outputs/archgen/table12")          # doctest: +SKIP
    >>> out.csv("rod.csv", {"s [m]": s, "x [m]": x})        # doctest: +SKIP
    >>> out.json("result.json", doc); out.commit()           # doctest: +SKIP
    """

    def __init__(self, out_dir: str | Path):
        self.out_dir = Path(out_dir)
        self._files: dict[str, bytes] = {}

    @property
    def names(self) -> list[str]:
        return list(self._files)

    def text(self, name: str, text: str) -> None:
        self._files[name] = text.encode("utf-8")

    def csv(self, name: str, columns: Mapping[str, Any]) -> None:
        self.text(name, csv_text(columns))

    def json(self, name: str, obj: Any) -> None:
        self.text(name, json_text(obj))

    def figure(self, name: str, fig: Any, dpi: int = 120) -> None:
        """Render a matplotlib figure to PNG bytes now (and close it)."""
        buffer = io.BytesIO()
        fig.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
        self._files[name] = buffer.getvalue()
        import matplotlib.pyplot as plt  # the figure came from matplotlib already

        plt.close(fig)

    def commit(self) -> list[Path]:
        """Write all staged files atomically; ``result.json`` goes last. Returns the paths."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        order = [n for n in self._files if n != RESULT_FILE] + (
            [RESULT_FILE] if RESULT_FILE in self._files else [])
        written = []
        for name in order:
            path = self.out_dir / name
            atomic_write_bytes(path, self._files[name])
            written.append(path)
        return written


def result_document(command: str, spec_echo: Any, status: str, summary: Mapping[str, Any],
                    timings: Mapping[str, float], message: str = "", spec_path: str | None = None,
                    extra: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The standard ``result.json`` content shared by every command.

    Parameters
    ----------
    status: "ok", "checks_failed", "not_converged" or "failed".
    summary: name -> ``quantity(value, unit)`` (or a plain JSON value).
    timings: name -> seconds (wall time).
    """
    doc: dict[str, Any] = {
        "command": command,
        "bendact_version": __version__,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "python": platform.python_version(),
        "status": status,
        "message": message,
        "spec_path": spec_path,
        "summary": dict(summary),
        "timings_s": {k: float(v) for k, v in timings.items()},
        "spec": spec_echo,
    }
    if extra:
        doc.update(extra)
    return to_jsonable(doc)
