"""Helpers shared by the benchmark scripts: best-of timing and the sections of RESULTS.md."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parent / "RESULTS.md"


def best_of(fn, repeat: int = 5):
    """(best wall time [s], last result) of ``repeat`` calls of ``fn()``."""
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def record_section(heading: str, text: str, path: Path = RESULTS) -> Path:
    """Put ``text`` (a section that starts with its ``## heading`` line) into RESULTS.md in place of
    the section whose heading line starts with ``## {heading}``, or append it; other sections are
    kept as they are."""
    old = path.read_text(encoding="utf-8") if path.exists() else "# Benchmark results\n"
    lines = old.splitlines(keepends=True)
    starts = [i for i, ln in enumerate(lines) if ln.startswith("## ")]
    mine = next((i for i in starts if lines[i].startswith(f"## {heading}")), None)
    section = text.strip("\n") + "\n"
    if mine is None:
        new = old.rstrip("\n") + "\n\n" + section
    else:
        end = next((i for i in starts if i > mine), len(lines))
        tail = "".join(lines[end:])
        new = "".join(lines[:mine]) + section + ("\n" + tail if tail else "")
    path.write_text(new, encoding="utf-8")
    return path
