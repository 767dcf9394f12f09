"""Tied arch activation start (issue 14 goal 4): the one-stage activation from the sine start against the
former two stages from the flat rod ("activation" by the jack ramp, then "rise_to_span" to the target).

For the 24 ch. 6 genomes (configs/optimize_ch6.yaml, Sobol seed 123, as bench_engine_ch6.py) and a family of
other arches with a rise-to-span target (spans, deviator counts, meshes, rigid deviators, one force per
cable): Newton iterations per stage, CPU time per analysis (tied_arch_stages + run_stages, best of
``--repeat``, the two interleaved), the largest difference of the activated / erected / load-case states
(max |dx| / span) and, for the ch. 6 genomes, of the GA fitness (DesignProblem.evaluate). The former
stages are obtained in the same run by switching off ``tied_arch._one_stage_activation``.

Run: ``.venv/bin/python benchmarks/bench_activation_start.py [--genomes N] [--repeat R] [--no-record]``;
replaces the "## tied arch activation start" section of RESULTS.md. 1 BLAS thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from contextlib import contextmanager  # noqa: E402
from dataclasses import replace  # noqa: E402
from functools import partial  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
from _results import record_section  # noqa: E402

from bendact_cli.design import optimize as op  # noqa: E402
from bendact_cli.design import tied_arch as ta  # noqa: E402
from bendact_cli.design.loads import eurocode_cases  # noqa: E402
from bendact_cli.mechanics.stages import run_stages  # noqa: E402

CONFIG = ROOT / "configs" / "optimize_ch6.yaml"


@contextmanager
def former_stages():
    """The former activation: two stages from the flat rod (the one-stage rule switched off)."""
    keep = ta._one_stage_activation
    ta._one_stage_activation = lambda p: False
    try:
        yield
    finally:
        ta._one_stage_activation = keep


def ch6_problem_and_genomes(n: int):
    from bendact_cli.cli.sweep import build_verify_problem
    from bendact_cli.spec.optimize import load_optimize_spec, resolve_optimize

    spec, lines, _, base_data, base_path = load_optimize_spec(CONFIG)
    problem = resolve_optimize(spec, lines, base_data, base_path,
                               partial(build_verify_problem, spec_path=str(CONFIG)))[0]
    genomes = op.sobol_population(n, problem.lower, problem.upper, op.generation_rng(123, 0))
    return problem, genomes


def family():
    """(name, params, load cases): arches with a rise-to-span target beside the ch. 6 genomes."""
    sys.path.insert(0, str(ROOT / "tests" / "verification"))
    from test_staged_vs_tied_arch import arch, table24_params

    out = []
    for fa in (0.03, 0.06):
        out.append((f"Table 24 arch, f/a {fa}", replace(table24_params(), cable_forces=(0.0, 0.0), rise_to_span=fa),
                    eurocode_cases(4.0)))
    for L, n, h, EI, eps, kw in ((4.0, 1, 0.4, 23.72e3, 8, {}), (4.0, 2, 0.4, 23.72e3, 6, {}),
                                 (6.0, 5, 0.5, 60e3, 4, {}), (8.0, 7, 0.6, 120e3, 3, {"deviator_joint": "rigid"}),
                                 (10.0, 3, 0.8, 200e3, 12, {}), (5.0, 4, 0.45, 40e3, 5, {"deviator_joint": "rigid"})):
        nf = (n + 2) // 2
        p = arch(L, n, h, EI=EI, cable_forces=(0.0,) * nf, rise_to_span=0.05, elements_per_segment=eps, **kw)
        out.append((f"L {L:g} m, {n} {kw.get('deviator_joint', 'pinned')} deviators, {eps} el./segment, f/a 0.05",
                    p, eurocode_cases(L)))
    for L, n, h, EI, eps, fa, kw in ((6.0, 5, 0.5, 60e3, 4, 0.10, {}), (10.0, 3, 0.8, 200e3, 4, 0.08, {"deviator_joint": "rigid"}),
                                     (5.0, 4, 0.45, 40e3, 3, 0.15, {"deviator_joint": "rigid"}), (4.0, 3, 0.4, 23.72e3, 4, 0.2, {})):
        nf = (n + 2) // 2
        p = arch(L, n, h, EI=EI, cable_forces=(0.0,) * nf, rise_to_span=fa, elements_per_segment=eps, **kw)
        out.append((f"L {L:g} m, {n} {kw.get('deviator_joint', 'pinned')} deviators, {eps} el./segment, f/a {fa:g}",
                    p, eurocode_cases(L)))
    p = ta.TiedArchParams(rod_length=4.0, deviator_positions=(0.9, 2.1, 3.2), deviator_lengths=(0.28, 0.42, 0.3),
                          cable_EA=table24_params().cable_EA, cable_forces=(0.0,) * 4, elements_per_segment=5,
                          rise_to_span=0.06, EI=table24_params().EI, EA=table24_params().EA, GA=table24_params().GA)
    out.append(("L 4 m, asymmetric deviators, one force per cable, f/a 0.06", p,
                eurocode_cases(4.0, sls_patterns=("half_span",), uls_patterns=())))
    return out


def engine(p, cases):
    s, stages, _ = ta.tied_arch_stages(p, cases)
    return run_stages(s, stages)


def compare(p, cases, repeat):
    """(iterations per stage new, old, ms new, old, max |dx| / span, success new, old)."""
    t_new = t_old = np.inf
    for _ in range(repeat):
        t = time.process_time()
        new = engine(p, cases)
        t_new = min(t_new, time.process_time() - t)
        with former_stages():
            t = time.process_time()
            old = engine(p, cases)
            t_old = min(t_old, time.process_time() - t)
    dx = np.nan
    if new.success and old.success:
        act_old = old.state("rise_to_span") if any(st.name == "rise_to_span" for st in old.states) else old.state("activation")
        pairs = [(new.state("activation"), act_old)] + [(new.state(n), old.state(n))
                                                        for n in ["erected"] + [c.name for c in cases]]
        dx = max(np.abs(a.x - b.x).max() for a, b in pairs) / p.rod_length
    its = lambda r: {st.name: st.iterations for st in r.states}  # noqa: E731
    return its(new), its(old), 1e3 * t_new, 1e3 * t_old, dx, new.success, old.success


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--genomes", type=int, default=24)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    problem, genomes = ch6_problem_and_genomes(args.genomes)
    probs = [problem.build_problem(problem.spec_data(g)) for g in genomes]
    engine(probs[0].params, probs[0].load_cases)          # warm up (numba)
    rows = [compare(pr.params, pr.load_cases, args.repeat) for pr in probs]
    fit_new = np.array([problem.evaluate(g)["fitness"] for g in genomes])
    with former_stages():
        fit_old = np.array([problem.evaluate(g)["fitness"] for g in genomes])
    dfit = np.abs(fit_new - fit_old) / np.maximum(np.abs(fit_old), 1e-300)
    names = ["activation", "rise_to_span", "erected"] + [c.name for c in probs[0].load_cases]
    mean_new = {k: np.mean([r[0].get(k, 0) for r in rows]) for k in names}
    mean_old = {k: np.mean([r[1].get(k, 0) for r in rows]) for k in names}
    ok_new, ok_old = sum(r[5] for r in rows), sum(r[6] for r in rows)
    ms_new, ms_old = np.mean([r[2] for r in rows]), np.mean([r[3] for r in rows])
    lines = [f"## tied arch activation start (bench_activation_start.py, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"{platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}, 1 BLAS thread, "
             f"load average {os.getloadavg()[0]:.1f})", "",
             "With a rise-to-span target (default supports, no designed initial shape, f/a <= 0.3) the activation is "
             "one stage: the f/a target and the perpendicular deviators at once, T0 and the inner family forces "
             "unknown, at full force from the rod on a half sine of the target f/a (zero end moments, deviators "
             "perpendicular: design/tied_arch.py `_sine_start`). Before: stage \"activation\" by the jack ramp from the "
             "flat rod at a shallow T0 guess, then stage \"rise_to_span\" to the target. The two interleaved in one run "
             f"(tied_arch_stages + run_stages, best CPU time of {args.repeat}).", "",
             f"{len(genomes)} ch. 6 genomes (configs/optimize_ch6.yaml, Sobol seed 123): converged {ok_new} / {ok_old} "
             "(one stage / two stages).", "",
             "| Newton iterations per stage (mean) | " + " | ".join(names) + " | total | ms per analysis | analyses / s |",
             "|---" * (len(names) + 4) + "|",
             "| two stages from the flat rod (before) | " + " | ".join(f"{mean_old[k]:.2f}" for k in names)
             + f" | {sum(mean_old.values()):.2f} | {ms_old:.1f} | {1e3 / ms_old:.0f} |",
             "| one stage from the sine start (now) | " + " | ".join(f"{mean_new[k]:.2f}" for k in names)
             + f" | {sum(mean_new.values()):.2f} | {ms_new:.1f} | {1e3 / ms_new:.0f} |", "",
             f"Same states: largest max |dx| / span over the activated, erected and load-case states "
             f"{np.nanmax([r[4] for r in rows]):.1e}; largest relative difference of the GA fitness {dfit.max():.1e} "
             "(DesignProblem.evaluate, the whole verify design).", "",
             "Family (rise-to-span target; the other supports, designed initial shapes and f/a > 0.3 keep the two "
             "stages, and so do arches with given forces such as the Table 24 rows, T0 given: unchanged; one CPU "
             "time each):", "",
             "| arch | activation iterations one stage / two stages | ms one / two | max abs(dx) / span |",
             "|---|---|---|---|"]
    for name, p, cases in family():
        n_, o_, tn, to, dx, sn, so = compare(p, cases, 1)
        a_new = n_.get("activation", 0) + n_.get("rise_to_span", 0)
        a_old = o_.get("activation", 0) + o_.get("rise_to_span", 0)
        st = "" if (sn and so) else f" (converged: {sn} / {so})"
        lines.append(f"| {name} | {a_new} / {a_old} ({o_.get('activation', 0)} + {o_.get('rise_to_span', 0)}){st} | "
                     f"{tn:.1f} / {to:.1f} | {dx:.1e} |")
    print("\n".join(lines))
    if not args.no_record:
        record_section("tied arch activation start", "\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
