"""Output writing shared by every command.

A command collects its outputs in a :class:`RunOutput`; nothing touches the output folder until
:meth:`RunOutput.commit`, which makes the folder hold exactly one run, whole or not at all:

1. the complete run is written into a new sibling folder ``.<out>.bendact-<pid>-<random>.new``
   (same parent, so same file system);
2. it replaces the output folder in one step: ``rename`` if there is none yet, otherwise an
   atomic exchange of the two folders (``renameat2(RENAME_EXCHANGE)`` on Linux), after which the
   sibling holds the previous run and is deleted.  Until the exchange the previous run is
   untouched; after it the new run is complete.  Where the exchange is not available (another OS
   or file system) two renames are used and a kill between them leaves the previous run in a
   ``.old`` sibling, which the next commit puts back before it starts.

Stale siblings of killed runs (their process is gone) are removed by the next commit to the same
folder.  Files and folders are created with the modes the umask gives (not 0600).

:func:`check_out_dir` runs before any work: an output path that is a file, lies below a file, cannot
be created or written, holds files that are not a bendact run, or contains the spec is refused (exit 2).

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
import shutil
from pathlib import Path
from typing import Any, Mapping

from bendact_cli import __version__

RESULT_FILE = "result.json"


def to_jsonable(obj: Any) -> Any:
    """Convert numpy scalars/arrays, paths and non-finite floats into JSON-safe values."""
    import numpy as np  # here, not at import: the commands' --help imports this module (issue #14)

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
    import numpy as np

    if isinstance(value, (bool, np.bool_)):
        return str(bool(value)).lower()
    if isinstance(value, (float, np.floating)):
        return "" if not math.isfinite(float(value)) else f"{float(value):.10g}"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return _csv_field(str(value))


def _format_column(values: Any) -> np.ndarray:
    """One column as an object array of CSV fields, vectorised for numeric dtypes."""
    import numpy as np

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


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename
    (the file gets the mode the umask gives, as an ordinary ``open`` would)."""
    path = Path(path)
    import tempfile  # here: the commands' --help imports this module (issue #14)

    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode("utf-8"))


# --------------------------------------------------------------------------- output folders

#: What an interrupted run leaves in its folder before its result.json (sweep: a file, optimize:
#: a folder); a folder that holds anything else than a run or these is not replaced.
_CHECKPOINTS = (".sweep_checkpoint.jsonl", ".optimize_checkpoint")


def _is_run_folder(path: Path) -> bool:
    """True if ``path`` is empty or holds a bendact run (a result.json written by bendact, or an
    interrupted sweep's or optimisation's checkpoint)."""
    names = os.listdir(path)
    if not names:
        return True
    if any(c in names for c in _CHECKPOINTS) and RESULT_FILE not in names:
        return True
    if RESULT_FILE in names:
        try:
            with open(path / RESULT_FILE, "rb") as handle:
                head = handle.read(4096)
        except OSError:
            return False
        return b'"bendact_version"' in head and b'"command"' in head
    return False


def check_out_dir(out_dir: str | Path, inputs: tuple[str | Path, ...] = (), key: str = "--out") -> Path:
    """Refuse, before any work, an output folder the run could not or must not replace.

    Raises :class:`~bendact_cli.errors.SpecError` (exit 2) naming ``key`` when ``out_dir`` is a
    file, lies below a file, cannot be created or written (its nearest existing folder is not
    writable), holds files that are not a bendact run, or contains one of ``inputs`` (the spec:
    replacing the folder would delete it).  Returns the path (symlinks resolved).
    """
    from bendact_cli.errors import SpecError

    out_dir = Path(out_dir)
    if out_dir.is_symlink():
        out_dir = out_dir.resolve()
    if out_dir.exists() and not out_dir.is_dir():
        raise SpecError(f"output folder {out_dir} is a file", key=key)
    ancestor = out_dir.absolute()
    while not ancestor.exists():
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise SpecError(f"output folder {out_dir} lies below {ancestor}, which is a file", key=key)
    parent = out_dir.absolute().parent
    check = parent if parent.exists() else ancestor
    if not os.access(check, os.W_OK | os.X_OK):
        raise SpecError(f"output folder {out_dir} cannot be written ({check} is not writable)", key=key)
    if out_dir.exists():
        resolved = out_dir.resolve()
        if resolved == Path.cwd().resolve() or resolved in Path.cwd().resolve().parents:
            raise SpecError(f"output folder {out_dir} is the working folder (or holds it); name a folder "
                            "of its own", key=key)
        if not os.access(out_dir, os.W_OK | os.X_OK):
            raise SpecError(f"output folder {out_dir} is not writable", key=key)
        for item in inputs:
            try:
                inside = Path(item).resolve().is_relative_to(resolved)
            except OSError:
                inside = False
            if inside:
                raise SpecError(f"the input {item} lies in the output folder {out_dir}, which the run "
                                "replaces as a whole; choose another output folder", key=key)
        if not _is_run_folder(out_dir):
            raise SpecError(f"output folder {out_dir} holds files that are not a bendact run; "
                            "name a new or empty folder (a run replaces its folder as a whole)", key=key)
    return out_dir


def _exchange(a: Path, b: Path) -> bool:
    """Atomically swap the paths ``a`` and ``b`` (Linux ``renameat2(RENAME_EXCHANGE)``).

    Returns False where the exchange is not available (other OS, libc or file system)."""
    if not hasattr(os, "uname") or os.uname().sysname != "Linux":
        return False
    import ctypes
    import errno

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    renameat2.restype = ctypes.c_int
    at_fdcwd, rename_exchange = -100, 2
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), rename_exchange) == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, getattr(errno, "ENOTSUP", errno.EINVAL)):
        return False
    raise OSError(err, os.strerror(err), str(a))


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _siblings(out_dir: Path) -> list[tuple[Path, int, str]]:
    """Staging siblings ``.<name>.bendact-<pid>-<token>.<new|old>`` of ``out_dir``."""
    prefix = f".{out_dir.name}.bendact-"
    found = []
    try:
        entries = os.listdir(out_dir.parent)
    except OSError:
        return found
    for entry in entries:
        if not entry.startswith(prefix) or not entry.endswith((".new", ".old")):
            continue
        pid_text = entry[len(prefix):].split("-", 1)[0]
        if pid_text.isdigit():
            found.append((out_dir.parent / entry, int(pid_text), entry.rsplit(".", 1)[1]))
    return found


def recover_out_dir(out_dir: Path) -> None:
    """Undo what a killed commit left: put back a previous run parked in a ``.old`` sibling (two-rename
    fallback killed between its renames) and delete the staging siblings of dead processes."""
    for path, pid, kind in _siblings(out_dir):
        if _pid_alive(pid) and pid != os.getpid():
            continue  # another run committing to this folder right now
        if kind == "old" and not out_dir.exists():
            os.rename(path, out_dir)
        else:
            shutil.rmtree(path, ignore_errors=True)


#: Test hook: called with the name of each commit step before it runs (fault injection).
_COMMIT_HOOK = None


def _step(name: str) -> None:
    if _COMMIT_HOOK is not None:
        _COMMIT_HOOK(name)


def commit_folder(out_dir: str | Path, files: Mapping[str, bytes]) -> list[Path]:
    """Make ``out_dir`` hold exactly ``files`` (name -> bytes), atomically as a whole (module doc).

    Names are plain file names (no folders, no ``..``).  Returns the final paths in write order."""
    out_dir = Path(out_dir)
    if out_dir.is_symlink():
        out_dir = out_dir.resolve()
    for name in files:
        if name in ("", ".", "..") or "/" in name or "\\" in name or name != os.path.basename(name):
            raise ValueError(f"output file names must be plain names, got {name!r}")
    out_dir.absolute().parent.mkdir(parents=True, exist_ok=True)
    recover_out_dir(out_dir)
    mask = _umask()
    # os.urandom(4).hex() is what secrets.token_hex(4) returns, without importing hmac and OpenSSL
    stage = out_dir.parent / f".{out_dir.name}.bendact-{os.getpid()}-{os.urandom(4).hex()}.new"
    _step("mkdir")
    os.mkdir(stage, 0o777 & ~mask)
    try:
        for name, data in files.items():
            _step(f"write:{name}")
            with open(stage / name, "xb") as handle:  # mode 0666 & ~umask
                handle.write(data)
                handle.flush()
                os.fsync(handle.fileno())
        _step("swap")
        if not out_dir.exists():
            os.rename(stage, out_dir)
        elif _exchange(stage, out_dir):
            _step("cleanup")
            shutil.rmtree(stage, ignore_errors=True)  # now the previous run
        else:
            old = stage.with_suffix(".old")
            os.rename(out_dir, old)
            _step("swap2")
            os.rename(stage, out_dir)
            _step("cleanup")
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(stage, ignore_errors=True)
        parked = stage.with_suffix(".old")
        if parked.exists() and not out_dir.exists():
            os.rename(parked, out_dir)  # failed between the two renames: the previous run goes back
        raise
    return [out_dir / name for name in files]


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

    def data(self, name: str) -> bytes:
        """The staged bytes of ``name`` (KeyError if not staged)."""
        return self._files[name]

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
        """Replace the output folder by this run as a whole (:func:`commit_folder`); ``result.json``
        is written last. Returns the paths."""
        order = [n for n in self._files if n != RESULT_FILE] + (
            [RESULT_FILE] if RESULT_FILE in self._files else [])
        return commit_folder(self.out_dir, {name: self._files[name] for name in order})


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
    from bendact_cli.spec.loading import spec_warnings

    warnings = spec_warnings()
    if warnings:  # implausible bare numbers of the spec (also printed on stderr when found)
        doc["warnings"] = warnings
    if extra:
        doc.update(extra)
    return to_jsonable(doc)
