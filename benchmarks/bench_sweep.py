"""Benchmark of `bendact sweep`: the Fig. 48 grid (20 x 40 = 800 tied-arch activations) with 1 and 2
workers, identity of the two tables, and a profile of where the time of one point goes.

Run: ``.venv/bin/python benchmarks/bench_sweep.py [--points N] [--no-record]``; appends a section to
benchmarks/RESULTS.md (target: under 60 s with 2 workers on the 2-core machine).
"""

from __future__ import annotations

import argparse
import cProfile
import datetime as dt
import io
import os
import platform
import pstats
import time
from pathlib import Path

import numpy as np

from _results import record_section
from bendact_cli.design import sweep as sw
from bendact_cli.spec.sweep import load_sweep_spec, resolve_sweep

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "configs" / "sweep_fig48.yaml"


def problem(points: int | None):
    spec, lines, _ = load_sweep_spec(CONFIG)
    pb = resolve_sweep(spec, lines, CONFIG)
    if points is not None and points < pb.n_points:  # a smaller grid with the same ranges
        n_lam = max(2, int(round(np.sqrt(points / 2))))
        n_fa = max(2, points // n_lam)
        axes = (sw.GridAxis("rod_slenderness", np.linspace(0.2, 2.5, n_lam)),
                sw.GridAxis("rise_to_span", np.linspace(0.01, 0.2, n_fa)))
        pb = sw.SweepProblem(pb.evaluator, axes, pb.fixed, pb.record, pb.limits, pb.chunk_size)
    return pb


def profile_points(pb, n=40):
    idx = np.linspace(0, pb.n_points - 1, n).astype(int)
    pts = pb.point_values(idx)
    prof = cProfile.Profile()
    prev = sw.set_blas_threads(1)
    t0 = time.perf_counter()
    prof.enable()
    for j in range(n):
        pb.evaluator.evaluate_point({**pb.fixed, **{k: float(v[j]) for k, v in pts.items()}}, pb.record)
    prof.disable()
    wall = time.perf_counter() - t0
    sw._restore_blas_threads(prev)
    stream = io.StringIO()
    stats = pstats.Stats(prof, stream=stream)
    stats.sort_stats("tottime").print_stats(8)
    rows = []
    for (file, line, func), (cc, nc, tt, ct, callers) in sorted(stats.stats.items(), key=lambda kv: -kv[1][2])[:6]:
        rows.append((f"self {Path(file).name}:{func}", tt / wall))
    phases = {"tied_arch.py:build_tied_arch": "model build", "tied_arch.py:tangent": "tangent (FD, element-vectorised)",
              "tied_arch.py:internal": "internal forces", "tied_arch.py:_constraints": "perpendicularity/f-a constraints",
              "tied_arch.py:state_of": "post-processing", "_linalg.py:solve": "linear solves (numpy)",
              "_basic.py:solve": "linear solves (scipy)", "tied_arch.py:_newton": "Newton total"}
    for (file, line, func), (cc, nc, tt, ct, callers) in stats.stats.items():
        key = f"{Path(file).name}:{func}"
        if key in phases:
            rows.append((f"cumulative {phases[key]} ({key}, {nc} calls)", ct / wall))
    return wall / n, rows


def _spin(n: int) -> float:
    t0 = time.perf_counter()
    x = 0
    for i in range(n):
        x += i * i % 7
    return time.perf_counter() - t0


def available_parallelism(n: int = 3_000_000) -> float:
    """Speed-up of two busy processes over one (2.0 on an idle 2-core machine): how much of the second
    core the other jobs on the machine leave us."""
    from concurrent.futures import ProcessPoolExecutor

    one = _spin(n)
    with ProcessPoolExecutor(2) as pool:
        t0 = time.perf_counter()
        list(pool.map(_spin, [n, n]))
        two = time.perf_counter() - t0
    return 2.0 * one / two


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--points", type=int, default=None, help="smaller grid (default: the 800 points of Fig. 48)")
    parser.add_argument("--no-record", action="store_true", help="do not append to RESULTS.md")
    args = parser.parse_args()
    pb = problem(args.points)
    par = available_parallelism()
    print(f"available parallelism (2 busy processes vs 1): {par:.2f} (2.0 = both cores free)")
    print(f"Fig. 48 grid: {pb.shape} = {pb.n_points} points, chunk size {pb.resolved_chunk_size()}")
    times, results = {}, {}
    for workers in (1, 2):
        t0 = time.perf_counter()
        res = sw.run_sweep(pb, workers=workers)
        times[workers] = time.perf_counter() - t0
        results[workers] = res
        print(f"  workers={workers}: {times[workers]:.1f} s ({res.n_ok} ok, {res.n_failed} failed), "
              f"sum of chunk times {res.timings['evaluation_cpu_sum']:.1f} s")
    identical = all(np.array_equal(results[1].values[q], results[2].values[q], equal_nan=True) for q in pb.record)
    print(f"  tables identical for 1 and 2 workers: {identical}")
    per_point, rows = profile_points(pb)
    print(f"  profile of 40 points: {per_point * 1e3:.1f} ms per point; top self-time:")
    for name, share in rows:
        print(f"    {share:6.1%}  {name}")
    if not args.no_record:
        path = ROOT / "benchmarks" / "RESULTS.md"
        lines = [
            f"\n## sweep ({dt.date.today().isoformat()}, {platform.processor() or platform.machine()}, "
            f"{os.cpu_count()} cores, Python {platform.python_version()})\n",
            f"Fig. 48 grid ({pb.shape[0]} x {pb.shape[1]} = {pb.n_points} tied-arch activations, configs/sweep_fig48.yaml):\n",
            "| workers | wall time [s] | points ok | target |",
            "| --- | --- | --- | --- |",
        ]
        for w in (1, 2):
            lines.append(f"| {w} | {times[w]:.1f} | {results[w].n_ok}/{pb.n_points} | {'< 60 s' if w == 2 else ''} |")
        lines.append(f"\nTables identical for 1 and 2 workers: {identical}. Speed-up {times[1] / times[2]:.2f}x.")
        lines.append(f"\nWhere the time goes ({per_point * 1e3:.0f} ms per point, cProfile self time of 40 points):\n")
        lines += [f"- {share:.1%} `{name}`" for name, share in rows]
        lines.append("\nEach point: build the arch model, activation by the bordered Newton method (phase A to a "
                     "guessed T0 with the perpendicularity unknowns, phase B continuation on f/a), post-processing. "
                     "Pool start-up and pickling are below 1 s; OpenBLAS is limited to one thread per process "
                     "(threaded BLAS on these small systems made the sweep 2-8x slower on the shared machine).\n")
        load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
        lines.insert(1, f"Machine load average at the end of the run: {load:.1f}; available parallelism measured "
                        f"before the run (two busy processes vs one): {par:.2f} of 2.0 (other jobs share the "
                        "2 cores; the 2-worker speed-up cannot exceed it).\n")
        record_section("sweep", "\n".join(lines), path)
        print(f"recorded in {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
