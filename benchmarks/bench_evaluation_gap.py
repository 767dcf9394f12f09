"""CPU time of one optimiser evaluation outside the tied-arch engine (issue #14 goal 4), ch. 6 problem.

``DesignProblem.evaluate`` = members + spec dict, ``build_problem`` (spec validation + conversion),
``analyse_tied_arch`` (the engine), ``run_checks``, and the rest (run_verify's bookkeeping, the record,
the fitness). Each part is timed in process CPU time (``time.process_time``, one BLAS thread) around the
calls of one pass over the genomes, the least of ``--passes`` passes is kept (other processes on a shared
machine lengthen a pass, they do not shorten it). The "gap" is evaluate minus the engine.

Run: ``.venv/bin/python benchmarks/bench_evaluation_gap.py [--root CHECKOUT] [--genomes 48] [--passes 8]``
(``--root``: the checkout to measure, default this script's; e.g. a copy of main, for a before / after
pair run interleaved). Prints only (the figures are in the commit / RESULTS of the session that made them).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from functools import partial
from pathlib import Path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--root", default=str(Path(__file__).resolve().parents[1]))
    ap.add_argument("--genomes", type=int, default=48)
    ap.add_argument("--passes", type=int, default=8)
    args = ap.parse_args()
    root = Path(args.root).resolve()
    sys.path.insert(0, str(root))
    os.chdir(root)

    from dataclasses import replace

    from bendact_cli.cli.sweep import build_verify_problem
    from bendact_cli.design import optimize as op
    from bendact_cli.design import verify as vf
    from bendact_cli.parallel import single_blas_thread
    from bendact_cli.spec.optimize import load_optimize_spec, resolve_optimize

    single_blas_thread()
    config = root / "configs" / "optimize_ch6.yaml"
    spec, lines, _, base_data, base_path = load_optimize_spec(config)
    problem = resolve_optimize(spec, lines, base_data, base_path,
                               partial(build_verify_problem, spec_path=str(config)))[0]
    spent = {"build": 0.0, "engine": 0.0, "checks": 0.0}

    def timed(part, func):
        def call(*a, **k):
            t0 = time.process_time()
            try:
                return func(*a, **k)
            finally:
                spent[part] += time.process_time() - t0
        return call

    problem = replace(problem, build_problem=timed("build", problem.build_problem))
    vf.analyse_tied_arch = timed("engine", vf.analyse_tied_arch)
    vf.run_checks = timed("checks", vf.run_checks)
    genomes = op.sobol_population(args.genomes, problem.lower, problem.upper, op.generation_rng(123, 0))
    for g in genomes[:4]:   # warm-up: imports, compiled kernels, the builder's template
        problem.evaluate(g)
    best: dict[str, float] = {}
    statuses = set()
    for _ in range(args.passes):
        for k in spent:
            spent[k] = 0.0
        t0 = time.process_time()
        for g in genomes:
            statuses.add(problem.evaluate(g)["status"])
        total = time.process_time() - t0
        parts = {"evaluate": total, **spent, "gap": total - spent["engine"],
                 "rest": total - sum(spent.values())}
        for k, v in parts.items():
            best[k] = min(best.get(k, float("inf")), v / len(genomes))
    print(f"{root}: {len(genomes)} genomes, least of {args.passes} passes, CPU ms per evaluation "
          f"(statuses {sorted(statuses)}):")
    print("  evaluate %.3f | engine (analyse_tied_arch) %.3f | gap %.3f = build_problem %.3f + run_checks %.3f "
          "+ rest (members, spec dict, run_verify, record, fitness) %.3f"
          % tuple(1e3 * best[k] for k in ("evaluate", "engine", "gap", "build", "checks", "rest")))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
