"""Analytic consistent tangent of the Reissner-Simo element against the finite-difference one
(issue #14, goal 1), measured side by side in one run.

Run: ``.venv/bin/python benchmarks/bench_tangent.py`` — prints the tables and replaces the
"## tangent" section of benchmarks/RESULTS.md.

* element kernel: time per call of ``BeamGEM.tangent`` and ``newton.element_tangent_fd`` for
  10 .. 10 000 elements in random 3D states, and their largest relative difference;
* the same tangent (and the fused residual + tangent of one Newton iterate) through the compiled
  rod kernel (numba, extra ``fast``) beside the NumPy path (``BENDACT_NO_NUMBA=1``), and the
  kernel's first-call cost in a fresh process: compilation with an empty numba cache, then loading
  from the cache (each in its own subprocess);
* Newton on the section 3.6.1 elastica (10 and 40 elements, arc start) and the 3.6.2
  Bathe-Bolourchi bend (8 elements, 3 load steps) with either tangent: iterations, wall time.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests" / "verification"))
sys.path.insert(0, str(ROOT / "tests" / "unit"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _results import best_of, record_section  # noqa: E402
from test_beam_gem_tangent import FDOnly, random_elements  # noqa: E402
from test_ch3_formfinding import L_ELASTICA, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics.elements import _rod_kernel  # noqa: E402
from bendact_cli.mechanics.solvers.newton import element_tangent_fd, solve_newton  # noqa: E402

_FIRST_CALL = """
import time, numpy as np
t0 = time.perf_counter()
from bendact_cli.mechanics.elements import _rod_kernel
fn = _rod_kernel.kernel()
m = 4
R = np.repeat(np.eye(3)[:, :, None], m, 2)
_rod_kernel.rod_forces_tangent(fn, np.zeros((3, m)), np.ones((3, m)), R, R, np.ones(m), np.zeros((3, m)),
                               np.ones((3, m)), np.ones((3, m)), np.ones((3, m)), True)
print(time.perf_counter() - t0)
"""


def numpy_path(flag: bool):
    """Context: BENDACT_NO_NUMBA set (True) or removed (False) for the calls inside."""
    import contextlib

    @contextlib.contextmanager
    def ctx():
        old = os.environ.get("BENDACT_NO_NUMBA")
        if flag:
            os.environ["BENDACT_NO_NUMBA"] = "1"
        else:
            os.environ.pop("BENDACT_NO_NUMBA", None)
        try:
            yield
        finally:
            if old is None:
                os.environ.pop("BENDACT_NO_NUMBA", None)
            else:
                os.environ["BENDACT_NO_NUMBA"] = old
    return ctx()


def compiled_rows():
    """Per call [ms]: NumPy tangent, compiled tangent, NumPy and compiled residual + tangent at one
    state (end_forces then tangent: the fused memo), and the largest relative difference."""
    if _rod_kernel.kernel() is None:
        return []
    rows = []
    rng = np.random.default_rng(1)
    for m in (10, 40, 100, 1000, 10_000):
        g, state = random_elements(rng, m, 2.0, 0.1, True, True)
        with numpy_path(True):
            tn, Kn = best_of(lambda: g.tangent(*state))
            tnf, _ = best_of(lambda: (g.end_forces(*state), g.tangent(*state)))
        with numpy_path(False):
            tc, Kc = best_of(lambda: g.tangent(*state))
            tcf, _ = best_of(lambda: (g.end_forces(*state), g.tangent(*state)))
        err = float((np.abs(Kc - Kn).max(axis=(0, 1)) / np.abs(Kn).max(axis=(0, 1))).max())
        rows.append((m, tn * 1e3, tc * 1e3, tnf * 1e3, tcf * 1e3, err))
    return rows


def first_call_seconds():
    """(compile [s], load from cache [s]) of the kernel's first call in fresh processes."""
    import subprocess
    import tempfile
    if _rod_kernel.kernel() is None:
        return None
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
        env.pop("BENDACT_NO_NUMBA", None)
        run = lambda: float(subprocess.run([sys.executable, "-c", _FIRST_CALL], env=env, cwd=ROOT,  # noqa: E731
                                           capture_output=True, text=True, check=True).stdout)
        return run(), min(run() for _ in range(3))


def kernel_rows():
    rows = []
    rng = np.random.default_rng(0)
    for m in (10, 100, 1000, 10_000):
        g, state = random_elements(rng, m, 2.0, 0.1, True, False)
        ta, Ka = best_of(lambda: g.tangent(*state))
        tf, Kf = best_of(lambda: element_tangent_fd(g, *state), repeat=3)
        err = float((np.abs(Ka - Kf).max(axis=(0, 1)) / np.abs(Kf).max(axis=(0, 1))).max())
        rows.append((m, ta * 1e3, tf * 1e3, tf / ta, err))
    return rows


def newton_rows():
    import test_ch3_formfinding as ch3
    cases = [(f"3.6.1 elastica, {n} el. (arc start)", clamped_arc_model(n, L_ELASTICA), {}) for n in (10, 40)]
    cases.append(("3.6.2 Bathe-Bolourchi, 8 el., 3 steps", ch3.bathe_model(8), {"load_steps": (300 / 600, 450 / 600, 1.0)}))
    rows = []
    for name, model, kw in cases:
        fd_model = model.with_groups(tuple(FDOnly(g) for g in model.groups))
        ta, ra = best_of(lambda: solve_newton(model, record_energy=False, **kw))
        tf, rf = best_of(lambda: solve_newton(fd_model, record_energy=False, **kw))
        rows.append((name, ra.iterations, ta * 1e3, rf.iterations, tf * 1e3, np.abs(ra.x - rf.x).max()))
    return rows


def main():
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    lines = [f"## tangent (bench_tangent.py, {stamp}, {platform.machine()}, Python {platform.python_version()}, "
             f"numpy {np.__version__}, 1 BLAS thread)", "",
             "Best of 5 (analytic) / 3 (FD) on a shared 2-core machine; both columns from the same run.", "",
             f"Kernel used by both columns: {'compiled (numba)' if _rod_kernel.kernel() else 'NumPy'}.", "",
             "| elements | analytic [ms] | central differences [ms] | FD / analytic | max relative difference |",
             "|---|---|---|---|---|"]
    for m, ta, tf, ratio, err in kernel_rows():
        lines.append(f"| {m} | {ta:.2f} | {tf:.2f} | {ratio:.1f} | {err:.1e} |")
        print(lines[-1], flush=True)
    rows = compiled_rows()
    if rows:
        lines += ["", "Rod kernel compiled (numba) vs NumPy (`BENDACT_NO_NUMBA=1`), per call, best of 5, random 3D states "
                  "(relative rotations to 2 rad, curved, pre-strained); 'residual + tangent' = `end_forces` then "
                  "`tangent` at the same state (a Newton iterate: the memo shares the strains / the compiled tangent).", "",
                  "| elements | tangent NumPy [ms] | tangent compiled [ms] | residual + tangent NumPy [ms] | "
                  "residual + tangent compiled [ms] | speed-up (residual + tangent) | max relative difference |",
                  "|---|---|---|---|---|---|---|"]
        for m, tn, tc, tnf, tcf, err in rows:
            lines.append(f"| {m} | {tn:.3f} | {tc:.3f} | {tnf:.3f} | {tcf:.3f} | {tnf / tcf:.0f} | {err:.1e} |")
            print(lines[-1], flush=True)
        fc = first_call_seconds()
        if fc:
            lines += ["", f"First call of the compiled kernel in a fresh process (numba import included): "
                      f"{fc[0]:.1f} s with an empty cache (compilation), {fc[1]:.2f} s from the cache "
                      "(`cache=True`, best of 3; later processes on the machine)."]
            print(lines[-1], flush=True)
    lines += ["", "| Newton case | iterations (analytic) | wall [ms] (analytic) | iterations (FD) | wall [ms] (FD) | "
              "max difference of x [m] |", "|---|---|---|---|---|---|"]
    for name, ia, ta, i_f, tf, dx in newton_rows():
        lines.append(f"| {name} | {ia} | {ta:.1f} | {i_f} | {tf:.1f} | {dx:.1e} |")
        print(lines[-1], flush=True)
    path = record_section("tangent", "\n".join(lines))
    print(f"recorded in {path}")

if __name__ == "__main__":
    main()
