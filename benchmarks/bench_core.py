"""Benchmarks of the mechanics core (Reissner-Simo rod, Newton and dynamic relaxation).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_core.py`` — prints the tables and
replaces the "## core" section of benchmarks/RESULTS.md.

Cases: section 3.6.1 elastica (10 elements) and section 3.6.3 bending + torsion (8 elements) with
both solvers; DR cost per step against the number of elements (10..1000); Newton time per iteration.
Newton against OpenSees (run in the same process) and the cost per iteration up to 10 000 elements:
bench_newton_peer.py.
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

sys.path.insert(0, str(ROOT / "benchmarks"))
from _results import best_of, record_section  # noqa: E402
from test_ch3_formfinding import (  # noqa: E402
    H_ELASTICA, L_ELASTICA, bending_torsion_model, clamped_arc_model, twisted,
)

from bendact_cli.mechanics.solvers.dynamic_relaxation import solve_dr  # noqa: E402
from bendact_cli.mechanics.solvers.newton import solve_newton  # noqa: E402

PYELASTICA_S = {10: 6.0, 40: 9.0}    # numba Cosserat dynamics, issue #3 (this machine)
THESIS_STEPS = {"elastica": 1780, "bending_torsion": 100_000}


def elastica_rows():
    rows = []
    for n in (10, 40):
        m = clamped_arc_model(n, L_ELASTICA)
        t, r = best_of(lambda: solve_newton(m, record_energy=False))
        err = abs(r.x[1, n // 2] - H_ELASTICA) / H_ELASTICA
        rows.append((f"3.6.1 elastica, {n} el., Newton (arc start)", r.iterations, t, err,
                     "OpenSees in the same run: bench_newton_peer.py"))
        ref = r
        for mass, label in (("stiffness", "coupled mass"), ("lumped", "lumped masses, beta=10")):
            t, d = best_of(lambda: solve_dr(m, mass=mass), repeat=5 if mass == "stiffness" else 1)
            err = abs(d.x[1, n // 2] - H_ELASTICA) / H_ELASTICA
            rows.append((f"3.6.1 elastica, {n} el., DR kinetic, {label} (arc start)", d.iterations, t, err,
                         f"{PYELASTICA_S[n] / t:.1f}x faster than PyElastica; |x - x_Newton| = "
                         f"{np.abs(d.x - ref.x).max():.1e} m"))
        if n == 10:
            ms = clamped_arc_model(n, L_ELASTICA, init="straight")
            for mass, label in (("stiffness", "coupled mass"), ("lumped", "lumped masses")):
                t, d = best_of(lambda: solve_dr(ms, mass=mass), repeat=5 if mass == "stiffness" else 1)
                err = abs(d.x[1, n // 2] - H_ELASTICA) / H_ELASTICA
                rows.append((f"3.6.1 elastica, {n} el., DR kinetic, {label} (straight start, thesis)", d.iterations,
                             t, err, f"thesis {THESIS_STEPS['elastica']} steps (KE criterion only)"))
            t, d = best_of(lambda: solve_dr(m, mass="lumped", damping="viscous", viscous_damping=2e-3,
                                            max_steps=60_000), repeat=1)
            err = abs(d.x[1, n // 2] - H_ELASTICA) / H_ELASTICA
            rows.append((f"3.6.1 elastica, {n} el., DR viscous c=2e-3, lumped masses (arc start)", d.iterations, t, err,
                         d.message[:60]))
    return rows


def bending_torsion_rows():
    n = 8
    m = bending_torsion_model(n)
    t1, bent = best_of(lambda: solve_newton(m, load_steps=8, record_energy=False), repeat=3)
    m2 = twisted(m, bent, n)
    t2, res = best_of(lambda: solve_newton(m2, x0=bent.x, frames0=bent.frames, load_steps=4,
                                           record_energy=False), repeat=3)
    rows = [("3.6.3 bend (8 load steps), 8 el., Newton", bent.iterations, t1, np.nan, ""),
            ("3.6.3 twist (4 load steps), 8 el., Newton", res.iterations, t2, np.nan,
             f"dy/L = {res.x[1, n // 2] / 10:.4f}, dz/L = {res.x[2, n // 2] / 10:.4f}")]
    for mass, label in (("stiffness", "coupled mass"), ("lumped", "lumped masses")):
        t, d = best_of(lambda: solve_dr(m2, x0=bent.x, frames0=bent.frames, max_steps=400_000, mass=mass,
                                        history_every=100), repeat=3 if mass == "stiffness" else 1)
        rows.append((f"3.6.3 twist, 8 el., DR kinetic, {label} (from the bent state)", d.iterations, t, np.nan,
                     f"{d.message[:50]}; |x - x_Newton| = {np.abs(d.x - res.x).max():.1e} m; "
                     f"thesis ~{THESIS_STEPS['bending_torsion']} steps"))
    return rows


def dr_scaling_rows(steps=300):
    rows = []
    for n in (10, 30, 100, 300, 1000):
        m = clamped_arc_model(n, L_ELASTICA)
        t, _ = best_of(lambda: solve_dr(m, mass="lumped", max_steps=steps, history_every=steps), repeat=3)
        rows.append((n, t / steps * 1e6))
    return rows


def newton_scaling_rows():
    rows = []
    for n in (10, 40, 80, 200, 1000):
        m = clamped_arc_model(n, L_ELASTICA)
        t, r = best_of(lambda: solve_newton(m, record_energy=False), repeat=3)
        rows.append((n, r.iterations, t * 1e3, t / max(r.iterations, 1) * 1e3, r.success))
    return rows


def main():
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    lines = [f"## core (bench_core.py, {stamp}, {platform.machine()}, Python {platform.python_version()}, "
             f"numpy {np.__version__}, 1 BLAS thread)", "",
             "Wall times are the best of 5 (Newton) or a single run (DR) on a shared 2-core machine.", "",
             "| case | iterations / steps | wall [s] | midspan height error | note |", "|---|---|---|---|---|"]
    for name, it, t, err, note in elastica_rows() + bending_torsion_rows():
        e = "" if np.isnan(err) else f"{100 * err:.3f} %"
        lines.append(f"| {name} | {it} | {t:.4f} | {e} | {note} |")
        print(lines[-1], flush=True)
    lines += ["", "DR cost per step (elastica, kinetic damping, 300 steps):", "",
              "| elements | us / step | us / step / element |", "|---|---|---|"]
    sc = dr_scaling_rows()
    for n, us in sc:
        lines.append(f"| {n} | {us:.0f} | {us / n:.2f} |")
        print(lines[-1], flush=True)
    ns = np.array([n for n, _ in sc], float)
    us = np.array([u for _, u in sc])
    slope = np.polyfit(np.log(ns[2:]), np.log(us[2:]), 1)[0]
    fit = np.polyfit(ns, us, 1)
    lines += ["", f"Cost per step = {fit[1]:.0f} us + {fit[0]:.2f} us x elements (least squares): linear in the "
              f"number of elements, plus a fixed numpy call overhead that dominates below ~300 elements "
              f"(log-log slope 100..1000: {slope:.2f}).", "",
              "Newton (elastica, arc start, one step, analytic rod tangent; SuperLU above 150 free DoFs):", "",
              "| elements | iterations | total [ms] | per iteration [ms] | converged |", "|---|---|---|---|---|"]
    for n, it, t, per, ok in newton_scaling_rows():
        lines.append(f"| {n} | {it} | {t:.1f} | {per:.2f} | {ok} |")
        print(lines[-1], flush=True)
    lines += ["", "Steps: an explicit scheme needs O(sqrt(kappa)) steps, kappa the condition number of the "
              "mass-scaled stiffness (about 7e6 for the 10-element elastica: EA L^2/EI per element ~ 1e5), so "
              "~1e4 steps is the floor for these nearly inextensible rods; the thesis's 1780 steps stop on "
              "kinetic energy alone. Newton is the fast solver here.", ""]
    record_section("core", "\n".join(lines))

if __name__ == "__main__":
    main()
