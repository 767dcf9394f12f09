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
  Bathe-Bolourchi bend (8 elements, 3 load steps) with either tangent: iterations, wall time;
* the RigidLink (eccentric rigid deviators / joints): analytic tangent against central differences
  on random 3D states (relative rotations to 2.9 rad, offsets), time per Newton iterate (end forces +
  tangent) either way, and the plain-Newton residual traces of a tied arch over rigid deviators
  with either link tangent;
* cables and struts: time per Newton iterate (end forces + tangent + axial force at one state) of the
  implementation before the one-pass kernel (its formulas, reproduced below: chord per call,
  separate force / tangent assembly), the one-pass NumPy path (memo) and the compiled kernel;
* the ch. 6 tied-arch analysis of bench_engine_ch6.py with the cable / strut methods of before (the
  same reproduced formulas, patched in) and as they are, interleaved genome by genome in this process:
  CPU time per analysis, iterations, largest difference of the stage states.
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
sys.path.insert(0, str(ROOT))                      # benchmark the checkout this script is in
sys.path.insert(0, str(ROOT / "tests" / "verification"))
sys.path.insert(0, str(ROOT / "tests" / "unit"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from _results import best_of, record_section  # noqa: E402
from test_beam_gem_tangent import FDOnly, random_elements  # noqa: E402
from test_link_axial_kernels import deviator_tied_arch, newton_trace, random_axial, random_links  # noqa: E402
from test_ch3_formfinding import L_ELASTICA, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics.elements import _axial_kernel, _rod_kernel  # noqa: E402
from bendact_cli.mechanics.elements.cable import Cable  # noqa: E402
from bendact_cli.mechanics.elements.truss import Truss, axial_end_forces, axial_tangent, chord  # noqa: E402
from bendact_cli.mechanics.structure import RigidLink  # noqa: E402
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


def link_rows():
    """Per RigidLink count: Newton iterate (end_forces + tangent) analytic [ms], with the FD tangent
    [ms], largest relative difference of the tangents, largest relative rotation [rad]."""
    rows = []
    rng = np.random.default_rng(2)
    for k in (1, 4, 20, 100, 1000):
        link, state = random_links(rng, k, 2.9, 0.4)
        ta, Ka = best_of(lambda: (link.end_forces(*state), link.tangent(*state))[1], repeat=7)
        tf, Kf = best_of(lambda: (link.end_forces(*state), element_tangent_fd(link, *state))[1], repeat=5)
        err = float((np.abs(Ka - Kf).max(axis=(0, 1)) / np.abs(Kf).max(axis=(0, 1))).max())
        th = float(np.linalg.norm(link._errors(*state)[2], axis=0).max())
        rows.append((k, ta * 1e3, tf * 1e3, err, th))
    return rows


def link_traces():
    """Plain-Newton |r|∞ traces (from the converged 80 % load state to 100 %) of the deviator tied
    arch with the analytic and the FD link tangent, for two joint stiffness factors."""
    out = []
    for sf in (1.0, 1e3):
        s = deviator_tied_arch(sf)
        m = s.model()
        fd = m.with_groups(tuple(FDOnly(g) if isinstance(g, RigidLink) else g for g in m.groups))
        start = solve_newton(m.with_loads(0.8 * m.nodal_loads), record_energy=False, stability="off")
        out.append((sf, newton_trace(m, start.x, start.frames, 7), newton_trace(fd, start.x, start.frames, 7)))
    return out


def _legacy_truss_iterate(t, xa, xb):
    """The strut's Newton iterate before the one-pass kernel (its code then): chord in each call."""
    return _legacy_truss_end_forces(t, xa, xb), _legacy_truss_tangent(t, xa, xb), _legacy_truss_axial_force(t, xa, xb)


def _legacy_cable_state(c, xa, xb):
    L, e = chord(xa, xb)
    fm = c.force_mode
    L0 = np.where(fm, 1.0, c.rest_length)
    stretch = c.EA * (L - L0) / L0
    N = np.where(fm, np.where(fm, c.prescribed_force, 0.0), np.maximum(stretch, 0.0))
    return L, e, N, L0, ~fm & (stretch > 0.0)


def _legacy_cable_iterate(c, xa, xb):
    """The cable's Newton iterate before the one-pass kernel (its code then): _state in each call."""
    L, e, N, L0, taut = _legacy_cable_state(c, xa, xb)
    return axial_end_forces(N, e), _legacy_cable_tangent(c, xa, xb), _legacy_cable_state(c, xa, xb)[2]


def _legacy_cable_tangent(c, xa, xb, Ra=None, Rb=None):
    L, e, N, L0, taut = _legacy_cable_state(c, xa, xb)
    fm = c.force_mode
    k_mat = c.EA / L0
    return axial_tangent(np.where(fm, 0.0, np.where(taut, k_mat, c.slack_tangent_fraction * k_mat)), N, L, e)


def _legacy_truss_end_forces(t, xa, xb, Ra=None, Rb=None):
    L, e = chord(xa, xb)
    return axial_end_forces(t.EA * (L - t.rest_length) / t.rest_length, e)


def _legacy_truss_tangent(t, xa, xb, Ra=None, Rb=None):
    L, e = chord(xa, xb)
    N = t.EA * (L - t.rest_length) / t.rest_length
    return axial_tangent(t.EA / t.rest_length, N, L, e)


def _legacy_truss_axial_force(t, xa, xb, Ra=None, Rb=None):
    L, _ = chord(xa, xb)
    return t.EA * (L - t.rest_length) / t.rest_length


#: the cable / strut methods before the one-pass kernel (each method its own chord / state)
_LEGACY = {
    (Cable, "end_forces"): lambda self, xa, xb, Ra=None, Rb=None: axial_end_forces(*_legacy_cable_state(self, xa, xb)[2::-1][:2]),
    (Cable, "tangent"): _legacy_cable_tangent,
    (Cable, "axial_force"): lambda self, xa, xb, Ra=None, Rb=None: _legacy_cable_state(self, xa, xb)[2],
    (Cable, "is_slack"): lambda self, xa, xb, Ra=None, Rb=None: ~self.force_mode & ~_legacy_cable_state(self, xa, xb)[4],
    (Truss, "end_forces"): _legacy_truss_end_forces,
    (Truss, "tangent"): _legacy_truss_tangent,
    (Truss, "axial_force"): _legacy_truss_axial_force,
}


def ch6_rows(n_genomes=24, repeat=3):
    """(before [ms], after [ms], iterations before, after, largest state difference / span) of the
    ch. 6 analysis: legacy cable / strut methods patched in, or not, alternately per genome."""
    import bench_engine_ch6 as ch6
    problems = ch6.ch6_problems(n_genomes)
    current = {k: getattr(*k) for k in _LEGACY}

    def run(pr, legacy):
        for (cls, name), fn in (_LEGACY if legacy else current).items():
            setattr(cls, name, fn)
        try:
            t = time.process_time()
            r = ch6.engine(pr)
            return time.process_time() - t, r
        finally:
            for (cls, name), fn in current.items():
                setattr(cls, name, fn)

    run(problems[0], True), run(problems[0], False)
    tb, ta = np.full(len(problems), np.inf), np.full(len(problems), np.inf)
    ib, ia, dx = np.zeros(len(problems)), np.zeros(len(problems)), np.zeros(len(problems))
    for rep in range(repeat):
        for i, pr in enumerate(problems):
            order = (True, False) if (rep + i) % 2 == 0 else (False, True)
            out = {legacy: run(pr, legacy) for legacy in order}
            tb[i], ta[i] = min(tb[i], out[True][0]), min(ta[i], out[False][0])
            rb, ra = out[True][1], out[False][1]
            assert rb.success and ra.success
            ib[i], ia[i] = sum(s.iterations for s in rb.states), sum(s.iterations for s in ra.states)
            dx[i] = max(np.abs(s1.x - s2.x).max() for s1, s2 in zip(rb.states, ra.states)) / pr.params.rod_length
    return 1e3 * tb.mean(), 1e3 * ta.mean(), ib.mean(), ia.mean(), dx.max()


def axial_rows():
    """Per group size: Newton iterate (end_forces, tangent, axial_force at one state) [ms] before,
    one-pass NumPy, compiled; largest relative difference of (f, K) to the old code."""
    rows = []
    rng = np.random.default_rng(4)
    for m in (2, 8, 40, 1000):
        xa, xb, mode, EA, L0, T = random_axial(rng, m)
        L = np.linalg.norm(xb - xa, axis=0)
        nodes = np.array([np.arange(m), np.arange(m) + m])
        cab = Cable(nodes, EA, np.where(mode == 1, T, np.nan), np.where(mode == 1, np.nan, L * rng.uniform(0.95, 1.05, m)))
        bar = Truss(nodes, EA, L * rng.uniform(0.95, 1.05, m))
        for kind, g, legacy in (("cable", cab, _legacy_cable_iterate), ("strut", bar, _legacy_truss_iterate)):
            def fresh(g=g):
                g._memo[0] = None        # a new Newton iterate: the memo holds another state
                return g.end_forces(xa, xb), g.tangent(xa, xb), g.axial_force(xa, xb)
            t_old, (f0, K0, _) = best_of(lambda g=g, legacy=legacy: legacy(g, xa, xb), repeat=9)
            with numpy_path(True):
                t_np, (f1, K1, _) = best_of(fresh, repeat=9)
            row = [kind, m, t_old * 1e3, t_np * 1e3]
            errs = [max(np.abs(f1 - f0).max() / np.abs(f0).max(), np.abs(K1 - K0).max() / np.abs(K0).max())]
            if _axial_kernel.kernel() is not None:
                t_c, (f2, K2, _) = best_of(fresh, repeat=9)
                row.append(t_c * 1e3)
                errs.append(max(np.abs(f2 - f0).max() / np.abs(f0).max(), np.abs(K2 - K0).max() / np.abs(K0).max()))
            else:
                row.append(float("nan"))
            rows.append(tuple(row) + (max(errs),))
    return rows


def main():
    if "--links" in sys.argv:            # only the link / cable / strut rows, printed, not recorded
        for row in link_rows() + axial_rows():
            print(row)
        for sf, ta, tf in link_traces():
            print(sf, ta, tf)
        print(ch6_rows(8, 2))
        return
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
    lines += ["", "RigidLink (rigid deviators / eccentric joints): Newton iterate = `end_forces` + `tangent` at one "
              "state (the errors d, arm, θ memoised between the two), analytic vs `element_tangent_fd` (the oracle); "
              "random 3D states, relative rotations up to 2.9 rad, offsets ~0.4 m. Best of 7 / 5.", "",
              "| links | analytic [ms] | central differences [ms] | FD / analytic | max relative difference | "
              "largest relative rotation [rad] |", "|---|---|---|---|---|---|"]
    for k, ta, tf, err, th in link_rows():
        lines.append(f"| {k} | {ta:.3f} | {tf:.3f} | {tf / ta:.1f} | {err:.1e} | {th:.2f} |")
        print(lines[-1], flush=True)
    lines += ["", "Plain Newton (full steps, the solver's update) on a 3D tied arch whose tie runs over three rigid "
              "deviators (RigidLink; `test_link_axial_kernels.deviator_tied_arch`), from the converged 80 % load "
              "state to 100 %: ‖r‖∞ [N] of the free DoFs before each iteration, with either link tangent.", "",
              "| joint stiffness factor | link tangent | ‖r‖∞ per iteration [N] |", "|---|---|---|"]
    for sf, ta, tf in link_traces():
        for lab, t in (("analytic", ta), ("central differences", tf)):
            lines.append(f"| {sf:g} | {lab} | {' → '.join(f'{v:.3g}' for v in t)} |")
            print(lines[-1], flush=True)
    lines += ["", "Cables and struts: Newton iterate = `end_forces`, `tangent`, `axial_force` at one state, per call "
              "of the group, best of 9; 'before' = the code before the one-pass kernel (chord and force in every "
              "call, separate assembly), 'NumPy' = one pass + memo with `BENDACT_NO_NUMBA=1`, 'compiled' = the "
              "numba loop + memo; random mixed groups (cables: jacks, taut and slack ties). Max relative difference "
              "of (f, K) to the code before.", "",
              "| group | elements | before [ms] | NumPy one pass [ms] | compiled [ms] | before / compiled | "
              "max relative difference |", "|---|---|---|---|---|---|---|"]
    for kind, m, t_old, t_np, t_c, err in axial_rows():
        lines.append(f"| {kind} | {m} | {t_old:.4f} | {t_np:.4f} | {t_c:.4f} | {t_old / t_c:.1f} | {err:.1e} |")
        print(lines[-1], flush=True)
    kern = "compiled (numba)" if _axial_kernel.kernel() is not None else "NumPy"
    for flag, label in ((False, kern), (True, "NumPy (BENDACT_NO_NUMBA=1)")):
        if flag and _axial_kernel.kernel() is None:
            continue
        with numpy_path(flag):
            tb, ta, ib, ia, dx = ch6_rows()
        lines += ["" if label == kern else "", f"ch. 6 analysis (bench_engine_ch6.py's 24 genomes, run_stages), cable / strut "
                  f"methods before (reproduced, patched in) vs now, {label} kernels, interleaved per genome, best CPU "
                  f"time of 3: {tb:.1f} -> {ta:.1f} ms per analysis ({ta / tb:.2f}x); Newton iterations "
                  f"{ib:.2f} -> {ia:.2f}; largest difference of the stage states {dx:.1e} of the span."]
        print(lines[-1], flush=True)
    path = record_section("tangent", "\n".join(lines))
    print(f"recorded in {path}")

if __name__ == "__main__":
    main()
