"""The tied arch before and after its move onto the staged engine, paired in one process.

The former private engine of design/tied_arch.py (its own assembly and bordered Newton, commit
``--base``, default 9af0d87) is extracted from git into a temporary folder as the package
``bendact_old`` and run alternately with this checkout's ``analyse_tied_arch`` on the same designs:
the ch. 6 problem (configs/optimize_ch6.yaml, Sobol genomes as bench_optimize.py: activation to f/a = 6 %
with T0 and T1 unknown, SLS symmetric + half span, ULS symmetric) and the Table 24 arch (row 3,
bench_verify.py's full verify). Alternating analysis by analysis keeps both under the same machine load
(this machine is shared); CPU time (``time.process_time``) is reported besides wall time.

Run: ``.venv/bin/python benchmarks/bench_arch_engine.py [--genomes 24] [--repeat 2] [--base REV]``.
"""

from __future__ import annotations

import argparse
import dataclasses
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


def paired(jobs, repeat):
    """jobs: [(run_old, run_new)]; returns {key: (cpu (k,), wall (k,), iterations (k,))} alternating the order."""
    out = {"old": ([], [], []), "new": ([], [], [])}
    for rep in range(repeat):
        for run_old, run_new in jobs:
            for key in (("old", "new") if rep % 2 == 0 else ("new", "old")):
                c0, w0 = time.process_time(), time.perf_counter()
                r = run_old() if key == "old" else run_new()
                out[key][0].append(time.process_time() - c0)
                out[key][1].append(time.perf_counter() - w0)
                out[key][2].append(r.newton_iterations)
                assert r.success, r.message
    return {k: tuple(np.array(v) for v in vals) for k, vals in out.items()}


def report(label, res):
    rows = []
    for k in ("old", "new"):
        cpu, wall, it = res[k]
        rows.append(f"| {label} | {'former engine' if k == 'old' else 'staged engine'} | {1e3 * cpu.mean():.1f} | "
                    f"{1 / cpu.mean():.1f} | {1e3 * wall.mean():.1f} | {it.mean():.1f} |")
    ratio = res["new"][0].sum() / res["old"][0].sum()
    return rows, ratio


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--genomes", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--base", default="9af0d87")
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
    ch6 = paired(jobs, args.repeat)
    cases = eurocode_cases(4.0)
    t24 = []
    for mesh in (8, 16):
        p = table24_params(mesh)
        po, oo = as_old(p, new.NewtonOptions())
        t24.append((f"Table 24 row 3, {mesh} el/segment, full verify",
                    [(lambda po=po, oo=oo: old.analyse_tied_arch(po, cases, options=oo),
                      lambda p=p: new.analyse_tied_arch(p, cases))]))
    t24 = [(label, paired(j, max(4, 3 * args.repeat))) for label, j in t24]
    load1 = os.getloadavg()[0]
    head = ("| job | engine | CPU per analysis [ms] | analyses per CPU-second | wall per analysis [ms] | Newton it. |\n"
            "|---|---|---|---|---|---|")
    lines, ratios = [head], []
    for label, res in [(f"ch. 6 problem, {args.genomes} designs x {args.repeat}", ch6)] + t24:
        rows, ratio = report(label, res)
        lines += rows
        ratios.append((label, ratio))
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    print(f"{stamp}, base {args.base}, load average {load0:.1f} -> {load1:.1f} (2 cores shared)\n")
    print("\n".join(lines))
    print()
    for label, ratio in ratios:
        print(f"- {label}: staged / former CPU = {ratio:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
