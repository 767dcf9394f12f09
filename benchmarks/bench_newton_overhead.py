"""The Python around the kernels of ``solve_newton`` (issue 14, goals 2 and 4): CPU per solve and per
iteration on the §3.6.1 elastica (10 and 40 elements) and the Bathe-Bolourchi bend (8 elements, loads
300 / 450 / 600 lb), and how much of it the kernels take (internal forces, tangent assembly, the LU
solves, the frame updates and the stability watch's counts, each timed by a wrapper: ~0.3 µs per call);
the rest is the Newton loop's and the path's own Python (set-up, bookkeeping, results).

``--baseline DIR``: the same measurement of another checkout (e.g. a ``git worktree`` of main) in a
subprocess, rounds interleaved with this checkout's (the machine is shared: best of all rounds each).

Run: ``.venv/bin/python benchmarks/bench_newton_overhead.py [--baseline DIR] [--rounds 3] [--repeat 40]``
(prints only; the official figures are bench_newton_peer.py's). 1 BLAS thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

CASES = ("elastica 10 el", "elastica 40 el", "Bathe bend 8 el")


def measure(root: Path, repeat: int) -> dict:
    """{case: (best CPU per solve [s], iterations, kernel time of the best wrapped run [s], its total [s])}
    of the checkout ``root`` (imported from there)."""
    sys.path[:0] = [str(root), str(root / "tests" / "verification")]
    import numpy as np
    from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model

    from bendact_cli.mechanics import rotations as rot
    from bendact_cli.mechanics.model import Model
    from bendact_cli.mechanics.solvers import bordered as bo
    from bendact_cli.mechanics.solvers import newton as nw

    models = {CASES[0]: (clamped_arc_model(10, L_ELASTICA), {}), CASES[1]: (clamped_arc_model(40, L_ELASTICA), {}),
              CASES[2]: (bathe_model(8), {"load_steps": (300 / 600, 450 / 600, 1.0)})}
    out = {}
    for name, (m, kw) in models.items():
        r = nw.solve_newton(m, record_energy=False, **kw)
        best = np.inf
        for _ in range(repeat):
            t = time.process_time()
            nw.solve_newton(m, record_energy=False, **kw)
            best = min(best, time.process_time() - t)
        out[name] = [best, r.iterations]
    acc = {"k": 0.0}
    depth = [0]

    def wrap(owner, attr):
        f = getattr(owner, attr)

        @functools.wraps(f)
        def timed(*a, **k):
            if depth[0]:
                return f(*a, **k)
            depth[0] = 1
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                acc["k"] += time.perf_counter() - t
                depth[0] = 0
        setattr(owner, attr, timed)

    for owner, attr in ((Model, "internal_forces"), (bo, "assemble_tangent"), (bo, "_solve_dense_or_sparse"),
                        (bo, "lu_solve_dense"), (bo, "_solve_bordered"), (bo, "lu_dense"), (rot, "rotate_frames"),
                        (bo.stab, "critical_count")):
        if hasattr(owner, attr):
            wrap(owner, attr)
    for name, (m, kw) in models.items():
        best = (np.inf, 0.0)
        for _ in range(max(repeat // 2, 1)):
            acc["k"] = 0.0
            t = time.perf_counter()
            nw.solve_newton(m, record_energy=False, **kw)
            d = time.perf_counter() - t
            if d < best[0]:
                best = (d, acc["k"])
        out[name] += [best[1], best[0]]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--baseline", type=Path, default=None)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=40)
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)   # (the subprocess' output)
    ap.add_argument("--root", type=Path, default=Path(__file__).resolve().parents[1], help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.json:
        print(json.dumps(measure(args.root, args.repeat)))
        return 0
    trees = {"this checkout": Path(__file__).resolve().parents[1]}
    if args.baseline is not None:
        trees = {"baseline": args.baseline.resolve(), **trees}
    best: dict = {}      # (checkout, case) -> (best CPU per solve, iterations)
    wrapped: dict = {}   # (checkout, case) -> (kernel time, total) of the fastest wrapped run
    for _ in range(args.rounds):
        for label, root in trees.items():
            run = subprocess.run([sys.executable, __file__, "--json", "--root", str(root), "--repeat", str(args.repeat)],
                                 capture_output=True, text=True, check=True)
            for case, (t, its, kern, tot) in json.loads(run.stdout.strip().splitlines()[-1]).items():
                key = (label, case)
                if key not in best or t < best[key][0]:
                    best[key] = (t, its)
                if key not in wrapped or tot < wrapped[key][1]:
                    wrapped[key] = (kern, tot)
    print("| checkout | case | iterations | CPU per solve [ms] | per iteration [ms] | kernels' share (wrapped run) "
          "| the rest per solve [ms] |")
    print("|---|---|---|---|---|---|---|")
    for case in CASES:
        for label in trees:
            t, its = best[(label, case)]
            kern, tot = wrapped[(label, case)]
            share = kern / tot
            print(f"| {label} | {case} | {its} | {1e3 * t:.3f} | {1e3 * t / its:.3f} | {100 * share:.0f} % "
                  f"| {1e3 * t * (1.0 - share):.3f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
