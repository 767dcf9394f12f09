"""The tied arch of an earlier commit and of this checkout, paired in one process.

``bendact_cli`` of commit ``--base`` (default 9af0d87: the former private engine of design/tied_arch.py,
its own assembly and bordered Newton, before the session 4 move onto the staged engine; issue 14's set-up
work was measured with ``--base fc30b32``) is extracted from git into a temporary folder as the package
``bendact_old`` and run alternately with this checkout's ``analyse_tied_arch`` on the same designs:
the ch. 6 problem (configs/optimize_ch6.yaml, Sobol genomes as bench_optimize.py: activation to f/a = 6 %
with T0 and T1 unknown, SLS symmetric + half span, ULS symmetric) and the Table 24 arch (row 3,
bench_verify.py's full verify). Alternating analysis by analysis keeps both under the same machine load
(this machine is shared); CPU time (``time.process_time``) is reported besides wall time.

Also: of this checkout's CPU per analysis, the share inside the stage solver (``solve_path``: Newton
iterations and its own per-stage set-up) and the rest (structure, stages, Models, reading the states).

Run: ``.venv/bin/python benchmarks/bench_arch_engine.py [--genomes 24] [--repeat 2] [--base REV] [--record]``
(``--record``: the section "## tied arch engine, base REV vs this checkout" of RESULTS.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import io
import os
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))   # benchmark the checkout this script is in
sys.path.insert(0, str(ROOT / "benchmarks"))


def extract_old(rev: str, where: Path) -> None:
    """bendact_cli of commit ``rev`` as the package ``bendact_old`` in ``where``."""
    data = subprocess.run(["git", "-C", str(ROOT), "archive", rev, "bendact_cli"], check=True,
                          capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(data)) as tar:
        tar.extractall(where, filter="data")
    (where / "bendact_cli").rename(where / "bendact_old")
    for path in (where / "bendact_old").rglob("*.py"):
        path.write_text(re.sub(r"\bbendact_cli\b", "bendact_old", path.read_text()))


class SolverClock:
    """CPU time spent inside this checkout's ``stages.solve_path`` (wraps it while installed)."""

    def __init__(self):
        from bendact_cli.mechanics import stages

        self.stages, self.orig, self.inside = stages, stages.solve_path, 0.0

        @functools.wraps(self.orig)
        def timed(*a, **k):
            t = time.process_time()
            try:
                return self.orig(*a, **k)
            finally:
                self.inside += time.process_time() - t

        stages.solve_path = timed

    def close(self):
        self.stages.solve_path = self.orig


def paired(jobs, repeat, clock=None):
    """jobs: [(run_old, run_new)]; returns {key: (cpu (k,), wall (k,), iterations (k,), solver cpu (k,))}
    alternating the order."""
    out = {"old": ([], [], [], []), "new": ([], [], [], [])}
    for rep in range(repeat):
        for run_old, run_new in jobs:
            for key in (("old", "new") if rep % 2 == 0 else ("new", "old")):
                if clock is not None:
                    clock.inside = 0.0
                c0, w0 = time.process_time(), time.perf_counter()
                r = run_old() if key == "old" else run_new()
                out[key][0].append(time.process_time() - c0)
                out[key][1].append(time.perf_counter() - w0)
                out[key][2].append(r.newton_iterations)
                out[key][3].append(clock.inside if (clock is not None and key == "new") else np.nan)
                assert r.success, r.message
    return {k: tuple(np.array(v) for v in vals) for k, vals in out.items()}


def report(label, res, names):
    rows = []
    for k in ("old", "new"):
        cpu, wall, it, solver = res[k]
        share = f"{100 * solver.sum() / cpu.sum():.0f} %" if k == "new" else ""
        rows.append(f"| {label} | {names[k]} | {1e3 * cpu.mean():.1f} | {1 / cpu.mean():.1f} | {1e3 * wall.mean():.1f} "
                    f"| {it.mean():.1f} | {share} |")
    ratio = res["new"][0].sum() / res["old"][0].sum()
    return rows, ratio


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--genomes", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--base", default="9af0d87")
    ap.add_argument("--record", action="store_true")
    ap.add_argument("--note", default="")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="bendact_old_") as tmp:
        extract_old(args.base, Path(tmp))
        sys.path.insert(1, tmp)
        return run(args)


def run(args) -> int:
    from bench_optimize import ch6_problem
    from bench_verify import params as table24_params

    from bendact_cli.design import optimize as op
    from bendact_cli.design import tied_arch as new
    from bendact_cli.design.loads import eurocode_cases
    from bendact_old.design import tied_arch as old

    def as_old(p, o):
        return (old.TiedArchParams(**{f.name: getattr(p, f.name) for f in dataclasses.fields(old.TiedArchParams)}),
                old.NewtonOptions(**{f.name: getattr(o, f.name) for f in dataclasses.fields(old.NewtonOptions)}))

    problem = ch6_problem()
    genomes = op.sobol_population(args.genomes, problem.lower, problem.upper, op.generation_rng(123, 0))
    jobs = []
    for g in genomes:
        pr = problem.build_problem(problem.spec_data(g))
        po, oo = as_old(pr.params, pr.options)
        jobs.append((lambda po=po, oo=oo, c=pr.load_cases: old.analyse_tied_arch(po, c, options=oo),
                     lambda pr=pr: new.analyse_tied_arch(pr.params, pr.load_cases, options=pr.options)))
    for a, b in jobs[:2]:   # warm-up (imports, threadpoolctl)
        a(), b()
    load0 = os.getloadavg()[0]
    clock = SolverClock()
    ch6 = paired(jobs, args.repeat, clock)
    cases = eurocode_cases(4.0)
    t24 = []
    for mesh in (8, 16):
        p = table24_params(mesh)
        po, oo = as_old(p, new.NewtonOptions())
        t24.append((f"Table 24 row 3, {mesh} el/segment, full verify",
                    [(lambda po=po, oo=oo: old.analyse_tied_arch(po, cases, options=oo),
                      lambda p=p: new.analyse_tied_arch(p, cases))]))
    t24 = [(label, paired(j, max(4, 3 * args.repeat), clock)) for label, j in t24]
    clock.close()
    load1 = os.getloadavg()[0]
    names = ({"old": "former engine", "new": "staged engine"} if args.base == "9af0d87"
             else {"old": f"base {args.base}", "new": "this checkout"})
    head = ("| job | engine | CPU per analysis [ms] | analyses per CPU-second | wall per analysis [ms] | Newton it. "
            "| in solve_path |\n|---|---|---|---|---|---|---|")
    lines, ratios = [head], []
    for label, res in [(f"ch. 6 problem, {args.genomes} designs x {args.repeat}", ch6)] + t24:
        rows, ratio = report(label, res, names)
        lines += rows
        ratios.append((label, ratio))
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    intro = (f"{stamp}, x86_64, 2 cores shared, load average {load0:.1f} -> {load1:.1f}. CPU time (process_time) "
             f"per analysis_tied_arch call, the two alternated analysis by analysis in one process; 'in solve_path': "
             f"this checkout's share of its CPU inside the stage solver (Newton iterations and the solver's per-stage "
             f"set-up; the rest is building the structure, the stages, their Models and reading the states). {args.note}")
    out = [intro, "", *lines, ""] + [f"- {label}: {names['new']} / {names['old']} CPU = {ratio:.3f}" for label, ratio in ratios]
    print("\n".join(out))
    if args.record:
        from _results import record_section

        heading = f"tied arch engine, base {args.base} vs this checkout"
        record_section(heading, f"## {heading} (bench_arch_engine.py)\n\n" + "\n".join(out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
