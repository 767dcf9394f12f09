"""Benchmark of the tied-arch engine (``bendact verify``): wall time and Newton iterations vs mesh size.

One full verify of the Table 24 arch (T0 = 11.678 kN; activation with the T1 search for perpendicular
deviators, two SLS patterns, ULS) per mesh density, plus "activation + one service case" (the job OpenSees
does in about 35 ms on this machine). Reports the error of the span a against the finest mesh.

Run: ``.venv/bin/python benchmarks/bench_verify.py [--append]`` (``--append`` adds the table to RESULTS.md).
BLAS threads are limited to 1 (small dense systems: threads only cost on this 2-core machine).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from bendact_cli.design.loads import eurocode_cases  # noqa: E402
from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch  # noqa: E402
from bendact_cli.mechanics import sections as sec  # noqa: E402

E = 30e9
MESHES = (2, 3, 4, 6, 8, 12, 16, 32)
REPEAT = 7


def params(mesh, T0=11678.0):
    I = 23.72e3 / E  # noqa: E741
    R = (I / (np.pi / 4 * (1 - 0.9**4))) ** 0.25
    s = sec.chs(2 * R, t=0.1 * R)
    rope = sec.WireRope(d=0.010)
    return TiedArchParams(4.0, E * s.I, E * s.A, E / 2.6 * s.A_shear, (1.0, 2.0, 3.0), (0.3, 0.4, 0.3),
                          cable_EA=rope.EA, cable_breaking_force=rope.breaking_force, cable_forces=(T0, T0),
                          elements_per_segment=mesh)


def timed(p, cases):
    best = np.inf
    r = None
    for _ in range(REPEAT):
        t = time.perf_counter()
        r = analyse_tied_arch(p, cases)
        best = min(best, time.perf_counter() - t)
    return best, r


def run(T0):
    cases = eurocode_cases(4.0)
    ref = analyse_tied_arch(params(64, T0)).span
    rows = []
    for m in MESHES:
        p = params(m, T0)
        t_full, r = timed(p, cases)
        t_one, r1 = timed(p, cases[:1])
        n_el = r.arch.rod_s.size - 1
        rows.append((m, n_el, r.arch.model.n_nodes, t_full * 1e3, r.newton_iterations, r.newton_steps, t_one * 1e3,
                     r1.newton_iterations, abs(r.span / ref - 1) * 100))
    head = ("| el/segment | rod elements | nodes | full verify [ms] | Newton it. | steps | activation + 1 SLS [ms] "
            "| Newton it. | error of a [%] |\n|---|---|---|---|---|---|---|---|---|")
    lines = [head] + ["| {} | {} | {} | {:.1f} | {} | {} | {:.1f} | {} | {:.4f} |".format(*row) for row in rows]
    return "\n".join(lines) + f"\n\nreference a (64 el/segment) = {ref:.6f} m\n"


def main(append: bool):
    text = (f"\n## bendact verify (bench_verify.py)\n\n{time.strftime('%Y-%m-%d')}, Python {platform.python_version()}, "
            f"numpy {np.__version__}, 1 BLAS thread, best of {REPEAT}. Table 24 arch: activation with the T1 search "
            "(augmented Newton), SLS symmetric + half span, ULS symmetric; 'activation + 1 SLS' is the job OpenSees "
            "does in ~35 ms on this machine.\n")
    for label, T0 in (("row 3, T0 = 11.678 kN (f/a = 0.08)", 11678.0), ("row 6, T0 = 23.629 kN (f/a = 0.18)", 23629.0)):
        table = run(T0)
        print(label)
        print(table)
        text += f"\n### Table 24 {label}\n\n{table}"
    text += ("\nThe cost is Python overhead per Newton iteration (~1 ms: batched element kernels, finite-difference "
             "beam tangent in one kernel call, dense solve), almost independent of the mesh below ~50 elements.\n")
    if append:
        path = Path(__file__).with_name("RESULTS.md")
        with path.open("a") as fh:
            fh.write(text)


if __name__ == "__main__":
    main("--append" in sys.argv)
