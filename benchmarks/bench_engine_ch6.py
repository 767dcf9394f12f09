"""Throughput of the staged engine on the ch. 6 optimiser problem (issue 14 / issue 12).

The ch. 6 analysis (configs/optimize_ch6.yaml): the 4 m GFRP tied arch of one genome, activated by
jacks to f/a = 6 % with T0 and T1 unknown (perpendicular deviators), cables locked, then the three
load cases (SLS symmetric, SLS half span, ULS symmetric) from the erected state — as stages of
``run_stages`` (tests/staged_adapters.py, what design/tied_arch.py is being migrated to), beside
``analyse_tied_arch`` on the same genomes in the same run (interleaved).

Run: ``.venv/bin/python benchmarks/bench_engine_ch6.py [--genomes N] [--profile] [--breakdown] [--no-record]``
(``BENDACT_NO_NUMBA=1``: the NumPy rod kernel even where numba is installed); replaces the "## staged engine on the ch. 6 problem" section of RESULTS.md. 1 BLAS thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import importlib.util  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from functools import partial  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))                      # benchmark the checkout this script is in
sys.path.insert(0, str(ROOT / "benchmarks"))
from _results import record_section  # noqa: E402

from bendact_cli.design import optimize as op  # noqa: E402
from bendact_cli.design.tied_arch import analyse_tied_arch  # noqa: E402
from bendact_cli.mechanics.elements import _rod_kernel  # noqa: E402
from bendact_cli.mechanics.stages import run_stages  # noqa: E402

_spec = importlib.util.spec_from_file_location("staged_adapters", ROOT / "tests" / "staged_adapters.py")
adapters = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(adapters)
CONFIG = ROOT / "configs" / "optimize_ch6.yaml"


def ch6_problems(n: int):
    """The verify problems of ``n`` distinct genomes (Sobol points of the gene bounds, seed 123)."""
    from bendact_cli.cli.sweep import build_verify_problem
    from bendact_cli.spec.optimize import load_optimize_spec, resolve_optimize

    spec, lines, _, base_data, base_path = load_optimize_spec(CONFIG)
    problem = resolve_optimize(spec, lines, base_data, base_path,
                               partial(build_verify_problem, spec_path=str(CONFIG)))[0]
    genomes = op.sobol_population(n, problem.lower, problem.upper, op.generation_rng(123, 0))
    return [problem.build_problem(problem.spec_data(g)) for g in genomes]


def engine(pr):
    s, stages, _ = adapters.tied_arch_stages(pr.params, pr.load_cases)
    return run_stages(s, stages)


def breakdown(problems, repeat: int = 3) -> list[str]:
    """Where one analysis's CPU time goes, by direct process_time of wrapped functions (not cProfile,
    which overstates Python-heavy code): the Newton-iteration kernels of solve_path (residual =
    internal forces + norm, tangent assembly, the (bordered) LU solves, unknowns' sensitivities,
    target gradients, frame updates — also where the set-up of a path calls them), the stability
    watch's inertia counts, the rest of solve_path (step control, set-up, bookkeeping), the stage
    set-up of run_stages outside solve_path and the build of the structure and stages. Each wrapper
    costs ~1 µs per call (~0.1 ms per analysis)."""
    import functools

    from bendact_cli.mechanics import rotations as rot_mod
    from bendact_cli.mechanics import stages as stages_mod
    from bendact_cli.mechanics.solvers import bordered as bo
    from bendact_cli.mechanics.solvers import stability as stab_mod

    from bendact_cli.mechanics.model import Model

    acc: dict = {}
    depth: dict = {}   # label -> calls open (a call inside another of the same label counts once)

    def wrap(owner, name, label):
        f = getattr(owner, name)

        @functools.wraps(f)
        def timed(*a, **k):
            if depth.get(label):
                return f(*a, **k)
            depth[label] = 1
            t = time.process_time()
            try:
                return f(*a, **k)
            finally:
                acc[label] = acc.get(label, 0.0) + time.process_time() - t
                depth[label] = 0
        setattr(owner, name, timed)
        return owner, name, f

    kernels = [("_measure", "residual (internal forces, norm)"), ("_measure_free", "residual (internal forces, norm)"),
               ("assemble_tangent", "tangent assembly"),
               ("_solve_bordered", "LU solves"), ("_solve_dense_or_sparse", "LU solves"), ("lu_dense", "LU solves"),
               ("lu_solve_dense", "LU solves"), ("_sensitivity", "unknowns' sensitivities"),
               ("_target_gradients", "target gradients")]
    saved = [wrap(bo, n, lab) for n, lab in kernels]
    # (solve_path's residual takes the internal forces from its memo or the Model; the run_stages calls
    # outside solve_path — reactions of released supports — are not Newton work but rare here)
    saved.append(wrap(Model, "internal_forces", "residual (internal forces, norm)"))
    saved.append(wrap(rot_mod, "rotate_frames", "frame updates"))
    # (the compiled whole loop of the plain Newton steps: forces, tangent, LU and update per iteration in one
    # call; not Python of solve_path)
    saved.append(wrap(bo._pk, "loop", "compiled plain Newton loop (_plain_kernel)"))
    saved.append(wrap(stab_mod, "tangent_inertia", "inertia counts (stability watch)"))
    saved.append(wrap(stages_mod, "solve_path", "solve_path"))
    saved.append(wrap(adapters, "tied_arch_stages", "build (structure, stages)"))
    try:
        for pr in problems:
            engine(pr)
        acc.clear()
        t0 = time.process_time()
        for _ in range(repeat):
            for pr in problems:
                engine(pr)
        total = (time.process_time() - t0) / (repeat * len(problems))
    finally:
        for owner, name, f in saved:
            setattr(owner, name, f)
    per = {k: v / (repeat * len(problems)) for k, v in acc.items()}
    labels = list(dict.fromkeys(lab for _, lab in kernels)) + ["frame updates", "compiled plain Newton loop (_plain_kernel)"]
    newton = sum(per.get(lab, 0.0) for lab in labels)
    inertia = per.get("inertia counts (stability watch)", 0.0)
    sp = per.get("solve_path", 0.0)
    build = per.get("build (structure, stages)", 0.0)
    rows = [("Newton-iteration kernels of solve_path", newton)] + [(f"  - {lab}", per.get(lab, 0.0)) for lab in labels]
    rows += [("inertia counts of the stability watch (stability.tangent_inertia)", inertia),
             ("rest of solve_path (step control, path set-up, predictor, bookkeeping)", sp - newton - inertia),
             ("stage set-up of run_stages outside solve_path (_prepare, models, results)", total - build - sp),
             ("build of the structure and stages (tied_arch_stages)", build)]
    out = [f"Where one analysis's CPU time goes ({len(problems)} genomes x {repeat}, direct process_time of "
           f"wrapped functions, total {1e3 * total:.1f} ms per analysis with the wrappers):", ""]
    out += [f"| {name} | {1e3 * v:.2f} ms | {100 * v / total:.0f} % |" for name, v in rows]
    out[2:2] = ["| | per analysis | share |", "|---|---|---|"]
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--genomes", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true")
    ap.add_argument("--no-record", action="store_true")
    ap.add_argument("--note", default="")
    ap.add_argument("--breakdown", action="store_true",
                    help="also time the parts of an analysis (Newton kernels, watch, step control, set-up)")
    args = ap.parse_args()
    problems = ch6_problems(args.genomes)
    engine(problems[0])
    analyse_tied_arch(problems[0].params, problems[0].load_cases, options=problems[0].options)   # warm up
    t_eng = np.full(len(problems), np.inf)
    t_arch = np.full(len(problems), np.inf)
    ok_eng = np.zeros(len(problems), bool)
    ok_arch = np.zeros(len(problems), bool)
    its = np.zeros(len(problems), int)
    dx = np.full(len(problems), np.nan)
    # with numba: the engine also with the NumPy rod kernel, interleaved (the same run, a fair ratio)
    compare = _rod_kernel.kernel() is not None and not os.environ.get("BENDACT_NO_NUMBA")
    t_np = np.full(len(problems), np.inf)
    dx_np = np.zeros(len(problems))
    for _ in range(args.repeat):
        for i, pr in enumerate(problems):
            t = time.process_time()
            r = engine(pr)
            t_eng[i] = min(t_eng[i], time.process_time() - t)
            t = time.process_time()
            a = analyse_tied_arch(pr.params, pr.load_cases, options=pr.options)
            t_arch[i] = min(t_arch[i], time.process_time() - t)
            if compare:
                os.environ["BENDACT_NO_NUMBA"] = "1"
                t = time.process_time()
                rn = engine(pr)
                t_np[i] = min(t_np[i], time.process_time() - t)
                del os.environ["BENDACT_NO_NUMBA"]
                if r.success and rn.success:
                    dx_np[i] = max(np.abs(s1.x - s2.x).max() for s1, s2 in zip(r.states, rn.states)) / pr.params.rod_length
            ok_eng[i], ok_arch[i] = r.success, a.success
            its[i] = sum(st.iterations for st in r.states)
            if r.success and a.success:
                last = pr.load_cases[-1].name
                span = pr.params.rod_length
                dx[i] = np.abs(r.state(last).x[:2] - a.cases[last].x[:2]).max() / span \
                    if hasattr(a, "cases") and last in getattr(a, "cases", {}) else np.nan
    both = ok_eng & ok_arch
    te, ta = t_eng[both].mean(), t_arch[both].mean()
    # back to back, as the optimiser and the sweeps run them: the same job over all genomes in turn (the
    # interleaved runs above alternate three jobs, which evicts the per-topology caches and the CPU's)
    t_b2b = {"eng": np.full(len(problems), np.inf), "arch": np.full(len(problems), np.inf)}
    for _ in range(args.repeat):
        for key, job in (("eng", engine),
                         ("arch", lambda pr: analyse_tied_arch(pr.params, pr.load_cases, options=pr.options))):
            for i, pr in enumerate(problems):
                t = time.process_time()
                job(pr)
                t_b2b[key][i] = min(t_b2b[key][i], time.process_time() - t)
    tbe, tba = t_b2b["eng"][both].mean(), t_b2b["arch"][both].mean()
    kernel = "compiled (numba)" if _rod_kernel.kernel() is not None else "NumPy"
    lines = [f"## staged engine on the ch. 6 problem (bench_engine_ch6.py, "
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {platform.machine()}, Python "
             f"{platform.python_version()}, numpy {np.__version__}, 1 BLAS thread, load average "
             f"{os.getloadavg()[0]:.1f})", "",
             f"{len(problems)} genomes of configs/optimize_ch6.yaml (Sobol, seed 123); one analysis = activation "
             "to f/a = 6 % (T0, T1 unknown), erected, SLS symmetric, SLS half span, ULS symmetric; best CPU time (process_time, 1 BLAS thread: one core) of "
             f"{args.repeat} per genome, the two interleaved. Rod kernel: {kernel}. {args.note}", "",
             "| | run_stages (staged adapter) | analyse_tied_arch |", "|---|---|---|",
             f"| converged | {ok_eng.sum()} / {len(problems)} | {ok_arch.sum()} / {len(problems)} |",
             f"| mean time per analysis [ms] | {1e3 * te:.1f} | {1e3 * ta:.1f} |",
             f"| analyses / s (one core) | {1 / te:.1f} | {1 / ta:.1f} |",
             f"| back to back (each job over all genomes in turn): mean time per analysis [ms] | {1e3 * tbe:.1f} | "
             f"{1e3 * tba:.1f} |",
             f"| back to back: analyses / s (one core) | {1 / tbe:.1f} | {1 / tba:.1f} |",
             f"| Newton iterations per analysis (engine, mean) | {its[both].mean():.1f} | |",
             f"| CPU per Newton iteration (engine, incl. the stage set-up) [ms] | {1e3 * te / its[both].mean():.2f} | |", ""]
    if compare:
        tn = t_np[both].mean()
        lines[-1:-1] = [f"| run_stages with the NumPy rod kernel (BENDACT_NO_NUMBA=1, interleaved) [ms] | {1e3 * tn:.1f} "
                        f"({1e3 * tn / its[both].mean():.2f} per iteration; compiled / NumPy = {te / tn:.2f}) | |"]
        lines.append(f"Compiled vs NumPy rod kernel: largest difference of the stage states {dx_np.max():.1e} of the span.")
    if np.isfinite(dx).any():
        lines.append(f"Largest difference of the final states: {np.nanmax(dx):.1e} of the span.")
    print("\n".join(lines))
    if args.breakdown:
        lines += [""] + breakdown(problems[:8])
        print("\n".join(lines[-15:]))
    if args.profile:
        prof = cProfile.Profile()
        prof.enable()
        for pr in problems[:8]:
            engine(pr)
        prof.disable()
        st = pstats.Stats(prof)
        total = st.total_tt
        rows = sorted(((v[3], k) for k, v in st.stats.items()), reverse=True)
        lines += ["", f"Where the engine's time goes (8 genomes under cProfile, cumulative, total {total:.2f} s):"]
        for cum, (fname, line, fn) in rows[:40]:
            if "bendact_cli" in fname or "staged_adapters" in fname:
                lines.append(f"  - {Path(fname).name}:{fn}: {cum / 8 * 1e3:.1f} ms per analysis ({100 * cum / total:.0f} %)")
        print("\n".join(lines[-25:]))
    if not args.no_record:
        record_section("staged engine on the ch. 6 problem", "\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
