"""Do the genomes a real ch. 6 GA run visits cost more than the Sobol genomes of the benchmarks? (issue #14
goal 4). CPU time per ``DesignProblem.evaluate`` and, per solve_path call of the staged analysis
(activation, erected, then the load cases: SLS sym, SLS asym, ULS), its CPU time, Newton iterations, converged steps, history
rows, tangents assembled in bordered.py (the watch's reference / converged tangent / leap guard),
inertia counts, trust-region tests (``stab.leaps``), critical-point bisections and failures.

Genome sets: ``sobol`` (the benchmarks' Sobol points of configs/optimize_ch6.yaml), ``early`` and
``late`` (rows 25-225 and the last 200 rows of the ``population.csv`` of a real run, e.g.
``bendact optimize configs/optimize_ch6.yaml -o DIR``). The timing passes alternate genome by genome
between the sets (sobol i, early i, late i, the order rotated: a machine that gets busier or quieter
during the run does not favour one set; ``--blocks``: each set's genomes in a row, the sets' order
rotated from pass to pass — the way a set-by-set script measures) and are not instrumented; the counts
come from one separate instrumented pass. Kept per genome: the least CPU time of its passes (other
processes lengthen a pass, they do not shorten it).

Run: ``.venv/bin/python benchmarks/bench_real_genomes.py --population DIR/population.csv [--root
CHECKOUT] [--passes 6] [--genomes 200]`` (``--root``: the checkout to measure, default this script's; a
copy of main for a before / after pair run interleaved). Prints only.
"""

from __future__ import annotations

import argparse
import collections
import csv
import functools
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np


def _genomes(population: Path, n: int):
    rows = list(csv.reader(population.open()))
    genes = [i for i, h in enumerate(rows[0]) if h.startswith("gene:")]
    g = np.array([[float(r[i]) for i in genes] for r in rows[1:]])
    return g[25:25 + n], g[-n:]


def _instrumented_pass(problem, genomes, bo, stab, stages):
    """Per solve_path call index: summed counters over ``genomes`` (one evaluate each)."""
    C = collections.Counter()
    call = [0]
    saved = []

    def counting(mod, name, key):
        f = getattr(mod, name)
        saved.append((mod, name, f))

        @functools.wraps(f)
        def g(*a, **k):
            C[(call[0] - 1, key)] += 1
            return f(*a, **k)
        setattr(mod, name, g)

    counting(bo, "assemble_tangent", "tangents")
    counting(stab, "critical_count", "counts")
    counting(stab, "leaps", "leap tests")
    counting(stab, "locate_critical_point", "bisections")
    orig = stages.solve_path
    saved.append((stages, "solve_path", orig))

    @functools.wraps(orig)   # (run_stages checks the options against solve_path's signature)
    def solve_path(*a, **k):
        s = call[0]
        call[0] += 1
        c = time.process_time()
        r = orig(*a, **k)
        C[(s, "cpu [ms]")] += 1e3 * (time.process_time() - c)
        C[(s, "calls")] += 1
        C[(s, "iterations")] += r.iterations
        C[(s, "steps")] += r.steps
        C[(s, "rows")] += len(r.history.get("step", ()))
        C[(s, "failed")] += r.status != 0
        return r
    stages.solve_path = solve_path
    bad = 0
    try:
        for x in genomes:
            call[0] = 0
            bad += problem.evaluate(x)["status"] != "ok"
    finally:
        for mod, name, f in saved:
            setattr(mod, name, f)
    return C, bad


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--population", type=Path, required=True, help="population.csv of a real optimize run")
    ap.add_argument("--root", default=str(Path(__file__).resolve().parents[1]))
    ap.add_argument("--passes", type=int, default=6)
    ap.add_argument("--genomes", type=int, default=200)
    ap.add_argument("--blocks", action="store_true", help="time each set's genomes in a row (default: alternate "
                    "genome by genome)")
    args = ap.parse_args()
    if not args.population.is_file():
        print(f"--population: no file {args.population}", file=sys.stderr)
        return 2
    root = Path(args.root).resolve()
    sys.path.insert(0, str(root))
    from bendact_cli.cli.sweep import build_verify_problem
    from bendact_cli.design import optimize as op
    from bendact_cli.mechanics import stages
    from bendact_cli.mechanics.solvers import bordered as bo
    from bendact_cli.mechanics.solvers import stability as stab
    from bendact_cli.parallel import single_blas_thread
    from bendact_cli.spec.optimize import load_optimize_spec, resolve_optimize

    single_blas_thread()
    config = root / "configs" / "optimize_ch6.yaml"
    spec, lines, _, base_data, base_path = load_optimize_spec(config)
    problem = resolve_optimize(spec, lines, base_data, base_path,
                               partial(build_verify_problem, spec_path=str(config)))[0]
    early, late = _genomes(args.population, args.genomes)
    sets = {"sobol": op.sobol_population(args.genomes, problem.lower, problem.upper, op.generation_rng(123, 0)),
            "early": early, "late": late}
    for x in sets["sobol"][:4]:   # (warm-up: compiled kernels loaded, caches of the topology filled)
        problem.evaluate(x)
    names = list(sets)
    cpu = {k: np.full((args.passes, len(v)), np.inf) for k, v in sets.items()}
    n = min(len(v) for v in sets.values())
    for p in range(args.passes):
        if args.blocks:   # each set's genomes in a row, the sets' order rotated from pass to pass
            order = [(k, i) for k in names[p % 3:] + names[:p % 3] for i in range(n)]
        else:             # genome by genome: sobol i, early i, late i (rotated), i = 0, 1, ...
            order = [(k, i) for i in range(n) for k in names[(i + p) % 3:] + names[:(i + p) % 3]]
        for k, i in order:
            c = time.process_time()
            problem.evaluate(sets[k][i])
            cpu[k][p, i] = time.process_time() - c
    print(f"root {root}; {args.passes} passes ({'set by set' if args.blocks else 'genome by genome'}); CPU per evaluation [ms]")
    for k in names:
        per_pass = 1e3 * cpu[k].mean(axis=1)
        least = 1e3 * cpu[k].min(axis=0)
        print(f"  {k:6s} ({len(sets[k])} genomes, {len(np.unique(sets[k], axis=0))} distinct): per-genome least "
              f"mean {least.mean():.2f} median {np.median(least):.2f} p90 {np.quantile(least, 0.9):.2f}; "
              f"pass means {np.round(per_pass, 2).tolist()}")
    keys = ["calls", "cpu [ms]", "iterations", "steps", "rows", "tangents", "counts", "leap tests",
            "bisections", "failed"]
    labels = ["activation", "erected", "case 1", "case 2", "case 3"]   # (ch. 6: SLS sym, SLS asym, ULS)
    for k in names:
        C, bad = _instrumented_pass(problem, sets[k], bo, stab, stages)
        n = len(sets[k])
        print(f"\n{k}: per evaluation, by solve_path call (instrumented pass; {bad} records not ok)")
        print(f"  {'call':11s}" + "".join(f"{h:>11s}" for h in keys))
        for s in sorted({key[0] for key in C if key[0] >= 0}):
            lab = labels[s] if s < len(labels) else str(s)
            print(f"  {lab:11s}" + "".join(f"{C[(s, h)] / n:11.3f}" for h in keys))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
