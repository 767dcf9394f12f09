"""Benchmark of the Dask scale-out (issue 16): where the chunks of `bendact sweep` / `bendact optimize`
run and what it costs.

1. Scheduler overhead per task: trivial tasks through ``parallel.Runner`` on a local cluster.
2. Throughput of the ch. 6 problem's analyses (``optimize_ch6.yaml``: activation to f/a = 6 % with the
   T1 and T0 unknowns + 3 load cases + checks) on the same distinct genomes, in chunks of 2:
   in process, a process pool of 2, a Dask local cluster of 2, and 2 + 2 workers (a local cluster of 2
   plus a second `dask worker --nworkers 2` group joining its scheduler, as a second machine would).
   The records are compared: identical for every target.
3. Peak resident memory of the client process (scheduler included, as with --cluster local:N) for an
   analytical sweep of 10^4 and 10^5 points on a local cluster of 2, and the extrapolation to 10^6.

Run: ``.venv/bin/python benchmarks/bench_cluster.py [--genomes N] [--no-record]`` (needs the
'cluster' extra). On this 2-core machine a third and fourth worker compete for the same two cores:
2 + 2 measures the scheduler's handling of more workers, not more speed.
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import platform
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _results import record_section  # noqa: E402
from bench_optimize import ch6_problem  # noqa: E402

from bendact_cli.design import optimize as op  # noqa: E402
from bendact_cli.parallel import Compute, Runner  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent


def overhead_per_task(n_tasks: int = 2000) -> float:
    import distributed

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                                  silence_logs=50) as cluster:
        with Runner(Compute(scheduler=cluster.scheduler_address)) as runner:
            list(runner.unordered(abs, ((i, (-i,)) for i in range(50))))  # warm-up
            t = time.perf_counter()
            n = sum(1 for _ in runner.unordered(abs, ((i, (-i,)) for i in range(n_tasks))))
            return (time.perf_counter() - t) / n


def genomes(problem, n: int, seed: int = 11) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return problem.lower + rng.random((n, problem.n_genes)) * (problem.upper - problem.lower)


def throughput(problem, gens, compute: Compute, extra_workers: int = 0) -> tuple[float, list]:
    """(evaluations per second, records) of ``gens`` on ``compute`` (pool/cluster warmed first)."""
    import distributed

    cluster = proc = None
    if compute.local_cluster is not None:
        cluster = distributed.LocalCluster(n_workers=compute.local_cluster, threads_per_worker=1, processes=True,
                                           dashboard_address=":0", silence_logs=50)
        compute = Compute(scheduler=cluster.scheduler_address)
        if extra_workers:
            proc = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", cluster.scheduler_address,
                                     "--nworkers", str(extra_workers), "--nthreads", "1", "--no-dashboard"],
                                    stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            with distributed.Client(cluster.scheduler_address, set_as_default=False) as c:
                c.wait_for_workers(2 + extra_workers, timeout=60)
    try:
        ev = op.PopulationEvaluator(problem, chunk_size=2, compute=compute)
        with ev:
            ev.evaluate(genomes(problem, 4, seed=99))  # start the pool / import the engine on the workers
            t = time.perf_counter()
            recs, _ = ev.evaluate(gens)
            wall = time.perf_counter() - t
        return len(gens) / wall, recs
    finally:
        if proc is not None:
            proc.terminate()
            proc.wait(timeout=30)
        if cluster is not None:
            cluster.close()


RSS_SCRIPT = textwrap.dedent("""
    import resource, sys, yaml
    from pathlib import Path
    from typer.testing import CliRunner
    from bendact_cli.cli.app import app
    n_side = int(sys.argv[1]); out = Path(sys.argv[2])
    spec = {"name": "rss", "base": {"kind": "analytical",
            "fixed": {"shape_factor": 0.33, "E": "30 GPa", "fu": "400 MPa", "omega": 0}},
            "parameters": [{"name": "inflexion_angle", "start": 0.002, "stop": 0.4, "num": n_side},
                           {"name": "rod_slenderness", "start": 0.5, "stop": 3.0, "num": 100}],
            "record": ["utilisation", "axial_term", "bending_term", "axial_share"], "chunk_size": 500}
    path = out / "spec.yaml"; path.write_text(yaml.safe_dump(spec))
    res = CliRunner().invoke(app, ["sweep", str(path), "--out", str(out / "o"), "--no-figures", "--yes",
                                   *sys.argv[3:]])
    assert res.exit_code == 0, res.output
    print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
""")


def client_peak_rss_mb(n_points: int, options: list[str], tmp: Path) -> float:
    tmp.mkdir(parents=True, exist_ok=True)
    out = subprocess.run([sys.executable, "-c", RSS_SCRIPT, str(n_points // 100), str(tmp), *options],
                         capture_output=True, text=True, check=True, cwd=ROOT)
    return int(out.stdout.strip().splitlines()[-1]) / 1024.0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--genomes", type=int, default=40)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    load0 = os.getloadavg()[0]
    per_task = overhead_per_task()
    print(f"scheduler overhead per task: {per_task * 1e3:.2f} ms")
    problem = ch6_problem()
    gens = genomes(problem, args.genomes)
    rows, ref = [], None
    for label, compute, extra in (("in process (--workers 1)", Compute(workers=1), 0),
                                  ("process pool (--workers 2)", Compute(workers=2), 0),
                                  ("Dask local cluster, 2 workers", Compute(local_cluster=2), 0),
                                  ("Dask, 2 + 2 workers (second worker group)", Compute(local_cluster=2), 2)):
        rate, recs = throughput(problem, gens, compute, extra)
        same = ref is None or [r["fitness"] for r in recs] == [r["fitness"] for r in ref]
        ref = ref or recs
        rows.append((label, rate, same))
        print(f"{label}: {rate:.1f} evaluations/s, records identical: {same}")
    rss = {}
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        for n in (10_000, 100_000):
            rss[n] = (client_peak_rss_mb(n, ["--workers", "1"], Path(d) / f"w{n}"),
                      client_peak_rss_mb(n, ["--cluster", "local:2"], Path(d) / f"c{n}"))
            print(f"{n} points: client peak RSS {rss[n][0]:.0f} MB in process, {rss[n][1]:.0f} MB with --cluster local:2")
    slope = (rss[100_000][1] - rss[10_000][1]) / 90_000
    est = rss[100_000][1] + slope * 900_000
    load1 = os.getloadavg()[0]
    text = [f"## cluster (bench_cluster.py, {dt.datetime.now(dt.timezone.utc):%Y-%m-%d %H:%M} UTC, "
            f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}, load average "
            f"{load0:.1f} -> {load1:.1f})", "",
            f"Scheduler overhead per task (trivial tasks, local cluster of 2): {per_task * 1e3:.2f} ms.", "",
            f"ch. 6 problem, {len(gens)} distinct genomes in chunks of 2 (activation to f/a = 6 % + 3 load cases "
            "+ checks), pool / cluster started and warmed before timing:", "",
            "| where | evaluations / s | records identical to in-process |", "| --- | ---: | --- |"]
    text += [f"| {label} | {rate:.1f} | {'yes' if same else 'NO'} |" for label, rate, same in rows]
    text += ["", "Client peak RSS (scheduler in the client process, as with `--cluster local:N`), analytical sweep "
             "in chunks of 500 points:", "", "| points | in process [MB] | --cluster local:2 [MB] |",
             "| ---: | ---: | ---: |"]
    text += [f"| {n:,} | {a:.0f} | {b:.0f} |" for n, (a, b) in rss.items()]
    text += ["", f"Extrapolated to 10^6 points: ~{est:.0f} MB ({slope * 1024:.2f} KB per point: the result "
             "table and grid.csv rows; the chunks in flight are bounded at 4 per worker)."]
    block = "\n".join(text)
    print(block)
    if not args.no_record:
        record_section("cluster", block)


if __name__ == "__main__":
    main()
