"""Benchmark of a whole `bendact optimize` run (issue #14 goal 4: >= 200 ch. 6 analyses / s on 2 cores):
where the wall time of the run goes besides the analyses.

Each measurement is one fresh process running ``optimize_command`` (the CLI's body) on the ch. 6 config
(``configs/optimize_ch6.yaml``, its generations capped by ``--generations``; ``--full``: the whole run,
425 generations with seed 1) with ``--no-figures``, with timers wrapped around the evaluator's
``evaluate`` (one call per generation), ``Checkpoint.save`` and the GA loop. Per run it gives:

- wall time of the run (GA loop) and analyses / s of the run;
- the workers' busy share: summed wall time of the analyses (worker side) / (workers x run wall);
- the main process's CPU per generation outside ``evaluate`` (GA operators, records, progress,
  checkpoints: while it runs, the workers have nothing to do) and inside ``evaluate`` (with workers:
  the pipe traffic; with 1 worker it is the analyses themselves);
- the time the workers wait at the generation barrier: worker-seconds idle inside ``evaluate`` (a worker
  done with the generation's chunks waits for the slowest one), per generation;
- the checkpoint cost on the main thread (``Checkpoint.save``) per generation, and the start (set-up
  to the first generation's analyses, i.e. the initial population);
- the CPU time of main + workers per analysis (noise-robust on a shared machine, unlike the wall times).

``--root PATH`` benchmarks another checkout (the same script, e.g. a copy of main) and ``--interleave``
alternates this checkout and that one run by run. Run: ``.venv/bin/python benchmarks/bench_optimize_run.py
[--generations 60] [--repeats 3] [--workers 1 2] [--full] [--root /tmp/s8_base --interleave] [--no-record]``;
prints a table and (unless --no-record) records it as a section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CONFIG = ROOT / "configs" / "optimize_ch6.yaml"


# ---------------------------------------------------------------------------------------------- child
def child(root: Path, spec: Path, workers: int, out: Path) -> dict:
    """One run of ``optimize_command`` in this (fresh) process, timed from the inside."""
    import resource

    sys.path.insert(0, str(root))
    from bendact_cli.cli import optimize as cli_opt
    from bendact_cli.design import optimize as op

    calls, saves, loop = [], [], {}
    evaluate = op.PopulationEvaluator.evaluate

    def timed_evaluate(self, genomes):
        t0, c0, busy0, n0 = time.perf_counter(), time.process_time(), self.analysis_time, self.n_analysed
        out = evaluate(self, genomes)
        calls.append({"t0": t0, "c0": c0, "t1": time.perf_counter(), "cpu": time.process_time() - c0,
                      "busy": self.analysis_time - busy0, "new": self.n_analysed - n0, "workers": self.workers})
        return out

    save = cli_opt.Checkpoint.save

    def timed_save(self, *a, **k):
        t0, c0 = time.perf_counter(), time.process_time()
        save(self, *a, **k)
        saves.append((time.perf_counter() - t0, time.process_time() - c0))

    def timed(fn):
        def run(*a, **k):
            loop["t0"], loop["c0"] = time.perf_counter(), time.process_time()
            try:
                return fn(*a, **k)
            finally:
                loop["t1"], loop["c1"] = time.perf_counter(), time.process_time()
        return run

    op.PopulationEvaluator.evaluate = timed_evaluate
    cli_opt.Checkpoint.save = timed_save
    op.run_thesis_ga = timed(op.run_thesis_ga)
    op.run_nsga2 = timed(op.run_nsga2)
    t0 = time.perf_counter()
    code = cli_opt.optimize_command(spec, out, workers, False, None, False, True)
    total = time.perf_counter() - t0
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    doc = json.loads((out / "result.json").read_text())
    gens = [c for c in calls if c["new"]]
    wall = loop["t1"] - loop["t0"]
    in_eval_wall = sum(c["t1"] - c["t0"] for c in calls)
    in_eval_cpu = sum(c["cpu"] for c in calls)
    main_cpu = loop["c1"] - loop["c0"]
    n = sum(c["new"] for c in calls)
    w = max(1, workers)
    # the first generation apart: it starts the pool and warms the workers (imports, compiled kernels)
    barrier = sum(w * (c["t1"] - c["t0"]) - c["busy"] for c in gens[1:]) if workers > 1 else 0.0
    ng = len(calls)
    start_wall, start_cpu = calls[0]["t0"] - loop["t0"], calls[0]["c0"] - loop["c0"]
    return {"exit_code": code, "generations": ng, "analyses": n, "wall": wall, "total": total,
            "rate": n / wall, "busy_share": sum(c["busy"] for c in calls) / (w * wall),
            "main_cpu_outside_ms": 1e3 * (main_cpu - in_eval_cpu - start_cpu) / ng,
            "main_wall_outside_ms": 1e3 * (wall - in_eval_wall - start_wall) / ng,
            "main_cpu_inside_ms": 1e3 * in_eval_cpu / ng,
            "barrier_ms": 1e3 * barrier / max(len(gens) - 1, 1),
            "first_generation_s": calls[0]["t1"] - calls[0]["t0"],
            "save_wall_ms": 1e3 * sum(s[0] for s in saves) / max(len(saves), 1),
            "save_cpu_ms": 1e3 * sum(s[1] for s in saves) / max(len(saves), 1),
            "start_s": start_wall, "start_cpu_s": start_cpu,
            "cpu_per_analysis_ms": 1e3 * (main_cpu + children.ru_utime + children.ru_stime) / max(n, 1),
            "best_fitness": doc["summary"]["best_fitness"]["value"], "status": doc["status"]}


# ---------------------------------------------------------------------------------------------- parent
def spec_file(folder: Path, generations: int | None) -> Path:
    import yaml

    data = yaml.safe_load(CONFIG.read_text())
    if generations is not None:
        data["algorithm"]["max_generations"] = int(generations)
    # the full run under the config's own name: its output folders compare byte for byte (but timings)
    path = folder / (f"ch6_{generations}.yaml" if generations else CONFIG.name)
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def measure(root: Path, spec: Path, workers: int, folder: Path, tag: str) -> dict:
    out = folder / f"out_{tag}_{workers}_{time.monotonic_ns()}"
    env = {**os.environ, "PYTHONPATH": str(root)}
    proc = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--child", str(root), str(spec),
                           str(workers), str(out)], capture_output=True, text=True, env=env, cwd=str(root))
    if proc.returncode != 0:
        raise SystemExit(f"child run failed ({root}, {workers} workers):\n{proc.stderr[-3000:]}")
    return {**json.loads(proc.stdout.strip().splitlines()[-1]), "out": str(out)}


COLUMNS = [("wall [s]", "wall", "{:.1f}"), ("analyses/s", "rate", "{:.0f}"), ("busy share", "busy_share", "{:.2f}"),
           ("main CPU/gen outside evaluate [ms]", "main_cpu_outside_ms", "{:.2f}"),
           ("main wall/gen outside evaluate [ms]", "main_wall_outside_ms", "{:.2f}"),
           ("main CPU/gen in evaluate [ms]", "main_cpu_inside_ms", "{:.2f}"),
           ("barrier wait/gen after the first [worker-ms]", "barrier_ms", "{:.1f}"),
           ("first generation [s]", "first_generation_s", "{:.2f}"),
           ("checkpoint save, main thread [ms wall / CPU]", None, None), ("start: GA loop to first evaluate [s]", "start_s", "{:.2f}"),
           ("start, main CPU [s]", "start_cpu_s", "{:.2f}"),
           ("CPU/analysis, main + workers [ms]", "cpu_per_analysis_ms", "{:.2f}")]


def row(label: str, r: dict) -> str:
    cells = [label]
    for _, key, fmt in COLUMNS:
        cells.append(f"{r['save_wall_ms']:.2f} / {r['save_cpu_ms']:.2f}" if key is None else fmt.format(r[key]))
    return "| " + " | ".join(cells) + " |"


def main() -> int:
    if len(sys.argv) > 1 and sys.argv[1] == "--child":
        root, spec, workers, out = Path(sys.argv[2]), Path(sys.argv[3]), int(sys.argv[4]), Path(sys.argv[5])
        print(json.dumps(child(root, spec, workers, out)))
        return 0
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--generations", type=int, default=60, help="cap of the generations (default 60)")
    ap.add_argument("--full", action="store_true", help="the whole ch. 6 run (max 500, stops at 425)")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--root", type=Path, default=None, help="another checkout to benchmark")
    ap.add_argument("--interleave", action="store_true", help="alternate this checkout and --root run by run")
    ap.add_argument("--keep", action="store_true", help="keep the output folders (to compare them)")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    roots = [("this", ROOT)]
    if args.root is not None:
        roots = ([("this", ROOT)] if args.interleave else []) + [("root", args.root.resolve())]
    folder = Path(tempfile.mkdtemp(prefix="bench_optimize_run_"))
    spec = spec_file(folder, None if args.full else args.generations)
    results: list = []
    load0 = os.getloadavg()[0]
    t_start = dt.datetime.now(dt.timezone.utc)
    for rep in range(args.repeats):
        for workers in args.workers:
            for tag, root in roots:
                r = measure(root, spec, workers, folder, tag)
                results.append((tag, root, workers, r))
                print(row(f"{tag} -w {workers} #{rep + 1}", r), flush=True)
    load1 = os.getloadavg()[0]
    header = "| run | " + " | ".join(c[0] for c in COLUMNS) + " |\n|" + " --- |" * (len(COLUMNS) + 1)
    lines = [header] + [row(f"{'this checkout' if tag == 'this' else root} -w {w}", r)
                        for tag, root, w, r in results]
    same = {}
    for tag, root, w, r in results:
        same.setdefault("fitness", set()).add(r["best_fitness"])
        same.setdefault("generations", set()).add((r["generations"], r["analyses"]))
    n_gen, n_an = next(iter(same["generations"]))
    print("\n" + "\n".join(lines))
    print(f"\nevery run: {sorted(same['generations'])} (generations, analyses), best fitness {sorted(same['fitness'])}")
    if not args.keep:
        import shutil

        shutil.rmtree(folder, ignore_errors=True)
    else:
        print("output folders in", folder)
    if not args.no_record:
        from _results import record_section

        what = "full ch. 6 run" if args.full else f"ch. 6 config capped at {args.generations} generations"
        text = (f"## optimize run (bench_optimize_run.py, {t_start:%Y-%m-%d %H:%M} UTC, {platform.machine()}, "
                f"{os.cpu_count()} cores, Python {platform.python_version()}, load average {load0:.1f} -> {load1:.1f})\n\n"
                f"`bendact optimize` ({what}: {n_gen} generations, {n_an} analyses, --no-figures), one fresh "
                "process per run. Busy share: the analyses' summed wall / (workers x run wall); barrier wait: "
                "worker-seconds idle inside a generation's evaluation; outside evaluate: the main process's serial "
                "part of a generation (the workers idle).\n\n" + "\n".join(lines) + "\n")
        sys.path.insert(0, str(HERE))
        record_section("optimize run", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
