"""Benchmark of `bendact optimize`: evaluations per second of the ch. 6 problem (configs/optimize_ch6.yaml)
with 1 and 2 workers on the same set of distinct genomes (no cache hits), identity of the records, and
where the time of one evaluation goes (spec validation + conversion, activation, load cases, checks).

Run: ``.venv/bin/python benchmarks/bench_optimize.py [--genomes N] [--no-record]``; prints the figures
and (unless --no-record) prints a Markdown block to paste into benchmarks/RESULTS.md. Target of the
issue: a ch. 6 run (population 25, up to 500 generations, ~12 500 analyses) under 5 minutes with 2
workers, i.e. >= 42 evaluations / s.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import sys
import time
from functools import partial
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # benchmark the checkout this script is in

from bendact_cli.design import optimize as op  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "optimize_ch6.yaml"


def ch6_problem():
    from bendact_cli.cli.sweep import build_verify_problem
    from bendact_cli.spec.optimize import load_optimize_spec, resolve_optimize

    spec, lines, _, base_data, base_path = load_optimize_spec(CONFIG)
    return resolve_optimize(spec, lines, base_data, base_path, partial(build_verify_problem, spec_path=str(CONFIG)))[0]


def breakdown(problem, genomes):
    """Mean wall time [s] per evaluation of: spec dict + validation + conversion, activation, load cases, checks."""
    from bendact_cli.design.checks import run_checks
    from bendact_cli.design.tied_arch import analyse_tied_arch

    t = {"spec": 0.0, "activation": 0.0, "load_cases": 0.0, "checks": 0.0}
    n = 0
    for g in genomes:
        t0 = time.perf_counter()
        pr = problem.build_problem(problem.spec_data(g))
        t1 = time.perf_counter()
        res = analyse_tied_arch(pr.params, pr.load_cases, options=pr.options)
        if not res.success:
            continue
        t2 = time.perf_counter()
        run_checks(res, rod_A=pr.rod_section.A, rod_W=pr.rod_section.W, rod_E=pr.rod_E, rod_fu=pr.rod_fu,
                   cable_breaking_force=pr.params.cable_breaking_force, criteria=pr.criteria,
                   rod_length=pr.params.rod_length)
        t3 = time.perf_counter()
        t["spec"] += t1 - t0
        t["activation"] += res.timings["activation"]
        t["load_cases"] += res.timings["load_cases"]
        t["checks"] += t3 - t2
        n += 1
    return {k: v / max(n, 1) for k, v in t.items()}, n


def cpu_per_evaluation(problem, genomes, passes: int = 3) -> float:
    """Least process CPU time [s] per evaluation (DesignProblem.evaluate, one BLAS thread) over ``passes``
    passes on ``genomes``: other processes on the machine lengthen wall times, much less this."""
    from bendact_cli.parallel import single_blas_thread

    single_blas_thread()
    best = float("inf")
    for _ in range(passes):
        t0 = time.process_time()
        for g in genomes:
            problem.evaluate(g)
        best = min(best, (time.process_time() - t0) / len(genomes))
    return best


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--genomes", type=int, default=48)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    problem = ch6_problem()
    genomes = op.sobol_population(args.genomes, problem.lower, problem.upper, op.generation_rng(123, 0))
    rates, recs = {}, {}
    for workers in (1, 2):
        ev = op.PopulationEvaluator(problem, workers=workers, chunk_size=2)
        try:
            # warm up (not timed: once per run): the pool started and the imports, the compiled kernels
            # loaded in every process, in process too (workers = 1 paid ~1 s of it in its timed part before)
            ev.evaluate(genomes[:2 * workers * ev.chunk_size] * (1 + 1e-9))
            busy0 = ev.analysis_time
            t0, c0 = time.perf_counter(), time.process_time()
            r, _ = ev.evaluate(genomes)
            wall, main_cpu = time.perf_counter() - t0, time.process_time() - c0
        finally:
            ev.close()
        rates[workers] = len(genomes) / wall
        recs[workers] = r
        print(f"workers={workers}: {len(genomes)} evaluations in {wall:.2f} s -> {rates[workers]:.2f} evaluations/s"
              + (f" (this process: {1e3 * main_cpu / len(genomes):.2f} ms CPU per evaluation; workers busy "
                 f"{(ev.analysis_time - busy0) / (wall * workers):.2f} of the wall time)" if workers > 1 else ""))
    print(f"2-worker scaling: {rates[2] / (2 * rates[1]):.2f} of twice the 1-worker rate")
    cpu = cpu_per_evaluation(problem, genomes)
    print(f"CPU time per evaluation in process (best of 3 passes; the noise-robust figure on a shared machine): "
          f"{1e3 * cpu:.2f} ms -> {1 / cpu:.1f} evaluations/s per core")
    same = all(a["fitness"] == b["fitness"] and a["status"] == b["status"] for a, b in zip(recs[1], recs[2]))
    print(f"records identical for 1 and 2 workers: {same}")
    statuses = [r["status"] for r in recs[1]]
    print("statuses:", {s: statuses.count(s) for s in set(statuses)})
    parts, n = breakdown(problem, genomes[:12])
    total = sum(parts.values())
    print("time per evaluation (mean of %d): " % n + ", ".join(f"{k} {1e3 * v:.1f} ms ({100 * v / total:.0f} %)"
                                                             for k, v in parts.items()))
    est = 12_500 / rates[2]
    print(f"a 12 500-analysis ch. 6 run with 2 workers: ~{est / 60:.1f} min (without cache hits)")
    if not args.no_record:
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        print("\n## optimize (bench_optimize.py, %s, %s, %d cores, Python %s, load average %.1f)\n" % (
            dt.datetime.now(dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"), platform.machine(), os.cpu_count(),
            platform.python_version(), load))
        print(f"| workers | evaluations/s |\n| --- | --- |\n| 1 | {rates[1]:.2f} |\n| 2 | {rates[2]:.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
