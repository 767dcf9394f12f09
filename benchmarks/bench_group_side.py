"""The element-group side of a Newton iterate: internal forces + tangent assembly (issue 14, goals 2 and 4).

What one Newton iterate asks of the element groups: ``Model.internal_forces(x, F, return_scale=True)``
(the residual's forces and scale) and ``newton.assemble_tangent(model, x, F, pattern)`` (the tangent
at the state measured last). The calls of real solves are recorded (every call, in order, with its
arguments) and replayed: the §3.6.1 elastica at 10, 40 and 200 elements (``solve_newton`` from the
arc; 200 elements: the CSC tangent) and the ch. 6 tied arch (``run_stages`` of a few genomes of
configs/optimize_ch6.yaml: rod, struts, jacks as parametric cables). Reported: the CPU time of all
the group-side calls of a solve divided by its Newton iterations (best of REPEAT replays,
process_time, 1 BLAS thread), and per call.

``--compare ROOT``: the same measurement of another checkout (e.g. /work/main: before), in separate
processes, alternating with this checkout's, best of ``--rounds`` each (the machine is shared: the
best of many interleaved runs is the fair figure).

Run: ``.venv/bin/python benchmarks/bench_group_side.py [--compare ROOT] [--rounds N] [--no-record]``;
replaces the "## group side of a Newton iterate" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

HERE = Path(__file__).resolve().parents[1]
REPEAT = 30


def _measure(root: Path, genomes: int) -> dict:
    """{case: (µs per iterate, µs per internal_forces call, µs per assemble_tangent call, iterations)}
    of the checkout ``root`` (imported first on sys.path)."""
    sys.path.insert(0, str(root))
    sys.path.insert(0, str(root / "tests" / "verification"))
    import numpy as np

    from bendact_cli.mechanics.model import Model
    from bendact_cli.mechanics.solvers import bordered as bo
    from bendact_cli.mechanics.solvers import newton as nw
    from test_ch3_formfinding import L_ELASTICA, clamped_arc_model

    calls = []
    f_if, f_at = Model.internal_forces, bo.assemble_tangent

    def rec_if(self, *a, **k):
        calls.append((0, self, a, k))
        return f_if(self, *a, **k)

    def rec_at(*a, **k):
        calls.append((1, None, a, k))
        return f_at(*a, **k)

    def record(run):
        calls.clear()
        Model.internal_forces, bo.assemble_tangent = rec_if, rec_at
        try:
            iterations = run()
        finally:
            Model.internal_forces, bo.assemble_tangent = f_if, f_at
        return list(calls), iterations

    spent = [0.0]

    def timed_if(self, *a, **k):
        t = time.process_time()
        try:
            return f_if(self, *a, **k)
        finally:
            spent[0] += time.process_time() - t

    def timed_at(*a, **k):
        t = time.process_time()
        try:
            return f_at(*a, **k)
        finally:
            spent[0] += time.process_time() - t

    def in_situ(runs, iterations, repeat=REPEAT // 3):
        """µs per iterate of the group-side calls timed inside real solves (cold caches, new Models
        and patterns per path, as in use): best of ``repeat`` runs of ``runs`` (callables)."""
        best = np.inf
        for _ in range(repeat):
            spent[0] = 0.0
            Model.internal_forces, bo.assemble_tangent = timed_if, timed_at
            try:
                for run in runs:
                    run()
            finally:
                Model.internal_forces, bo.assemble_tangent = f_if, f_at
            best = min(best, spent[0])
        return 1e6 * best / max(iterations, 1)

    def replay(seq, iterations):
        best = np.inf
        per = [np.inf, np.inf]
        for _ in range(REPEAT):
            t_kind = [0.0, 0.0]
            for kind, self, a, k in seq:
                t = time.process_time()
                if kind == 0:
                    f_if(self, *a, **k)
                else:
                    nw.assemble_tangent(*a, **k)
                t_kind[kind] += time.process_time() - t
            best = min(best, sum(t_kind))
            n_if = sum(1 for c in seq if c[0] == 0)
            n_at = len(seq) - n_if
            per = [min(per[0], t_kind[0] / max(n_if, 1)), min(per[1], t_kind[1] / max(n_at, 1))]
        return 1e6 * best / max(iterations, 1), 1e6 * per[0], 1e6 * per[1], iterations

    out = {}
    for n in (10, 40, 200):
        m = clamped_arc_model(n, L_ELASTICA)
        nw.solve_newton(m, record_energy=False)        # warm up (kernels, caches)
        seq, its = record(lambda: nw.solve_newton(m, record_energy=False).iterations)
        out[f"elastica {n} el"] = replay(seq, its) + (in_situ([lambda: nw.solve_newton(m, record_energy=False)], its),)
    spec = importlib.util.spec_from_file_location("bench_engine_ch6", root / "benchmarks" / "bench_engine_ch6.py")
    b6 = importlib.util.module_from_spec(spec)
    argv, sys.argv = sys.argv, [sys.argv[0]]
    try:
        spec.loader.exec_module(b6)
    finally:
        sys.argv = argv
    problems = b6.ch6_problems(genomes)
    b6.engine(problems[0])
    seqs, its = [], 0
    for pr in problems:
        seq, k = record(lambda pr=pr: sum(st.iterations for st in b6.engine(pr).states))
        seqs += seq
        its += k
    out[f"ch. 6 arch ({genomes} genomes)"] = replay(seqs, its) + (
        in_situ([lambda pr=pr: b6.engine(pr) for pr in problems], its),)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--compare", type=Path, default=None, help="another checkout to measure (before)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--genomes", type=int, default=4)
    ap.add_argument("--root", type=Path, default=None, help=argparse.SUPPRESS)   # (one measurement, JSON out)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    if args.root is not None:
        print(json.dumps(_measure(args.root, args.genomes)))
        return 0
    roots = {"this checkout": HERE}
    if args.compare is not None:
        roots = {"before (" + str(args.compare) + ")": args.compare.resolve(), "after (this checkout)": HERE}
    best: dict = {}
    for _ in range(args.rounds):
        for label, root in roots.items():
            res = subprocess.run([sys.executable, __file__, "--root", str(root), "--genomes", str(args.genomes)],
                                 capture_output=True, text=True, check=True, cwd=str(root))
            got = json.loads(res.stdout.strip().splitlines()[-1])
            for case, v in got.items():
                old = best.setdefault(label, {}).get(case)
                best[label][case] = v if old is None else [min(a, b) for a, b in zip(old, v)]
    import numpy as np

    cases = list(next(iter(best.values())))
    labels = list(roots)
    lines = [f"## group side of a Newton iterate (bench_group_side.py, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"{platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}, 1 BLAS thread, "
             f"load average {os.getloadavg()[0]:.1f})", "",
             f"internal_forces + assemble_tangent of recorded solves replayed back to back (best of {REPEAT} "
             f"replays) and timed inside the solves themselves (best of {REPEAT // 3}), {args.rounds} interleaved "
             "rounds, process_time; µs per Newton iterate (replayed: per internal_forces + per assemble_tangent "
             "call).", "",
             "| case | iterations | " + " | ".join(f"{lab}: replayed | in the solves" for lab in labels) + " |",
             "|---|---|" + "---|---|" * len(labels)]
    for case in cases:
        row = [f"{best[lab][case][0]:.1f} ({best[lab][case][1]:.1f} + {best[lab][case][2]:.1f}) | "
               f"{best[lab][case][4]:.1f}" for lab in labels]
        lines.append(f"| {case} | {int(best[labels[0]][case][3])} | " + " | ".join(row) + " |")
    lines.append("")
    print("\n".join(lines))
    if not args.no_record:
        sys.path.insert(0, str(HERE / "benchmarks"))
        from _results import record_section

        record_section("group side of a Newton iterate", "\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
