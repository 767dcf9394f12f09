"""Analytic consistent tangent of the Reissner-Simo element against the finite-difference one
(issue #14, goal 1), measured side by side in one run.

Run: ``.venv/bin/python benchmarks/bench_tangent.py`` — prints the tables and replaces the
"## tangent" section of benchmarks/RESULTS.md.

* element kernel: time per call of ``BeamGEM.tangent`` and ``newton.element_tangent_fd`` for
  10 .. 10 000 elements in random 3D states, and their largest relative difference;
* Newton on the section 3.6.1 elastica (10 and 40 elements, arc start) and the 3.6.2
  Bathe-Bolourchi bend (8 elements, 3 load steps) with either tangent: iterations, wall time.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "verification"))
sys.path.insert(0, str(ROOT / "tests" / "unit"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _results import best_of, record_section  # noqa: E402
from test_beam_gem_tangent import FDOnly, random_elements  # noqa: E402
from test_ch3_formfinding import L_ELASTICA, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics.solvers.newton import element_tangent_fd, solve_newton  # noqa: E402


def kernel_rows():
    rows = []
    rng = np.random.default_rng(0)
    for m in (10, 100, 1000, 10_000):
        g, state = random_elements(rng, m, 2.0, 0.1, True, False)
        ta, Ka = best_of(lambda: g.tangent(*state))
        tf, Kf = best_of(lambda: element_tangent_fd(g, *state), repeat=3)
        err = float((np.abs(Ka - Kf).max(axis=(0, 1)) / np.abs(Kf).max(axis=(0, 1))).max())
        rows.append((m, ta * 1e3, tf * 1e3, tf / ta, err))
    return rows


def newton_rows():
    import test_ch3_formfinding as ch3
    cases = [(f"3.6.1 elastica, {n} el. (arc start)", clamped_arc_model(n, L_ELASTICA), {}) for n in (10, 40)]
    cases.append(("3.6.2 Bathe-Bolourchi, 8 el., 3 steps", ch3.bathe_model(8), {"load_steps": (300 / 600, 450 / 600, 1.0)}))
    rows = []
    for name, model, kw in cases:
        fd_model = model.with_groups(tuple(FDOnly(g) for g in model.groups))
        ta, ra = best_of(lambda: solve_newton(model, record_energy=False, **kw))
        tf, rf = best_of(lambda: solve_newton(fd_model, record_energy=False, **kw))
        rows.append((name, ra.iterations, ta * 1e3, rf.iterations, tf * 1e3, np.abs(ra.x - rf.x).max()))
    return rows


def main():
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    lines = [f"## tangent (bench_tangent.py, {stamp}, {platform.machine()}, Python {platform.python_version()}, "
             f"numpy {np.__version__}, 1 BLAS thread)", "",
             "Best of 5 (analytic) / 3 (FD) on a shared 2-core machine; both columns from the same run.", "",
             "| elements | analytic [ms] | central differences [ms] | FD / analytic | max relative difference |",
             "|---|---|---|---|---|"]
    for m, ta, tf, ratio, err in kernel_rows():
        lines.append(f"| {m} | {ta:.2f} | {tf:.2f} | {ratio:.1f} | {err:.1e} |")
        print(lines[-1], flush=True)
    lines += ["", "| Newton case | iterations (analytic) | wall [ms] (analytic) | iterations (FD) | wall [ms] (FD) | "
              "max difference of x [m] |", "|---|---|---|---|---|---|"]
    for name, ia, ta, i_f, tf, dx in newton_rows():
        lines.append(f"| {name} | {ia} | {ta:.1f} | {i_f} | {tf:.1f} | {dx:.1e} |")
        print(lines[-1], flush=True)
    path = record_section("tangent", "\n".join(lines))
    print(f"recorded in {path}")

if __name__ == "__main__":
    main()
