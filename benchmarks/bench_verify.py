"""Benchmark of the tied-arch engine (``bendact verify``): engine time and Newton iterations vs mesh size.

One full verify of the Table 24 arch (T0 = 11.678 kN; activation with the T1 search for perpendicular
deviators, two SLS patterns, ULS) per mesh density, plus "activation + one service case" (the job OpenSees
does in about 35 ms on this machine). Engine time = the CPU time (``time.process_time``) of the
``analyse_tied_arch`` call (the staged engine: structure, stages, run_stages, the states read), not the CLI;
best of ``REPEAT``. Also the split of one full verify: the stage solver (``solve_path``: the Newton
iterations with its per-stage set-up) vs the rest (structure, stage list, Models, stage states). Reports
the error of the span a against the finest mesh.

Second part: the library called plainly (``analyse_tied_arch`` with numpy's default multi-threaded
OpenBLAS, no environment variable set by the caller), with the engine's scoped single-thread BLAS limit
(threadpoolctl, the default) and without it (the limit disabled: what the library did before), on a quiet
machine and with a busy second core (a CPU-burner process started by this script for the measurement);
wall time there (threads).

Run: ``.venv/bin/python benchmarks/bench_verify.py [--no-record] [--blas-only] [--no-blas]``; replaces the
"## bendact verify" section of RESULTS.md. No BLAS environment variables are set: the engine limits its
BLAS threads itself.
"""

from __future__ import annotations

import os
import platform
import subprocess
import sys
import time
from contextlib import contextmanager, nullcontext
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # benchmark the checkout this script is in

from bendact_cli.design import tied_arch as ta  # noqa: E402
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
    """(best CPU time [s] of the analysis call, result)."""
    best = np.inf
    r = None
    for _ in range(REPEAT):
        t = time.process_time()
        r = analyse_tied_arch(p, cases)
        best = min(best, time.process_time() - t)
    return best, r


def split(p, cases, repeat=REPEAT):
    """(analysis CPU [s], of it in solve_path [s]) of the best of ``repeat`` full verifies: the stage solver's
    share (Newton iterations and its own per-stage set-up) and the rest (set-up and reading the states)."""
    import functools

    from bendact_cli.mechanics import stages

    orig = stages.solve_path
    inside = [0.0]

    @functools.wraps(orig)
    def timed_solve(*a, **k):
        t = time.process_time()
        try:
            return orig(*a, **k)
        finally:
            inside[0] += time.process_time() - t

    best = (np.inf, np.inf)
    stages.solve_path = timed_solve
    try:
        for _ in range(repeat):
            inside[0] = 0.0
            t = time.process_time()
            analyse_tied_arch(p, cases)
            total = time.process_time() - t
            if total < best[0]:
                best = (total, inside[0])
    finally:
        stages.solve_path = orig
    return best


def peak_moment(r, case="uls_symmetric"):
    """Peak |M| along the rod [N m] (element end values, what the checks use) and at the Gauss points."""
    st = r.cases[case]
    return float(np.max(np.abs(st.M_ends))), float(np.max(np.abs(st.M)))


def run(T0):
    cases = eurocode_cases(4.0)
    ref_r = analyse_tied_arch(params(64, T0), cases)
    ref, ref_M = ref_r.span, peak_moment(ref_r)[0]
    rows = []
    for m in MESHES:
        p = params(m, T0)
        t_full, r = timed(p, cases)
        t_one, r1 = timed(p, cases[:1])
        n_el = r.arch.rod_s.size - 1
        M_peak, M_gauss = peak_moment(r)
        rows.append((m, n_el, r.arch.model.n_nodes, t_full * 1e3, r.newton_iterations, r.newton_steps, t_one * 1e3,
                     r1.newton_iterations, abs(r.span / ref - 1) * 100, (M_peak / ref_M - 1) * 100,
                     (M_gauss / ref_M - 1) * 100))
    head = ("| el/segment | rod elements | nodes | full verify, CPU [ms] | Newton it. | steps | activation + 1 SLS [ms] "
            "| Newton it. | error of a [%] | ULS peak M: nodes [%] | Gauss points [%] |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head] + ["| {} | {} | {} | {:.1f} | {} | {} | {:.1f} | {} | {:.4f} | {:+.3f} | {:+.3f} |".format(*row)
                      for row in rows]
    tot, sp = split(params(8, T0), cases)
    return "\n".join(lines) + (f"\n\nreference (64 el/segment): a = {ref:.6f} m, ULS symmetric peak |M| = "
                                f"{ref_M:.2f} N m (element end values). 8 el/segment full verify: {1e3 * tot:.1f} ms "
                                f"CPU, of it {1e3 * sp:.1f} ms ({100 * sp / tot:.0f} %) in the stage solver "
                                f"(solve_path: Newton iterations and its per-stage set-up), {1e3 * (tot - sp):.1f} ms "
                                "building the structure, the stages and their Models and reading the states.\n")


@contextmanager
def busy_second_core(on: bool):
    """A CPU-burner process (a Python busy loop) while the block runs, ended by its pid."""
    if not on:
        yield
        return
    proc = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    try:
        time.sleep(0.3)
        yield
    finally:
        proc.terminate()
        proc.wait()


def blas_threads() -> int:
    from threadpoolctl import threadpool_info

    return max((i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"), default=1)


def run_blas(repeat=REPEAT):
    """Plain library calls: engine limit (default) vs no limit, quiet vs busy second core."""
    cases = eurocode_cases(4.0)
    limit = ta._blas_limit
    rows = []
    for mesh in (8, 16):
        p = params(mesh)
        analyse_tied_arch(p, cases)  # warm-up (imports, threadpoolctl's library scan)
        for busy in (False, True):
            res = {}
            for label, ctx in (("engine limit (default)", limit), ("threaded BLAS (no limit)", nullcontext)):
                ta._blas_limit = ctx
                try:
                    with busy_second_core(busy):
                        ts = []
                        for _ in range(repeat):
                            t = time.perf_counter()
                            analyse_tied_arch(p, cases)
                            ts.append(time.perf_counter() - t)
                finally:
                    ta._blas_limit = limit
                res[label] = (min(ts) * 1e3, float(np.median(ts)) * 1e3)
            a, b = res["engine limit (default)"], res["threaded BLAS (no limit)"]
            rows.append((mesh, "busy" if busy else "quiet", a[0], a[1], b[0], b[1], b[1] / a[1]))
    head = ("| el/segment | second core | engine limit: best [ms] | median [ms] | threaded BLAS: best [ms] | "
            "median [ms] | slow-down (medians) |\n|---|---|---|---|---|---|---|")
    lines = [head] + ["| {} | {} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {:.1f}x |".format(*r) for r in rows]
    return "\n".join(lines) + "\n"


def main(record: bool, blas_only: bool = False, blas: bool = True):
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    text = (f"## bendact verify (bench_verify.py, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
            f"{platform.machine()}, Python {platform.python_version()}, numpy {np.__version__})\n\n"
            f"{os.cpu_count()} cores, load average {load:.1f} at the start (shared machine), BLAS threads by default "
            f"{blas_threads()}. Table 24 arch on the staged engine (analyse_tied_arch): activation with the T1 "
            "search (perpendicular deviators), erection, SLS symmetric + half span, ULS symmetric; engine time = "
            f"CPU time of the analysis call, best of {REPEAT}; 'activation + 1 SLS' is the job OpenSees does in "
            "~35 ms on this machine.\n")
    if not blas_only:
        for label, T0 in (("row 3, T0 = 11.678 kN (f/a = 0.08)", 11678.0),
                          ("row 6, T0 = 23.629 kN (f/a = 0.18)", 23629.0)):
            table = run(T0)
            print(label)
            print(table)
            text += f"\n### Table 24 {label}\n\n{table}"
        text += ("\nThe cost is Python overhead per Newton iteration and per stage (batched element kernels, "
                 "dense solves of ~10^2 unknowns), almost independent of the mesh below ~50 elements.\n")
    if blas:
        table = run_blas()
        print(table)
        text += ("\n### The library called plainly: BLAS threads (Table 24 row 3, full verify)\n\n"
                 "`analyse_tied_arch` without any caller-side BLAS setting; wall time. 'engine limit' = the default "
                 "since session 3 (threadpoolctl limits BLAS to one thread inside the call); 'threaded BLAS' = the "
                 "limit disabled (numpy's OpenBLAS with its default threads). 'busy' = a CPU-burner process on the "
                 "other core during the measurement.\n\n" + table)
    if record:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _results import record_section

        record_section("bendact verify", text)


if __name__ == "__main__":
    main("--no-record" not in sys.argv, "--blas-only" in sys.argv, "--no-blas" not in sys.argv)
