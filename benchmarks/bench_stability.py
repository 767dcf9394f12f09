"""Cost of the stability monitor (issue 9) on stable load paths, and the cost of locating a critical point.

1. ``verify`` of the Table 24 arch (configs/verify_table24.yaml: activation, two SLS patterns, ULS; all
   stable) with ``NewtonOptions(stability=True)`` (default) and ``stability=False``, per mesh density.
2. The core ``solve_newton`` on a stable 3-D cantilever load path (dense and sparse tangents) with
   ``stability="auto"`` and ``"off"``.
3. Locating: the Table 24 arch at q_k = 100 kN/m^2 (ULS past its bifurcation): the time to stop with the
   critical point named, against the old engine's time to fail at its step-cut limit (no monitor).

Best of REPEAT CPU times (watched and unwatched runs alternate; wall times for the critical point), BLAS threads limited to 1. Run: ``.venv/bin/python benchmarks/bench_stability.py``
(prints a Markdown table to paste into RESULTS.md).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import yaml  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _results  # noqa: E402

from bendact_cli.cli.verify import problem_from_spec  # noqa: E402
from bendact_cli.design.tied_arch import analyse_tied_arch  # noqa: E402
from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # noqa: E402
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod  # noqa: E402
from bendact_cli.mechanics.solvers.newton import solve_newton  # noqa: E402
from bendact_cli.spec.loading import load_spec  # noqa: E402
from bendact_cli.spec.verify import VerifySpec  # noqa: E402

REPEAT = 9


def problem(tmp: Path, **changes):
    doc = yaml.safe_load((ROOT / "configs" / "verify_table24.yaml").read_text())
    for key, value in changes.items():
        d = doc
        *path, last = key.split(".")
        for k in path:
            d = d[k]
        d[last] = value
    p = tmp / "spec.yaml"
    p.write_text(yaml.safe_dump(doc))
    return problem_from_spec(load_spec(p, VerifySpec), p)


def best_of(fn, repeat=REPEAT):
    return _results.best_of(fn, repeat)


def paired(fn_on, fn_off, repeat=REPEAT):
    """Best CPU times (process_time: less sensitive than wall time to the other jobs of a shared machine)
    of two variants run alternately (a busy machine drifts between blocks of runs)."""
    t_on, t_off, r_on, r_off = np.inf, np.inf, None, None
    for _ in range(repeat):
        t = time.process_time()
        r_on = fn_on()
        t_on = min(t_on, time.process_time() - t)
        t = time.process_time()
        r_off = fn_off()
        t_off = min(t_off, time.process_time() - t)
    return t_on, r_on, t_off, r_off


def cantilever(n):
    sec = BeamSection(EA=1.0e6, GA2=4.0e5, GA3=4.0e5, GJ=80.0, EI2=100.0, EI3=150.0)
    x, F = straight_rod((0, 0, 0), (4.0, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, sec, 4.0 / n))
    b.hold(0, "all")
    b.add_load(n, force=(0.0, 3.0, 2.0))
    return b.build()


def main():
    import tempfile

    tmp = Path(tempfile.mkdtemp())
    lines = [f"## stability monitor (bench_stability.py, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"{platform.machine()}, Python {platform.python_version()}, 1 BLAS thread, best of {REPEAT})", "",
             "Stable paths. verify (design/tied_arch.py, its own engine until the migration): the watch factorises "
             "(LDLᵀ) the tangent at the path start and at each converged step, reads sign(det K) off the solve's LU "
             "at every iterate, adds K⁻¹Δf as a second right-hand side. Core (solve_newton = solve_path with no "
             "unknowns, session 4): LDLᵀ at the start and at each converged step (the last iterate's tangent when "
             "its correction was small), K⁻¹Δf as a second right-hand side, no per-iterate check outside the "
             "bisection; a large first correction (beyond 0.2 rad / 5 % of the size) halves a step unless the "
             "stiffness along it stays positive (D·K D at its quarter points).", "",
             "| case | watched CPU [s] | unwatched CPU [s] | overhead | Newton iterations (watched / unwatched) |",
             "| --- | ---: | ---: | ---: | --- |"]
    for mesh in (4, 8, 16):
        pr = problem(tmp, **{"mesh.elements_per_segment": mesh})
        off = replace(pr.options, stability=False)
        t_on, r_on, t_off, r_off = paired(lambda: analyse_tied_arch(pr.params, pr.load_cases, options=pr.options),
                                          lambda: analyse_tied_arch(pr.params, pr.load_cases, options=off))
        assert r_on.status == r_off.status == 0
        lines.append(f"| verify Table 24, {mesh} el./segment | {t_on:.3f} | {t_off:.3f} | "
                     f"{100 * (t_on / t_off - 1):+.0f} % | {r_on.newton_iterations} / {r_off.newton_iterations} |")
    for n in (20, 60):
        m = cantilever(n)
        t_on, r_on, t_off, r_off = paired(lambda: solve_newton(m, load_steps=4),
                                          lambda: solve_newton(m, load_steps=4, stability="off"))
        lines.append(f"| core cantilever, {n} el. ({6 * n} DoF, {'dense' if 6 * n <= 150 else 'sparse'}) | "
                     f"{t_on:.3f} | {t_off:.3f} | {100 * (t_on / t_off - 1):+.0f} % | "
                     f"{r_on.iterations} / {r_off.iterations} |")
    sys.path.insert(0, str(ROOT / "tests" / "verification"))
    import test_ch3_formfinding as ch3
    m = ch3.bathe_model(8)
    t_on, r_on, t_off, r_off = paired(lambda: solve_newton(m, load_steps=(0.5, 0.75, 1.0)),
                                      lambda: solve_newton(m, load_steps=(0.5, 0.75, 1.0), stability="off"))
    lines.append(f"| Bathe-Bolourchi bend, 8 el., 3 load steps (large stable corrections) | {t_on:.3f} | {t_off:.3f} | "
                 f"{100 * (t_on / t_off - 1):+.0f} % | {r_on.iterations} / {r_off.iterations} |")
    lines += ["", "Past a critical point (Table 24 arch, q_k = 100 kN/m^2, ULS case only):", "",
              "| run | wall [s] | outcome |", "| --- | ---: | --- |"]
    pr = problem(tmp, **{"loads.q_k": "100 kN/m^2", "loads.sls_patterns": []})
    t_on, r_on = best_of(lambda: analyse_tied_arch(pr.params, pr.load_cases, options=pr.options), 3)
    off = replace(pr.options, stability=False)
    t_off, r_off = best_of(lambda: analyse_tied_arch(pr.params, pr.load_cases, options=off), 3)
    lines.append(f"| watched | {t_on:.2f} | {r_on.message.split(' of the load case')[0]} |")
    lines.append(f"| unwatched | {t_off:.2f} | {r_off.message[:90]}... |")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
