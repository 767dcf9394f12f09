"""Newton against OpenSees in one run, and Newton's cost per iteration against the mesh (issue 14, goal 2).

1. Same cases, same machine, same run (best CPU time of REPEAT runs each, ours and OpenSees interleaved,
   1 BLAS thread):
   - §3.6.1 clamped elastica (ends 10 m apart, tangents ±30°, L0 = 10.7246 m) at 10 and 40 elements:
     ours = ``solve_newton`` from the circular arc of length L0 (the formfind Newton start); OpenSees
     3.x = 2D ``elasticBeamColumn`` elements with the Corotational transformation, stress free
     straight (length L0), the end rotations ±30° and the end shortening 10 - L0 imposed by
     displacement control (sp constraints, LoadControl, the fewest steps that converge of 2, 4, 8, 16).
     Accuracy: the midspan height against the closed-form elastica.
   - Bathe-Bolourchi 45° bend (8 elements, R = 100 in, tip load 300 / 450 / 600 lb out of plane): ours
     = ``solve_newton`` with those load steps; OpenSees = 3D ``elasticBeamColumn`` Corotational, same
     load steps. Accuracy: tip position against Simo & Vu-Quoc's 8-element result.
   OpenSees is a peer only (not a dependency): openseespy needs LD_LIBRARY_PATH to point at its bundled
   libraries; the script re-executes itself with it set, and skips the peer with a message when
   openseespy cannot be imported.
2. Newton's cost per iteration from 10 to 10 000 elements (a clamped cantilever rod under a small
   out-of-plane tip load, 3D, one load step: sparse assembly + SuperLU above ``DENSE_LIMIT`` free
   DoFs); the curve is drawn into benchmarks/figures/newton_cost_per_iteration.png.

Run: ``.venv/bin/python benchmarks/bench_newton_peer.py [--no-record] [--max-elements N]``; replaces the
"## Newton vs OpenSees" section of benchmarks/RESULTS.md.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

_OPS_LIB = Path(sys.prefix) / "lib" / f"python{sys.version_info.major}.{sys.version_info.minor}" \
    / "site-packages" / "openseespylinux" / "lib"
if _OPS_LIB.is_dir() and str(_OPS_LIB) not in os.environ.get("LD_LIBRARY_PATH", "") and not os.environ.get("_BENCH_REEXEC"):
    env = dict(os.environ, _BENCH_REEXEC="1",
               LD_LIBRARY_PATH=f"{_OPS_LIB}:{os.environ.get('LD_LIBRARY_PATH', '')}".rstrip(":"))
    os.execve(sys.executable, [sys.executable, *sys.argv], env)

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT / "tests" / "verification"))
from _results import record_section  # noqa: E402
from test_ch3_formfinding import (  # noqa: E402
    CHORD, END_ANGLE, H_ELASTICA, L_ELASTICA, SECTION_T2, SECTION_T3, TIP_SIMO_VU_QUOC, bathe_model, clamped_arc_model,
)

from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # noqa: E402
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod  # noqa: E402
from bendact_cli.mechanics.solvers.newton import solve_newton  # noqa: E402

# best of many: the sub-millisecond cases' best of 9 scattered by +-10 % from run to run (session 8)
REPEAT = 51
BB_LEVELS = (300 / 600, 450 / 600, 1.0)

try:
    import openseespy.opensees as ops  # noqa: E402
    OPS_ERROR = ""
except Exception as exc:  # pragma: no cover - the peer is optional
    ops = None
    OPS_ERROR = f"openseespy unavailable ({type(exc).__name__}: {exc}); the OpenSees columns are skipped"


# ----------------------------------------------------------------------------- OpenSees models
def ops_elastica(n: int, steps: int):
    """2D corotational elastica by displacement control; returns (converged, iterations, midspan y).

    The straight compressed rod is an (unstable) equilibrium Newton stays on when the end shortening and
    the end rotations are imposed together; so the path is the one a user of OpenSees takes: (1) the
    end rotations ±30° imposed (sp constraints, LoadControl) with the far end free to slide (the rod
    bends into a circular arc), (2) that end pushed to the 10 m chord (DisplacementControl)."""
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    for i in range(n + 1):
        ops.node(i, i * L_ELASTICA / n, 0.0)
    ops.geomTransf("Corotational", 1)
    E, A, I = 1.0e10, 1.0e-4, 0.0208e-8          # Table 2: in-plane bending about a2 (EI2)
    assert abs(E * I - SECTION_T2.EI2) < 1e-9 * SECTION_T2.EI2 and abs(E * A - SECTION_T2.EA) < 1e-9 * SECTION_T2.EA
    for i in range(n):
        ops.element("elasticBeamColumn", i + 1, i, i + 1, A, E, I, 1)
    ops.fix(0, 1, 1, 0)
    ops.fix(n, 0, 1, 0)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    ops.sp(0, 3, END_ANGLE)
    ops.sp(n, 3, -END_ANGLE)
    ops.constraints("Transformation")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormUnbalance", 1e-8 * SECTION_T2.EI2 / (L_ELASTICA / n), 50)   # moment-scale unbalance
    ops.algorithm("Newton")
    ops.integrator("LoadControl", 1.0 / steps)
    ops.analysis("Static")
    iters = 0
    for _ in range(steps):
        if ops.analyze(1) != 0:
            return False, iters, np.nan
        iters += ops.testIter()
    ops.loadConst("-time", 0.0)
    ops.timeSeries("Linear", 2)
    ops.pattern("Plain", 2, 2)
    ops.load(n, -1.0, 0.0, 0.0)
    push = (CHORD - L_ELASTICA) - ops.nodeDisp(n, 1)
    ops.integrator("DisplacementControl", n, 1, push / steps)
    ops.analysis("Static")
    for _ in range(steps):
        if ops.analyze(1) != 0:
            return False, iters, np.nan
        iters += ops.testIter()
    return True, iters, ops.nodeCoord(n // 2, 2) + ops.nodeDisp(n // 2, 2)


def ops_bathe(n: int = 8):
    """3D corotational Bathe-Bolourchi bend; returns (converged, iterations, tip position (3,))."""
    ops.wipe()
    ops.model("basic", "-ndm", 3, "-ndf", 6)
    a = np.linspace(np.pi, 0.75 * np.pi, n + 1)
    for i, ai in enumerate(a):
        ops.node(i, 100.0 + 100.0 * np.cos(ai), 100.0 * np.sin(ai), 0.0)
    ops.fix(0, 1, 1, 1, 1, 1, 1)
    ops.geomTransf("Corotational", 1, 0.0, 0.0, 1.0)
    s = SECTION_T3
    E, G, A, J, Iy, Iz = 1.0e7, 0.5e7, 1.0, 1 / 6, 1 / 12, 1 / 12
    assert abs(G * J - s.GJ) < 1e-9 * s.GJ
    for i in range(n):
        ops.element("elasticBeamColumn", i + 1, i, i + 1, A, E, G, J, Iy, Iz, 1)
    ops.timeSeries("Linear", 1)
    ops.pattern("Plain", 1, 1)
    ops.load(n, 0.0, 0.0, 600.0, 0.0, 0.0, 0.0)
    ops.constraints("Plain")
    ops.numberer("RCM")
    ops.system("BandGeneral")
    ops.test("NormUnbalance", 1e-8 * 600.0, 100)
    ops.algorithm("Newton")
    ops.analysis("Static")
    iters, lam = 0, 0.0
    for level in BB_LEVELS:
        ops.integrator("LoadControl", level - lam)
        ops.analysis("Static")
        if ops.analyze(1) != 0:
            return False, iters, np.full(3, np.nan)
        iters += ops.testIter()
        lam = level
    tip = np.array([ops.nodeCoord(n, k + 1) + ops.nodeDisp(n, k + 1) for k in range(3)])
    return True, iters, tip


def best_pair(fa, fb, repeat=REPEAT):
    """((best CPU time [s], last result) of ``fa()``, the same of ``fb()``), the calls interleaved
    (a, b, a, b, ...): on a shared machine both see the same load; process_time (one BLAS thread:
    one core) is less disturbed by other jobs than the wall clock. ``fb`` None: only ``fa``."""
    best = [np.inf, np.inf]
    out = [None, None]
    for _ in range(repeat):
        for k, fn in enumerate((fa, fb)):
            if fn is None:
                continue
            t = time.process_time()
            out[k] = fn()
            best[k] = min(best[k], time.process_time() - t)
    return (best[0], out[0]), (best[1], out[1])


# ----------------------------------------------------------------------------- rows
def peer_rows():
    rows = []
    for n in (10, 40):
        m = clamped_arc_model(n, L_ELASTICA)
        steps = 1
        if ops is not None:
            for steps in (1, 2, 4, 8, 16):
                ok, _, _ = ops_elastica(n, steps)
                if ok:
                    break
        (t, r), (to, ops_out) = best_pair(lambda: solve_newton(m, record_energy=False),
                                          (lambda: ops_elastica(n, steps)) if ops is not None else None)
        err = abs(r.x[1, n // 2] - H_ELASTICA) / H_ELASTICA
        row = [f"3.6.1 elastica, {n} el.", f"{r.iterations} (1 step)", 1e3 * t, f"{100 * err:.3f} %"]
        if ops is not None:
            ok, it, y = ops_out
            row += [f"{it} ({steps} + {steps} steps)" if ok else "failed", 1e3 * to,
                    f"{100 * abs(y - H_ELASTICA) / H_ELASTICA:.3f} %" if ok else "", t / to]
        rows.append(row)
    m = bathe_model(8)
    (t, r), (to, ops_out) = best_pair(lambda: solve_newton(m, load_steps=BB_LEVELS, record_energy=False),
                                      (lambda: ops_bathe(8)) if ops is not None else None)
    row = ["Bathe-Bolourchi bend, 8 el., 300/450/600 lb", f"{r.iterations} (3 steps)", 1e3 * t,
           f"tip {np.round(r.x[:, -1], 2).tolist()}, |Δ| = {np.abs(r.x[:, -1] - TIP_SIMO_VU_QUOC).max():.2f} in"]
    (t_off, r_off), _ = best_pair(lambda: solve_newton(m, load_steps=BB_LEVELS, record_energy=False,
                                                       stability="off"), None)
    if ops is not None:
        ok, it, tip = ops_out
        row += [f"{it} (3 steps)" if ok else "failed", 1e3 * to,
                f"tip {np.round(tip, 2).tolist()}, |Δ| = {np.abs(tip - TIP_SIMO_VU_QUOC).max():.2f} in" if ok else "",
                t / to]
    rows.append(row)
    rows.append(["Bathe-Bolourchi, ours unwatched (stability='off')", f"{r_off.iterations} (3 steps)",
                 1e3 * t_off, f"|x - x_watched| = {np.abs(r_off.x - r.x).max():.1e} in"] +
                ([""] * 3 + [t_off / to] if ops is not None else []))
    import inspect

    from bendact_cli.mechanics.solvers import bordered
    if "predictor" in inspect.signature(bordered.solve_path).parameters:   # (absent before the option)
        (t_sec, r_sec), _ = best_pair(lambda: secant_predictor(
            lambda: solve_newton(m, load_steps=BB_LEVELS, record_energy=False)), None)
        rows.append(["Bathe-Bolourchi, ours watched, secant predictor only (before)", f"{r_sec.iterations} (3 steps)",
                     1e3 * t_sec, f"|x - x_best| = {np.abs(r_sec.x - r.x).max():.1e} in"] +
                    ([""] * 3 + [t_sec / to] if ops is not None else []))
    return rows


def secant_predictor(fn):
    """``fn()`` with solve_path's predictor forced to the secant extrapolation (the predictor before
    "best", for the before / after rows of the same run)."""
    from bendact_cli.mechanics.solvers import bordered

    orig = bordered.solve_path
    bordered.solve_path = lambda *a, **k: orig(*a, **dict(k, predictor="secant"))
    try:
        return fn()
    finally:
        bordered.solve_path = orig


def cantilever(n: int):
    """Straight 3D cantilever, 10 m, CHS-like section, small tip load out of plane (a few iterations)."""
    sec = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=2e4, EI2=1e4, EI3=1e4)
    x, F = straight_rod((0, 0, 0), (10.0, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, sec, 10.0 / n))
    b.hold(0, "all")
    b.add_load(n, force=(0.0, 0.0, 0.01 * 3.0 * 1e4 / 10.0 ** 2))   # P L^3 / (3 EI) = 1 % of the length
    return b.build()


def scaling_rows(max_elements: int):
    rows = []
    for n in (10, 30, 100, 300, 1000, 3000, 10000):
        if n > max_elements:
            break
        m = cantilever(n)
        rep = 5 if n <= 1000 else 2
        (t, r), _ = best_pair(lambda: solve_newton(m, record_energy=False, stability="off"), None, repeat=rep)
        rows.append((n, 6 * n, r.iterations, 1e3 * t, 1e3 * t / max(r.iterations, 1), r.success))
        print(f"  {n:6d} elements: {r.iterations} iterations, {1e3 * t:.1f} ms, "
              f"{1e3 * t / max(r.iterations, 1):.2f} ms / iteration", flush=True)
    return rows


def figure(rows, path: Path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = np.array([r[0] for r in rows], float)
    per = np.array([r[4] for r in rows])
    fig, ax = plt.subplots(figsize=(5.5, 4))
    ax.loglog(n, per, "o-", label="solve_newton: ms per iteration")
    ref = per[-1] * n / n[-1]
    ax.loglog(n, ref, "--", color="0.5", label="O(n) through the last point")
    ax.set_xlabel("elements")
    ax.set_ylabel("CPU time per Newton iteration [ms]")
    ax.set_title("Newton cost per iteration (3D cantilever, 6 DoF/node)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--no-record", action="store_true")
    ap.add_argument("--max-elements", type=int, default=10000)
    args = ap.parse_args()
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load = os.getloadavg()[0]
    lines = [f"## Newton vs OpenSees (bench_newton_peer.py, {stamp}, {platform.machine()}, Python "
             f"{platform.python_version()}, numpy {np.__version__}, 1 BLAS thread, load average {load:.1f})", "",
             f"Best CPU time (process_time) of {REPEAT} runs each, ours and OpenSees {'3.x (openseespy)' if ops else ''} "
             "interleaved in the same run. OpenSees: elasticBeamColumn + Corotational transformation (Euler-Bernoulli, the shear of "
             "our Reissner-Simo element is negligible here: EI/(GA h^2) < 1e-4); its time includes building "
             "the model (a few hundred microseconds).", ""]
    if OPS_ERROR:
        lines += [OPS_ERROR, ""]
    head = "| case | ours: iterations | ours [ms] | ours: accuracy |"
    sep = "|---|---|---|---|"
    if ops is not None:
        head += " OpenSees: iterations | OpenSees [ms] | OpenSees: accuracy | ours / OpenSees |"
        sep += "---|---|---|---|"
    lines += [head, sep]
    for row in peer_rows():
        cells = [c if isinstance(c, str) else (f"{c:.2f}" if c < 100 else f"{c:.0f}") for c in row]
        lines.append("| " + " | ".join(cells) + " |")
        print(lines[-1], flush=True)
    lines += ["", "Accuracy: the elastica's midspan height against the closed form; the bend's tip position "
              "[in] against Simo & Vu-Quoc's 8-element result (15.79, 47.23, 53.37).", "",
              "Newton cost per iteration (3D straight cantilever under a small tip load, one load step, "
              "stability watch off; dense LAPACK up to 150 free DoFs, SuperLU above):", "",
              "| elements | DoFs | iterations | total [ms] | per iteration [ms] | converged |",
              "|---|---|---|---|---|---|"]
    rows = scaling_rows(args.max_elements)
    for n, dofs, it, t, per, ok in rows:
        lines.append(f"| {n} | {dofs} | {it} | {t:.1f} | {per:.2f} | {ok} |")
    big = [r for r in rows if r[0] >= 300]
    if len(big) >= 2:
        slope = np.polyfit(np.log([r[0] for r in big]), np.log([r[4] for r in big]), 1)[0]
        lines += ["", f"Log-log slope of the cost per iteration from 300 to {big[-1][0]} elements: {slope:.2f} "
                  "(1 = O(n)). Figure: benchmarks/figures/newton_cost_per_iteration.png."]
    print("\n".join(lines))
    if not args.no_record:   # (the figure is part of the record: --no-record leaves the committed one)
        figure(rows, ROOT / "benchmarks" / "figures" / "newton_cost_per_iteration.png")
        record_section("Newton vs OpenSees", "\n".join(lines))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
