"""Cost of the stability monitor (issue 9) on stable load paths, and the cost of locating a critical point.

1. ``verify`` of the Table 24 arch (configs/verify_table24.yaml: activation, two SLS patterns, ULS; all
   stable) with ``NewtonOptions(stability=True)`` (default) and ``stability=False``, per mesh density.
2. The core ``solve_newton`` on a stable 3-D cantilever load path (dense and sparse tangents) with
   ``stability="auto"`` and ``"off"``.
3. Locating: the Table 24 arch at q_k = 100 kN/m^2 (ULS past its bifurcation): the time to stop with the
   critical point named, against the old engine's time to fail at its step-cut limit (no monitor).

4. ``--counts``: the cost of one inertia count of the watch (``stability.critical_count`` on the tangents
   the watch counts: elastica, Bathe-Bolourchi bend, 3-D cantilevers, the ch. 6 arch) and of watched
   solves, session 7's watch against session 6's in the same process (interleaved): "before" = the
   NumPy / f2py count (K + Kᵀ temporary, f2py dsytrf, the NumPy tests on D) and leap test and the jump
   test with the frames' log always taken (``stability._sk.kernels`` off, ``bordered.SKIP_IDLE_SPINS``
   False: what session 6 ran), "after" = the compiled count and leap test (``_stability_kernel``) and
   the jump test without the frames' log when no load acts on a spin; recorded in its own RESULTS.md
   section unless ``--no-record``.

Best of REPEAT CPU times (watched and unwatched runs alternate; wall times for the critical point), BLAS threads limited to 1. Run: ``.venv/bin/python benchmarks/bench_stability.py``
(prints a Markdown table to paste into RESULTS.md); ``... bench_stability.py --counts [--no-record]``.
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
import scipy.sparse as sp  # noqa: E402
import yaml  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import _results  # noqa: E402

from bendact_cli.cli.verify import problem_from_spec  # noqa: E402
from bendact_cli.design.tied_arch import analyse_tied_arch  # noqa: E402
from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # noqa: E402
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod  # noqa: E402
from bendact_cli.mechanics.solvers import stability as stab  # noqa: E402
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


from bendact_cli.mechanics.solvers import _stability_kernel as _sk  # noqa: E402
from bendact_cli.mechanics.solvers import bordered as _bordered  # noqa: E402

_KERNELS = _sk.kernels


def _session(which: str):
    """"before": session 6's watch (NumPy / f2py count and leap test, the frames' log always taken in the
    jump test); "after": today's."""
    _sk.kernels = (lambda: None) if which == "before" else _KERNELS
    _bordered.SKIP_IDLE_SPINS = which != "before"


def _interleaved(fn, repeat: int, inner: int = 1, off_fn=None):
    """Best CPU times per call [s] of fn with session 6's and with today's watch (and of off_fn, the
    unwatched run, when given: inf otherwise), alternated."""
    best = {"before": np.inf, "after": np.inf, "off": np.inf}
    try:
        for _ in range(repeat):
            for which in ("before", "after", "off"):
                if which == "off" and off_fn is None:
                    continue
                _session(which)
                f = off_fn if which == "off" else fn
                t = time.thread_time()
                for _ in range(inner):
                    f()
                best[which] = min(best[which], (time.thread_time() - t) / inner)
    finally:
        _session("after")
    return best["before"], best["after"], best["off"]


def ch6_analysis():
    """analyse_tied_arch on the Table 28 d genome of configs/optimize_ch6.yaml (the ch. 6 analysis)."""
    from functools import partial

    from bendact_cli.cli.sweep import build_verify_problem
    from bendact_cli.spec.optimize import load_optimize_spec, resolve_optimize

    path = ROOT / "configs" / "optimize_ch6.yaml"
    spec, lines, _, base_data, base_path = load_optimize_spec(path)
    problem = resolve_optimize(spec, lines, base_data, base_path, partial(build_verify_problem, spec_path=str(path)))[0]
    lam, rho, fu_E = 1.891, 0.695, 400 / 30000
    De = 4 * np.sqrt(fu_E) / (np.pi * lam * np.sqrt(1 + rho * rho))   # eq. 91 for a CHS (test_ch6_optimize)
    pr = problem.build_problem(problem.spec_data(np.array([0.447, 0.697, De, rho, 7.26])))
    return lambda: analyse_tied_arch(pr.params, pr.load_cases, options=pr.options)


def counts(record: bool = True):
    sys.path.insert(0, str(ROOT / "tests" / "verification"))
    import test_ch3_formfinding as ch3

    def path(make, **kw):
        m = make()
        return lambda: solve_newton(m, **kw), lambda: solve_newton(m, stability="off", **kw)

    solves = {f"§3.6.1 elastica, {n} el.": path(lambda n=n: ch3.clamped_arc_model(n, ch3.L_ELASTICA), record_energy=False)
              for n in (4, 10, 20, 40)}
    solves.update({f"Bathe-Bolourchi bend, {n} el., 3 steps": path(lambda n=n: ch3.bathe_model(n), load_steps=(0.5, 0.75, 1.0))
                   for n in (4, 8)})
    solves.update({f"3-D cantilever, {n} el., 4 steps": path(lambda n=n: cantilever(n), load_steps=4) for n in (10, 20)})
    solves["ch. 6 analysis (Table 28 d genome)"] = (ch6_analysis(), None)
    # the tangents the watch counts on these paths (the last one of each)
    seen = []
    real = stab.critical_count

    def spy(K, **kw):
        seen.append(K)
        return real(K, **kw)

    stab.critical_count = spy
    tangents = {}
    try:
        for name, (fn, _) in solves.items():
            seen.clear()
            fn()
            tangents[name] = (seen[-1], len(seen))
    finally:
        stab.critical_count = real
    lines = [f"## stability watch: inertia counts (bench_stability.py --counts, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, Python "
             f"{platform.python_version()}, 1 BLAS thread, load average {os.getloadavg()[0]:.1f})", "",
             "One `stability.critical_count` (the watch's count: n₋ + n₀ of K_s, the eigenvalues of K when K_s is "
             "indefinite and K materially skew) on the last tangent each path counts, session 6's dense inertia "
             "(K + Kᵀ temporary, f2py dsytrf, fill estimate and tests on D in NumPy: the BENDACT_NO_NUMBA=1 path) "
             "against today's (one compiled call: K + Kᵀ into LAPACK's layout, the fill estimate, scipy's dsytrf "
             "through cython_lapack, the stable-case test; the same pivots bit for bit); CPU time, best of "
             "interleaved runs. Then whole watched solves with session 6's and today's watch (count, leap test, "
             "jump test), and unwatched.", "",
             "| tangent of | free DoFs | storage, fill | counts per solve | before [µs] | after [µs] | speed-up |",
             "| --- | ---: | --- | ---: | ---: | ---: | ---: |"]
    for name, (K, per_solve) in tangents.items():
        n = K.shape[0]
        fill = (K.nnz if sp.issparse(K) else np.count_nonzero(K)) / n ** 2
        inner = max(5, 60000 // n ** 2)
        b, a, _ = _interleaved(lambda: stab.critical_count(K), 25, inner)
        lines.append(f"| {name} | {n} | {'sparse' if sp.issparse(K) else 'dense'}, {100 * fill:.0f} % | {per_solve} | "
                     f"{1e6 * b:.1f} | {1e6 * a:.1f} | {b / a:.2f}x |")
    lines += ["", "| watched solve | counting, before [ms] | counting, after [ms] | solve, before [ms] | solve, after [ms] "
              "| unwatched [ms] |", "| --- | ---: | ---: | ---: | ---: | ---: |"]
    spent = [0.0]

    def timed(K, **kw):   # the CPU time the watch spends in its counts during a solve (~1 µs wrapper)
        t = time.thread_time()
        try:
            return real(K, **kw)
        finally:
            spent[0] += time.thread_time() - t

    for name, (fn, off_fn) in solves.items():
        b, a, t_off = _interleaved(fn, 3 * REPEAT, off_fn=off_fn)
        stab.critical_count = timed
        try:
            inside = {}
            for which in ("before", "after"):
                _session(which)
                best = np.inf
                for _ in range(3 * REPEAT):
                    spent[0] = 0.0
                    fn()
                    best = min(best, spent[0])
                inside[which] = best
        finally:
            stab.critical_count = real
            _session("after")
        off = f"{1e3 * t_off:.2f}" if off_fn is not None else "-"
        lines.append(f"| {name} | {1e3 * inside['before']:.3f} | {1e3 * inside['after']:.3f} | {1e3 * b:.2f} | {1e3 * a:.2f} | {off} |")
    lines += ["", "Whole solves scatter by ±5 % on this shared machine (load average above), more than the counts' "
              "share; the counting columns time the counts inside the same solves (best of the runs)."]
    text = "\n".join(lines)
    print(text)
    if record:
        _results.record_section("stability watch: inertia counts", text)


if __name__ == "__main__":
    if "--counts" in sys.argv:
        counts("--no-record" not in sys.argv)
    else:
        main()
