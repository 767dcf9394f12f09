"""Per-call CPU cost of the compiled element passes of a Newton iterate (issue 14, goals 2 and 4).

What each iterate of the compiled Newton loop (``solvers/_plain_kernel.plain_loop``) and of the
general loop asks of the element kernels, timed on its own on realistic states (the converged states
of the solves below): the rod pass (``elements/_rod_kernel._assemble``: gather, element loop,
scatter) for the end forces, for the tangent at the state of the last forces (the Newton case: the
force part from the pass's memo) and without that memo, the cable / strut pass
(``elements/_axial_kernel._assemble``) of a ch. 6 tied arch, and the frame rotation
(``_kinematics_kernel.rotate``). The compiled calls are made N times from a compiled loop (no
Python dispatch in the figure); then the whole compiled Newton loop of a solve replayed (its
recorded calls), and whole ``solve_newton`` calls. Cases: the §3.6.1 elastica at 10 and 40 elements,
the Bathe-Bolourchi bend at 8 elements (3-D: all 144 entries of an element tangent reach free DoFs),
a ch. 6 tied arch (rod of 32 elements, struts, cables) in its erected state.

``--compare ROOT``: the same measurement of another checkout (before), in separate processes,
alternating with this checkout's, best of ``--rounds`` each (best CPU time, process_time).

Run: ``.venv/bin/python benchmarks/bench_rod_kernel.py [--compare ROOT] [--rounds N] [--no-record]``;
replaces the "## compiled element passes" section of benchmarks/RESULTS.md.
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
N_CALLS = 5000


def _measure(root: Path) -> dict:
    """{row: µs} of the checkout ``root`` (imported first on sys.path)."""
    sys.path.insert(0, str(root))
    sys.path.insert(0, str(root / "tests" / "verification"))
    import numba
    import numpy as np

    from bendact_cli.mechanics import _assembly_kernel as _asm
    from bendact_cli.mechanics import _kinematics_kernel as _kk
    from bendact_cli.mechanics.model import Model
    from bendact_cli.mechanics.solvers import _plain_kernel as pk
    from bendact_cli.mechanics.solvers.newton import _Pattern, solve_newton
    from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model

    ns, kk = _asm.kernels(), _kk.kernels()
    rod, axial, rotate = ns.rod, ns.axial, kk.rotate

    @numba.njit
    def rod_n(n, x, F, a, b, L0, K0, G0, CG, CK, idx, total, peak, pairs, kpos, out, ws, mode):
        for _ in range(n):
            if mode == 0:
                rod(x, F, a, b, L0, K0, G0, CG, CK, False, idx, total, peak, pairs, kpos, out, ws)
            else:
                if mode == 2:
                    ws[ws.shape[0] - 1] = 0.0      # (the memo not valid: the whole element loop)
                rod(x, F, a, b, L0, K0, G0, CG, CK, True, idx, total, peak, pairs, kpos, out, ws)

    @numba.njit
    def axial_n(n, x, a, b, mode, EA, L0, T, slack, want, idx, total, peak, pairs, kpos, out):
        for _ in range(n):
            axial(x, a, b, mode, EA, L0, T, slack, want, idx, total, peak, pairs, kpos, out)

    @numba.njit
    def rotate_n(n, v, F, out):
        for _ in range(n):
            rotate(v, F, out)

    def best(fn, rounds=7):
        b = np.inf
        for _ in range(rounds):
            t = time.process_time()
            fn()
            b = min(b, time.process_time() - t)
        return b

    def passes(label, m, x, F, out_rows):
        pat = _Pattern(m, m.free_dofs())
        plan = m._assembly_plan()
        maps, size, _ = plan.topology.tangent_maps(pat.free_idx, pat.nf, pat.dense)
        total, peak, out = np.zeros(6 * m.n_nodes), np.zeros(4), np.zeros(size)
        for (g, wrapped, a, b, idx, ws, _), (pairs, kpos) in zip(plan.items, maps):
            g = g.__dict__["current"] if wrapped else g
            kind, args = _asm._KINDS[type(g)][0], _asm._KINDS[type(g)][1](g)
            name = f"{label}: {type(g).__name__} ({a.size} el.)"
            if kind == _asm.ROD:
                for mode, what in ((0, "forces"), (1, "tangent (memo)"), (2, "tangent (no memo)")):
                    rod_n(1, x, F, a, b, *args, idx, total, peak, pairs, kpos, out, ws, 0)
                    t = best(lambda: rod_n(N_CALLS, x, F, a, b, *args, idx, total, peak, pairs, kpos, out, ws, mode))
                    out_rows[f"{name} {what}"] = 1e6 * t / N_CALLS
            else:
                for want, what in ((False, "forces"), (True, "tangent")):
                    t = best(lambda: axial_n(N_CALLS, x, a, b, *args, want, idx, total, peak, pairs, kpos, out))
                    out_rows[f"{name} {what}"] = 1e6 * t / N_CALLS
        v = np.ascontiguousarray(1e-3 * np.random.default_rng(0).normal(size=(3, m.n_nodes)))
        Fn = np.empty_like(F)
        t = best(lambda: rotate_n(N_CALLS, v, F, Fn))
        out_rows[f"{label}: frame rotation ({m.n_nodes} nodes)"] = 1e6 * t / N_CALLS

    rows: dict = {}
    solves = {"elastica 10 el": (clamped_arc_model(10, L_ELASTICA), {}),
              "elastica 40 el": (clamped_arc_model(40, L_ELASTICA), {}),
              "Bathe 8 el": (bathe_model(8), dict(load_steps=(0.5, 0.75, 1.0)))}
    recorded: list = []
    orig = pk.loop

    def recording(ns_, *args):
        recorded.append((ns_, [a.copy() if isinstance(a, np.ndarray) else a for a in args]))
        return orig(ns_, *args)

    for label, (m, kw) in solves.items():
        r = solve_newton(m, record_energy=False, **kw)
        passes(label, m, np.ascontiguousarray(r.x), np.ascontiguousarray(r.frames), rows)
        recorded.clear()
        pk.loop = recording
        try:
            solve_newton(m, record_energy=False, **kw)
        finally:
            pk.loop = orig
        calls = list(recorded)

        def replay(calls=calls):
            for ns_, args in calls:
                orig(ns_, *args)

        rows[f"{label}: compiled Newton loop per iteration"] = 1e6 * best(
            lambda: [replay() for _ in range(100)]) / 100 / r.iterations
        rows[f"{label}: solve_newton"] = 1e6 * best(
            lambda: [solve_newton(m, record_energy=False, **kw) for _ in range(50)]) / 50
    # a ch. 6 tied arch: the Model and state of an internal_forces call in the middle of an analysis
    spec = importlib.util.spec_from_file_location("bench_engine_ch6", root / "benchmarks" / "bench_engine_ch6.py")
    b6 = importlib.util.module_from_spec(spec)
    argv, sys.argv = sys.argv, [sys.argv[0]]
    try:
        spec.loader.exec_module(b6)
    finally:
        sys.argv = argv
    problems = b6.ch6_problems(2)
    b6.engine(problems[0])
    seen = []
    f_if = Model.internal_forces

    def rec_if(self, *a, **k):
        seen.append((self, a))
        return f_if(self, *a, **k)

    Model.internal_forces = rec_if
    try:
        b6.engine(problems[1])
    finally:
        Model.internal_forces = f_if
    model, (x, F) = seen[len(seen) // 2]
    passes("ch. 6 arch", model, np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(F, dtype=float), rows)
    rows["ch. 6 arch: analysis (run_stages, 2 genomes)"] = 1e6 * best(
        lambda: [b6.engine(pr) for pr in problems]) / len(problems)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--compare", type=Path, default=None, help="another checkout to measure (before)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--root", type=Path, default=None, help=argparse.SUPPRESS)   # (one measurement, JSON out)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    if args.root is not None:
        print(json.dumps(_measure(args.root)))
        return 0
    roots = {"this checkout": HERE}
    if args.compare is not None:
        roots = {"before": args.compare.resolve(), "after": HERE}
    best: dict = {}
    for _ in range(args.rounds):
        for label, root in roots.items():
            res = subprocess.run([sys.executable, __file__, "--root", str(root)], capture_output=True, text=True,
                                 check=True, cwd=str(root))
            got = json.loads(res.stdout.strip().splitlines()[-1])
            for row, v in got.items():
                old = best.setdefault(label, {}).get(row)
                best[label][row] = v if old is None else min(old, v)
    labels = list(roots)
    rows = list(best[labels[-1]])
    lines = [f"## compiled element passes (bench_rod_kernel.py, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"{platform.machine()}, Python {platform.python_version()}, 1 BLAS thread, load average "
             f"{os.getloadavg()[0]:.1f})", "",
             f"CPU time (process_time) per call [µs], best of 7 x {N_CALLS} calls from a compiled loop (passes) or of "
             f"7 x 100 replays / 50 solves, best of {args.rounds} interleaved rounds"
             + (f"; before = {args.compare}" if args.compare else "") + ".", "",
             "| call | " + " | ".join(labels) + (" | before / after |" if len(labels) == 2 else " |"),
             "|---|" + "---:|" * (len(labels) + (1 if len(labels) == 2 else 0))]
    for row in rows:
        vals = [best[lab].get(row, float("nan")) for lab in labels]
        cells = " | ".join(f"{v:.2f}" for v in vals)
        ratio = f" | {vals[0] / vals[1]:.2f}" if len(vals) == 2 else ""
        lines.append(f"| {row} | {cells}{ratio} |")
    lines.append("")
    print("\n".join(lines))
    if not args.no_record:
        sys.path.insert(0, str(HERE / "benchmarks"))
        from _results import record_section

        record_section("compiled element passes", "\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
