"""Benchmark of the archgen engine (design/archgen.py): direct designs, constrained roots, and the
many-designs loop that sweeps and the GA will run.

Run: ``.venv/bin/python benchmarks/bench_archgen.py [--no-record]``; appends a section to
benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import datetime as dt
import platform
import time
from pathlib import Path

import numpy as np

from bendact_cli.design.archgen import ArchParameters, ArchProblem, check_geometry, generate_arch

ROOT = Path(__file__).resolve().parent.parent
DEG = np.pi / 180
EI = 1 / np.pi**2


def table12():
    return ArchParameters(phi=np.array([-15, -7.5, -7.5, -15]) * DEG, alpha=np.array([-70, -95, 275, -60]) * DEG,
                          theta_prev=np.array([30, 10, -2.5, -15]) * DEG, k0=np.sin(20 * DEG), EI=np.full(5, EI))


def many_sections(n):
    """A smooth n-section perpendicular arch (direct method)."""
    theta0 = 40 * DEG
    phi = np.full(n - 1, -40 * DEG / n)
    th = np.linspace(theta0 * 0.8, -theta0 * 0.8, n - 1)
    return ArchProblem(n, "none", dict(phi=phi, theta_prev=th, k0=np.sin(theta0 / 2), EI=[EI]),
                       constraints=(("perpendicular_deviators", None),))


def table21():
    return ArchProblem(5, "odd", dict(phi=np.array([-15, -7.5]) * DEG, alpha=np.array([-60, -80]) * DEG,
                                      k0=np.sin(20 * DEG), EI=[EI, np.nan, np.nan]),
                       constraints=(("perpendicular_deviators", None), ("equal_projected_spacing", None)))


def timeit(fn, repeat):
    fn()
    t0 = time.perf_counter()
    for _ in range(repeat):
        fn()
    return (time.perf_counter() - t0) / repeat


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--no-record", action="store_true")
    args = parser.parse_args()
    d12 = generate_arch(table12(), 2, check=False)
    d50 = generate_arch(many_sections(50), 2, check=False)
    rows = [
        ("direct, Table 12 (n = 5), 101 points/section", timeit(lambda: generate_arch(table12()), 200)),
        ("direct, Table 12, 2 points/section (sweep use)", timeit(lambda: generate_arch(table12(), 2), 500)),
        ("perpendicular, n = 50, 101 points/section", timeit(lambda: generate_arch(many_sections(50)), 20)),
        ("constrained, Table 21 (2 unknowns, hybr)", timeit(lambda: generate_arch(table21()), 20)),
        # the drawn-geometry check (issue 9) that every result above includes
        ("direct, Table 12, 2 points/section, unchecked (check=False)",
         timeit(lambda: generate_arch(table12(), 2, check=False), 500)),
        ("check_geometry alone, Table 12", timeit(lambda: check_geometry(d12), 200)),
        ("check_geometry alone, n = 50", timeit(lambda: check_geometry(d50), 20)),
    ]
    lines = [f"| {name} | {t * 1e3:.3f} ms |" for name, t in rows]
    text = "\n".join(lines)
    print(text)
    if not args.no_record:
        head = (f"\n## archgen ({dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC, "
                f"{platform.processor() or platform.machine()}, Python {platform.python_version()})\n\n"
                "| case | time per design |\n| --- | --- |\n")
        with open(ROOT / "benchmarks" / "RESULTS.md", "a") as fh:
            fh.write(head + text + "\n")


if __name__ == "__main__":
    main()
