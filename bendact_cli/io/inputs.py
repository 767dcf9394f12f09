"""Bounded reading of input files (specs, ``nodes_csv``, ``base.spec``, ``design_json``, checkpoints).

Every input a user names is read through :func:`read_input_text`, which refuses what would hang or
exhaust the machine before reading it: a path that is not a regular file (``/dev/zero``,
``/dev/urandom``, a FIFO, a folder), a file larger than its limit (read at most ``limit + 1``
bytes, so a file that grows while being read is still bounded) and content that is not UTF-8 text
(a binary file).  Errors are :class:`~bendact_cli.errors.SpecError` naming the key that gave the
path, exit code 2.

Limits (bytes): specs 1 MB (and 50 000 values or lines, spec/loading.py), tables (``nodes_csv``) 64 MB, JSON documents (``design_json``) 64 MB,
sweep checkpoints 512 MB.  The shipped configs are below 5 kB; a formfind ``nodes.csv`` of 100 000
nodes is about 20 MB.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from bendact_cli.errors import SpecError

MAX_SPEC_BYTES = 1024 * 1024
MAX_TABLE_BYTES = 64 * 1024 * 1024
MAX_JSON_BYTES = 64 * 1024 * 1024
MAX_CHECKPOINT_BYTES = 512 * 1024 * 1024


def _size_text(n: int) -> str:
    return f"{n / 1024 / 1024:g} MB" if n >= 1024 * 1024 else f"{n / 1024:g} kB"


def read_input_bytes(path: str | Path, *, limit: int, what: str, key: str | None = None,
                     line: int | None = None) -> bytes:
    """The bytes of the regular file ``path`` (at most ``limit``); raises SpecError otherwise.

    ``what`` names the input in messages ("spec file", "nodes_csv", ...); ``key``/``line`` are the
    spec key (and its YAML line) that gave the path.
    """
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise SpecError(f"{what} not found: {path}", key=key, line=line) from None
    except IsADirectoryError:
        raise SpecError(f"{what} {path} is a folder, not a file", key=key, line=line) from None
    except OSError as exc:
        raise SpecError(f"cannot read {what} {path}: {exc.strerror or exc}", key=key, line=line) from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise SpecError(f"{what} {path} is a folder, not a file", key=key, line=line)
        if not stat.S_ISREG(info.st_mode):
            # a device (/dev/zero, /dev/urandom), FIFO or socket: it may never end
            raise SpecError(f"{what} {path} is not a regular file", key=key, line=line)
        if info.st_size > limit:
            raise SpecError(f"{what} {path} is {_size_text(info.st_size)}, more than the limit of "
                            f"{_size_text(limit)}", key=key, line=line)
        chunks, total = [], 0
        while total <= limit:
            try:
                chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            except OSError as exc:
                raise SpecError(f"cannot read {what} {path}: {exc.strerror or exc}", key=key, line=line) from None
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > limit:
            raise SpecError(f"{what} {path} is more than the limit of {_size_text(limit)}", key=key, line=line)
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_input_text(path: str | Path, *, limit: int, what: str, key: str | None = None,
                    line: int | None = None) -> str:
    """:func:`read_input_bytes` decoded as UTF-8; binary content is refused (SpecError)."""
    data = read_input_bytes(path, limit=limit, what=what, key=key, line=line)
    if b"\x00" in data:
        raise SpecError(f"{what} {Path(path)} is a binary file, not text", key=key, line=line)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"{what} {Path(path)} is not UTF-8 text (byte {exc.start})", key=key, line=line) from None
    return text.removeprefix("\ufeff")
