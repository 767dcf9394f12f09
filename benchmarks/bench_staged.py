"""Benchmark of the staged-analysis engine (mechanics/stages.py + solvers/bordered.py) against
``analyse_tied_arch`` (design/tied_arch.py), same machine, same run, interleaved.

Job: the Table 24 arch (row 3: T0 = 11.678 kN, T1 solved for perpendicular deviators; and row 6 with a
rise-to-span target f/a = 0.1811, T0 unknown too) — activation + 2 load cases (SLS symmetric, SLS half
span). The engine's time includes building the Structure and the stage list (tests/staged_adapters.py,
the blueprint of the migration). Also reported: the largest difference of the states (positions over
the span), iterations, and where the engine's time goes (per stage).

Run: ``.venv/bin/python benchmarks/bench_staged.py [--append]`` (``--append`` replaces its section of RESULTS.md).
BLAS threads are limited to 1 (small dense systems).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import cProfile  # noqa: E402
import importlib.util  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # benchmark the checkout this script is in

from bendact_cli.design.loads import eurocode_cases  # noqa: E402
from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch  # noqa: E402
from bendact_cli.mechanics import sections as sec  # noqa: E402
from bendact_cli.mechanics.stages import run_stages  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("staged_adapters", ROOT / "tests" / "staged_adapters.py")
adapters = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(adapters)

E, G = 30e9, 3e9
REPEAT = 7


def params(mesh, T0=11678.0, rise=None):
    I = 23.72e3 / E  # noqa: E741
    R = (I / (np.pi / 4 * (1 - 0.9**4))) ** 0.25
    s = sec.chs(2 * R, t=0.1 * R)
    rope = sec.WireRope(d=0.010, E=110e9, fu=1570e6)
    return TiedArchParams(4.0, E * s.I, E * s.A, G * s.A_shear, (1.0, 2.0, 3.0), (0.3, 0.4, 0.3),
                          cable_EA=rope.EA, cable_breaking_force=rope.breaking_force, cable_forces=(T0, T0),
                          elements_per_segment=mesh, rise_to_span=rise)


def engine(p, cases):
    s, stages, am = adapters.tied_arch_stages(p, cases)
    return run_stages(s, stages), am


def run_case(p, cases):
    t_ref, t_eng, t_run = np.inf, np.inf, np.inf
    ref = res = None
    for _ in range(REPEAT):   # interleaved: both see the same machine load
        t = time.perf_counter()
        ref = analyse_tied_arch(p, cases)
        t_ref = min(t_ref, time.perf_counter() - t)
        t = time.perf_counter()
        s, stages, am = adapters.tied_arch_stages(p, cases)
        t1 = time.perf_counter()
        res = run_stages(s, stages)
        t2 = time.perf_counter()
        t_eng = min(t_eng, t2 - t)
        t_run = min(t_run, t2 - t1)
    assert ref.success and res.success
    dx = max(np.abs(res.state(c.name).x - ref.cases[c.name].x).max() for c in cases) / p.rod_length
    its = sum(st.iterations for st in res.states)
    per_stage = ", ".join(f"{st.name} {st.wall_time * 1e3:.0f} ms / {st.iterations} it." for st in res.states)
    return t_ref, ref.newton_iterations, t_eng, t_run, its, dx, per_stage


def profile_engine(p, cases, top=8):
    pr = cProfile.Profile()
    pr.enable()
    engine(p, cases)
    pr.disable()
    st = pstats.Stats(pr)
    total = st.total_tt
    rows = []
    for func, (cc, nc, tt, ct, callers) in st.stats.items():
        name = f"{Path(func[0]).name}:{func[2]}"
        if any(k in name for k in ("assemble_tangent", "element_tangent_fd", "relative_residual", "_sensitivity",
                                   "_target_gradients", "_solve_bordered", "internal_forces", "_prepare",
                                   "member_states")):
            rows.append((ct, name))
    rows.sort(reverse=True)
    return total, rows[:top]


def main(append: bool):
    cases = eurocode_cases(4.0, sls_patterns=("symmetric", "half_span"), uls_patterns=())
    jobs = [("row 3, T0 = 11.678 kN, T1 for perpendicular deviators", lambda m: params(m)),
            ("row 6, f/a = 0.1811 target (T0, T1 unknown)", lambda m: params(m, T0=0.0, rise=0.1811))]
    head = ("| job | el/segment | analyse_tied_arch [ms] | Newton it. | engine [ms] | of which run_stages [ms] "
            "| Newton it. | engine / tied_arch | max |x_engine - x_tied_arch| / span |\n"
            "|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    notes = []
    for label, mk in jobs:
        for mesh in (4, 8, 16):
            t_ref, it_ref, t_eng, t_run, it_eng, dx, per_stage = run_case(mk(mesh), cases)
            lines.append(f"| {label} | {mesh} | {t_ref * 1e3:.1f} | {it_ref} | {t_eng * 1e3:.1f} | {t_run * 1e3:.1f} | "
                         f"{it_eng} | {t_eng / t_ref:.2f} | {dx:.1e} |")
            if mesh == 8:
                notes.append(f"- {label}, 8 el/segment, engine per stage: {per_stage}")
            print(lines[-1], flush=True)
    total, prof = profile_engine(params(8), cases)
    prof_txt = "\n".join(f"  - {name}: {ct * 1e3:.0f} ms ({100 * ct / total:.0f} %)" for ct, name in prof)
    stamp = time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())
    ratios = [float(ln.split("|")[8]) for ln in lines[1:]]
    text = (f"## staged engine vs analyse_tied_arch (bench_staged.py)\n\n{stamp}, "
            f"{platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}, 1 BLAS thread, "
            f"best of {REPEAT}, the two interleaved in the same run. Table 24 arch, activation + SLS symmetric + "
            "SLS half span; the engine's time includes building the Structure and the stages (the adapter also "
            "calls build_tied_arch for the mesh, a second build the migration removes); 'run_stages' is the solve "
            "alone.\n\n"
            + "\n".join(lines) + "\n\n" + "\n".join(notes)
            + "\n\nWhere the engine's time goes (row 3, 8 el/segment, cProfile, cumulative, total "
              f"{total * 1e3:.0f} ms under the profiler):\n{prof_txt}\n\n"
            f"Reading: engine / tied_arch = {min(ratios):.2f}-{max(ratios):.2f} in this run (load average "
            f"{os.getloadavg()[0]:.1f}; wall times on this shared machine vary by tens of percent between runs). "
            "Session 3 measured 1.25-1.6 (1.11-1.46 with the analytic rod tangent) before the engine's speed-ups "
            "of session 4 (patterns cached across stages, member states on first use, one scatter of the internal "
            "forces, the converged tangent reused from the last iterate). The ch. 6 throughput: "
            "bench_engine_ch6.py.\n")
    print(text)
    if append:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from _results import record_section
        record_section("staged engine vs analyse_tied_arch", text)


if __name__ == "__main__":
    main("--append" in sys.argv)
