"""The Newton tangent's factorisation: dense LAPACK LU vs band LU vs SuperLU against the free DoFs (issue 14 goal 2).

1. Factor + solve (one factorisation, two right-hand sides: a watched Newton iteration) of real
   tangents, best CPU time of many, for
   - 3D straight cantilevers (6 DoFs per node, natural numbering: half-bandwidth 11), 10-10 000 el.;
   - planar §3.6.1 elastica rods (3 free DoFs per node: half-bandwidth 5), 10-2 000 el.;
   - the Table 24 tied arch (rod + deviator struts + the cable polygon from support to support, planar)
     at 2-128 elements per segment: a ring, numbered by reverse Cuthill-McKee;
   - two Table 24 arches side by side, braced by struts and X diagonals (3D, the footbridge layout).
   Each tangent is the one the Newton solver factorises (captured from solve_path / assemble_tangent);
   the three methods are the ones ``_solve`` dispatches to (dense: getrf / getrs on a dense K; band:
   the pattern's gather + gbtrf / gbtrs; SuperLU: splu of the CSC K), each from K as assembled (dense
   up to DENSE_LIMIT free DoFs, CSC above; the other format converted outside the timing). Columns: the
   pattern's half-bandwidth and ordering, the choice of :func:`banded.choose` with its estimates, the
   measured times, and the largest difference of the band solution from the dense one (relative to
   its largest entry; SuperLU's above 3 000 DoFs).
2. ``solve_newton`` before / after (LINEAR_SOLVER = "lu", the choice before the band LU, against the
   default "auto"), interleaved, best CPU time: the elastica at 10 and 40 el., the Bathe-Bolourchi bend
   (8 el., watched), the 10 000-element cantilever (one load step, watch off); iterations and the
   largest difference of the final states.

Run: ``.venv/bin/python benchmarks/bench_linear.py [--no-record] [--quick]``; replaces the
"## Linear solvers" section of benchmarks/RESULTS.md. 1 BLAS thread (as the engine runs its solves).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.sparse as sp  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests" / "verification"))
from _results import record_section  # noqa: E402
from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # noqa: E402
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod  # noqa: E402
from bendact_cli.mechanics.solvers import banded, bordered, newton  # noqa: E402
from bendact_cli.mechanics.solvers.newton import _Pattern, assemble_tangent, solve_newton  # noqa: E402


def cpu_best(fn, repeat):
    best = np.inf
    out = None
    for _ in range(repeat):
        t = time.process_time()
        out = fn()
        best = min(best, time.process_time() - t)
    return best, out


def repeat_for(nf):
    return 400 if nf <= 200 else 60 if nf <= 3000 else 8 if nf <= 20000 else 3


def cpu_best_us(fn, nf):
    """Best CPU time [µs] of ``fn()``; below 1 ms per call it is timed over batches (process_time ticks
    are ~1-10 µs)."""
    reps = repeat_for(nf)
    t1, _ = cpu_best(fn, 1)
    batch = max(1, int(2e-3 / max(t1, 1e-6))) if t1 < 1e-3 else 1
    best = np.inf
    for _ in range(max(3, reps // batch)):
        t = time.process_time()
        for _ in range(batch):
            fn()
        best = min(best, (time.process_time() - t) / batch)
    return 1e6 * best


# ----------------------------------------------------------------------------- structures
def cantilever(n: int):
    """Straight 3D cantilever, 10 m, small tip load out of plane (bench_newton_peer's)."""
    sec = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=2e4, EI2=1e4, EI3=1e4)
    x, F = straight_rod((0, 0, 0), (10.0, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, sec, 10.0 / n))
    b.hold(0, "all")
    b.add_load(n, force=(0.0, 0.0, 0.01 * 3.0 * 1e4 / 10.0 ** 2))
    return b.build()


def model_tangent(m):
    """(pattern, K) of a model at a perturbed state (a generic Newton iterate)."""
    rng = np.random.default_rng(0)
    from bendact_cli.mechanics import rotations as rot
    Lc = m.characteristic_length()
    x = m.target_positions(m.positions + 0.05 * Lc * rng.standard_normal(m.positions.shape))
    F = m.target_frames(np.einsum("ijn,jkn->ikn", rot.expm_so3(0.2 * rng.standard_normal((3, m.n_nodes))), m.frames))
    pat = _Pattern(m, m.free_dofs())
    return pat, assemble_tangent(m, x, F, pat)


def captured_tangents(run):
    """The tangents (pattern, K) assembled by solve_path during ``run()``: the last one of each pattern."""
    seen = {}
    orig = bordered.assemble_tangent

    def spy(model, x, F, pat=None):
        K = orig(model, x, F, pat)
        if pat is not None:
            seen[id(pat.free_idx)] = (pat, K.copy())
        return K

    bordered.assemble_tangent = spy
    try:
        run()
    finally:
        bordered.assemble_tangent = orig
    return list(seen.values())


def tied_arch_tangent(mesh):
    from bendact_cli.design.tied_arch import analyse_tied_arch
    from test_staged_vs_tied_arch import table24_params
    import dataclasses

    p = dataclasses.replace(table24_params(), elements_per_segment=mesh)
    got = captured_tangents(lambda: analyse_tied_arch(p, ()))
    return max(got, key=lambda pk: pk[0].nf)


def two_arch_tangent():
    import test_staged_3d as s3

    got = captured_tangents(lambda: s3.run())
    return max(got, key=lambda pk: pk[0].nf)


# ----------------------------------------------------------------------------- part 1
def time_methods(pat, K):
    """(row dict) of the three factorisations of K on pattern pat."""
    nf = pat.nf
    rng = np.random.default_rng(1)
    R = rng.standard_normal((nf, 2))
    plan = pat.band_plan
    Kd = None if nf > 3000 else (K.toarray() if sp.issparse(K) else K)
    Ks = K if sp.issparse(K) else sp.csc_matrix(K)
    row = {"nf": nf, "kl": plan.kl, "ordering": plan.ordering, "choice": pat.solver,
           "est_dense": banded.estimated_cost("dense", nf, plan.nnz),
           "est_band": plan.cost(), "est_sparse": banded.estimated_cost("sparse", nf, plan.nnz)}
    old = newton.LINEAR_SOLVER
    try:
        newton.LINEAR_SOLVER = "banded"
        xb = newton._solve(K, R, pat)
        row["band"] = cpu_best_us(lambda: newton._solve(K, R, pat), nf)
    finally:
        newton.LINEAR_SOLVER = old
    row["sparse"] = cpu_best_us(lambda: newton._solve(Ks, R, False), nf)
    if Kd is not None and nf <= 3000:
        xd = newton._solve(Kd, R, True)
        row["dense"] = cpu_best_us(lambda: newton._solve(Kd, R, True), nf) if nf <= 1500 else np.nan
        row["ref"] = "dense"
    else:
        xd = newton._solve(Ks, R, False)
        row["dense"] = np.nan
        row["ref"] = "SuperLU"
    row["err"] = float(np.abs(xb - xd).max() / np.abs(xd).max())
    return row


def part1(quick):
    cases = []
    for n in ((10, 25, 100, 1000) if quick else (5, 10, 25, 50, 100, 300, 1000, 3000, 10000)):
        cases.append((f"3D cantilever {n} el.", lambda n=n: model_tangent(cantilever(n))))
    for n in ((10, 40, 200) if quick else (10, 20, 40, 80, 200, 600, 2000)):
        cases.append((f"planar elastica {n} el.", lambda n=n: model_tangent(clamped_arc_model(n, L_ELASTICA))))
    for mesh in ((2, 8, 32) if quick else (2, 4, 8, 16, 32, 64, 128)):
        cases.append((f"Table 24 tied arch, {mesh} el./segment", lambda mesh=mesh: tied_arch_tangent(mesh)))
    cases.append(("two Table 24 arches braced (3D)", two_arch_tangent))
    rows = []
    for name, make in cases:
        pat, K = make()
        row = time_methods(pat, K)
        row["case"] = name
        rows.append(row)
        print(f"  {name}: nf {row['nf']} b {row['kl']} ({row['ordering']}) -> {row['choice']}; dense "
              f"{row['dense']:.1f} band {row['band']:.1f} SuperLU {row['sparse']:.1f} µs; est {row['est_dense']:.0f} / "
              f"{row['est_band']:.0f} / {row['est_sparse']:.0f}; err {row['err']:.1e} vs {row['ref']}", flush=True)
    return rows


# ----------------------------------------------------------------------------- part 2
def with_solver(mode, fn):
    old = newton.LINEAR_SOLVER
    newton.LINEAR_SOLVER = mode
    try:
        return fn()
    finally:
        newton.LINEAR_SOLVER = old


def part2(quick):
    cases = [("elastica 10 el.", clamped_arc_model(10, L_ELASTICA), {}, 25),
             ("elastica 40 el.", clamped_arc_model(40, L_ELASTICA), {}, 25),
             ("Bathe-Bolourchi 8 el. (watched)", bathe_model(8), {"load_steps": (0.5, 0.75, 1.0)}, 15),
             ("3D cantilever 1 000 el. (watch off)", cantilever(1000), {"stability": "off"}, 5)]
    if not quick:
        cases.append(("3D cantilever 10 000 el. (watch off)", cantilever(10000), {"stability": "off"}, 3))
    rows = []
    for name, m, kw, reps in cases:
        best = {"lu": np.inf, "auto": np.inf}
        out = {}
        for _ in range(reps):
            for mode in ("lu", "auto"):
                t, r = cpu_best(lambda: with_solver(mode, lambda: solve_newton(m, record_energy=False, **kw)), 1)
                best[mode] = min(best[mode], t)
                out[mode] = r
        pat = _Pattern(m, m.free_dofs())
        a, b = out["lu"], out["auto"]
        rows.append((name, pat.nf, pat.solver, a.iterations, b.iterations, 1e3 * best["lu"], 1e3 * best["auto"],
                     float(np.abs(a.x - b.x).max()), a.success and b.success))
        print(f"  {name}: nf {pat.nf} ({pat.solver}) iterations {a.iterations} -> {b.iterations}, "
              f"{1e3 * best['lu']:.2f} -> {1e3 * best['auto']:.2f} ms, |dx| {rows[-1][7]:.1e}", flush=True)
    rows += engine_rows(quick)
    return rows


def engine_rows(quick):
    """The tied-arch engine before / after: a full verify of the Table 24 arch (activation with the T1
    search, two SLS, ULS; 8 elements per segment: 102 free DoFs, the band LU on the BFS numbering) and
    ch. 6 analyses (activation to f/a = 6 % + 3 load cases) of 4 genomes, interleaved, best CPU time."""
    import dataclasses

    from test_staged_vs_tied_arch import table24_params

    from bendact_cli.design.loads import eurocode_cases
    from bendact_cli.design.tied_arch import analyse_tied_arch

    import bench_engine_ch6 as b6

    p = dataclasses.replace(table24_params(), elements_per_segment=8)
    cases = [("Table 24 full verify, 8 el./segment", lambda: analyse_tied_arch(p, eurocode_cases(4.0)), 15)]
    probs = b6.ch6_problems(2 if quick else 4)
    cases.append((f"ch. 6 analyses of {len(probs)} genomes", lambda: [b6.engine(pr) for pr in probs], 7))
    rows = []
    for name, fn, reps in cases:
        best = {"lu": np.inf, "auto": np.inf}
        out = {}
        for _ in range(reps):
            for mode in ("lu", "auto"):
                t, r = cpu_best(lambda: with_solver(mode, fn), 1)
                best[mode] = min(best[mode], t)
                out[mode] = r
        a, b = out["lu"], out["auto"]
        if isinstance(a, list):
            ia = sum(int(st.iterations) for res in a for st in res.states)
            ib = sum(int(st.iterations) for res in b for st in res.states)
            dx = max(float(np.abs(ra.states[-1].structure.positions - rb.states[-1].structure.positions).max())
                     for ra, rb in zip(a, b))
            ok = all(r.success for r in a + b)
        else:
            ia, ib = a.newton_iterations, b.newton_iterations
            dx = max(abs(a.deflections[c][k] - b.deflections[c][k]) for c in a.deflections for k in a.deflections[c])
            ok = a.success and b.success
        rows.append((name, 102, "banded", ia, ib, 1e3 * best["lu"], 1e3 * best["auto"], dx, ok))
        print(f"  {name}: iterations {ia} -> {ib}, {1e3 * best['lu']:.2f} -> {1e3 * best['auto']:.2f} ms, "
              f"|dx| {dx:.1e}", flush=True)
    return rows


def figure(rows, path: Path):
    """Factor + solve time against the free DoFs, per method, for the rod families and the tied arch."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    families = (("3D cantilever", "s"), ("planar elastica", "o"), ("Table 24 tied arch", "^"))
    colours = {"dense": "tab:red", "band": "tab:blue", "sparse": "tab:green"}
    labels = {"dense": "dense LU (getrf)", "band": "band LU (gbtrf)", "sparse": "SuperLU"}
    for fam, marker in families:
        rs = [r for r in rows if r["case"].startswith(fam)]
        for key in ("dense", "band", "sparse"):
            pts = [(r["nf"], r[key]) for r in rs if np.isfinite(r[key])]
            if pts:
                ax.loglog(*zip(*pts), marker=marker, color=colours[key], lw=1, ms=4,
                          label=f"{labels[key]}, {fam}")
    ax.set_xlabel("free DoFs")
    ax.set_ylabel("factor + 2 solves, CPU [µs]")
    ax.set_title("Newton tangent factorisation (1 BLAS thread)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=6, ncol=1)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--no-record", action="store_true")
    ap.add_argument("--quick", action="store_true", help="fewer sizes, no 10 000-element Newton")
    args = ap.parse_args()
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load0 = os.getloadavg()[0]
    print("part 1: factor + solve", flush=True)
    r1 = part1(args.quick)
    print("part 2: solve_newton before / after", flush=True)
    r2 = part2(args.quick)
    load1 = os.getloadavg()[0]
    lines = [f"## Linear solvers (bench_linear.py, {stamp}, {platform.machine()}, {os.cpu_count()} cores, Python "
             f"{platform.python_version()}, numpy {np.__version__}, 1 BLAS thread, load average {load0:.1f} -> {load1:.1f})",
             "",
             "Factor + solve (one factorisation, two right-hand sides) of the tangent Newton factorises, best CPU time "
             "[µs]; b = half-bandwidth of the pattern's numbering (natural node-major or reverse Cuthill-McKee), "
             "choice = banded.choose (estimates dense / band / SuperLU in µs); error = max |x_band - x_ref| / max |x_ref|.",
             "",
             "| structure | free DoFs | b (ordering) | choice | est. dense / band / SuperLU | dense | band | SuperLU | band error (ref) |",
             "|---|---|---|---|---|---|---|---|---|"]
    for r in r1:
        d = "" if not np.isfinite(r["dense"]) else f"{r['dense']:.1f}"
        lines.append(f"| {r['case']} | {r['nf']} | {r['kl']} ({r['ordering']}) | {r['choice']} | "
                     f"{r['est_dense']:.0f} / {r['est_band']:.0f} / {r['est_sparse']:.0f} | {d} | {r['band']:.1f} | "
                     f"{r['sparse']:.1f} | {r['err']:.1e} ({r['ref']}) |")
    lines += ["", "solve_newton before (LINEAR_SOLVER = \"lu\": dense LU up to 150 free DoFs, SuperLU above) / after "
              "(\"auto\"), interleaved, best CPU time:", "",
              "| case | free DoFs | after: solver | iterations before / after | before [ms] | after [ms] | speed-up | max |x_after - x_before| |",
              "|---|---|---|---|---|---|---|---|"]
    for name, nf, solver, ia, ib, ta, tb, dx, ok in r2:
        lines.append(f"| {name} | {nf} | {solver} | {ia} / {ib} | {ta:.2f} | {tb:.2f} | {ta / tb:.2f}x | {dx:.1e}"
                     f"{'' if ok else ' (not converged)'} |")
    cant = [r for r in r1 if r["case"].startswith("3D cantilever") and r["nf"] >= 1800]
    if len(cant) >= 2:
        slope = np.polyfit(np.log([r["nf"] for r in cant]), np.log([r["band"] for r in cant]), 1)[0]
        lines += ["", f"Log-log slope of the band LU's time against the free DoFs (3D cantilevers, "
                  f"{cant[0]['nf']}-{cant[-1]['nf']} DoFs): {slope:.2f} (1 = O(n)). Choice rule and its constants: "
                  "bendact_cli/mechanics/solvers/banded.py. Figure: benchmarks/figures/linear_solvers.png."]
    text = "\n".join(lines)
    print(text)
    if not args.no_record:   # (the figure is part of the record: --no-record leaves the committed one)
        figure(r1, ROOT / "benchmarks" / "figures" / "linear_solvers.png")
        record_section("Linear solvers", text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
