"""Benchmarks of ``bendact formfind`` at the command level (spec -> model -> stages -> outputs).

Measures, in-process (Python start-up and figure rendering excluded, spec loading and model
building included):

1. thesis §3.6.1 elastica (clamped +-30 deg, L0 = 10.725 m, 10 elements): DR steps and wall time
   with the coupled mass (``mass: stiffness``, the default) and the thesis's lumped masses, from
   the straight rod and from the L0 arc; Newton iterations and wall time; midspan-height error
   against the closed form;
2. the pinned elastica (free end rotations) at 10 and 40 elements, the case the issue compares with
   PyElastica (~6 s / ~9 s) and OpenSees (~3 ms / ~8 ms) on this machine: our ratios;
3. thesis §3.6.3 bending + torsion (8 elements, two stages) with both DR mass kinds and Newton;
4. DR cost per step against the number of elements (10 .. 1000), both mass kinds;
5. lumped-mass DR steps against the axial/shear stiffness (EA, GA scaled): the sqrt law;
6. issue 9: the 12 m GFRP CHS 60 x 5 rod pinned over a 10 m chord (20 / 24 elements, unloaded and
   with a 500 N midspan load plus self-weight), which stalled before the fix (200 000 steps), with
   the default DR, lumped masses and Newton; and one of the slowest members of the family test
   (tests/verification/test_dr_family.py: pinned, L/c = 1.6, 200 elements, lateral load).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_formfind.py`` (single-threaded BLAS:
the dense LU of the small Newton systems is slower with several threads on a shared machine).
The table is printed and written into the ``## formfind`` section of benchmarks/RESULTS.md.

``bench_formfind.py --compare OLD_TREE [--rounds N] [STEM ...]``: every shipped ``configs/formfind*.yaml`` (or the
given stems) timed in this tree and in another checkout ``OLD_TREE`` (e.g. ``git archive`` of the
commit before a change), alternating in fresh processes, best of 3 runs x N (2) rounds per side, with
the step / iteration counts; written into the ``## formfind: before / after`` section.
"""

from __future__ import annotations

import copy
import os
import platform
import sys
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from _results import record_section  # noqa: E402
from bendact_cli.cli.formfind import problem_from_spec  # noqa: E402
from bendact_cli.design.formfind import run_formfind  # noqa: E402
from bendact_cli.errors import ConvergenceError  # noqa: E402
from bendact_cli.spec.formfind import FormfindSpec  # noqa: E402
from bendact_cli.spec.loading import validate_data  # noqa: E402

#: reference figures given in issue #3 for this machine [s]
PYELASTICA_S = {10: 6.0, 40: 9.0}
OPENSEES_S = {10: 3e-3, 40: 8e-3}
REPEATS = 3


def config(stem: str) -> dict:
    return yaml.safe_load((ROOT / "configs" / f"{stem}.yaml").read_text())


def timed(data: dict, repeats: int = REPEATS):
    """Best wall time [s] of ``repeats`` runs of spec validation + model + solve; and the summary."""
    best, summary = float("inf"), None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = run_formfind(problem_from_spec(validate_data(data, FormfindSpec)))
        dt = time.perf_counter() - t0
        if dt < best:
            best, summary = dt, result.summary
    return best, summary


def count(summary) -> int:
    return int(summary.get("steps", summary.get("iterations"))[0])


def pinned_newton(d: dict) -> dict:
    """The pinned elastica by Newton, started from the circular arc of length L0 (from the shallow
    arc of the DR config Newton converges to the straight, compressed, unstable equilibrium)."""
    d = copy.deepcopy(d)
    d["rods"][0]["geometry"] = {"arc": {"start": [0, 0, 0], "end": [10, 0, 0], "length": 10.725, "turn": "cw"}}
    d["solver"] = {"method": "newton", "newton": {"tol": 1e-10, "max_iterations": 60}}
    return d


ARC_L0 = {"arc": {"start": [0, 0, 0], "end": [10, 0, 0], "length": 10.725, "turn": "cw"}}


def with_dr(d: dict, mass: str, **settings) -> dict:
    """Copy of a DR spec with the given mass kind (``beta`` only where it applies)."""
    d = copy.deepcopy(d)
    dr = dict(d.get("solver", {}).get("dr", {}))
    dr["mass"] = mass
    if mass == "stiffness":
        dr.pop("beta", None)
    dr.update(settings)
    d["solver"] = {"method": "dr", "dr": dr}
    return d


def from_arc(d: dict) -> dict:
    d = copy.deepcopy(d)
    d["rods"][0]["geometry"] = ARC_L0
    d["rods"][0]["initial_frames"] = "geometry"
    return d


def gfrp_rod(n: int, loaded: bool, ratio: float = 1.2, load=None) -> dict:
    """Issue 9's rod: GFRP CHS 60 x 5 (E = 30 GPa), pinned (rotation about z free) over 10 m, length
    ``ratio`` x 10 m, from the arc of that length; no solver block (the defaults)."""
    L = f"{10 * ratio:g} m"
    d = {"rods": [{"name": "rod", "n_elements": n, "length": L,
                   "geometry": {"arc": {"start": [0, 0, 0], "end": ["10 m", 0, 0], "length": L, "turn": "cw"}},
                   "section": {"shape": "chs", "De": "60 mm", "t": "5 mm", "E": "30 GPa", "E_over_G": 2.6,
                               "density": 1900}}],
         "supports": [{"at": "rod.start", "rotation": ["wx", "wy"]}, {"at": "rod.end", "rotation": ["wx", "wy"]}]}
    if loaded:
        d["loads"] = [{"at": "rod.mid", "force": load or [0, "-500 N", 0]}]
        d["gravity"] = [0, -9.81, 0]
    return d


def main() -> None:
    rows = []

    def add(case, solver, n_el, wall, summary, extra=""):
        rows.append((case, solver, n_el, count(summary), wall, extra))
        print(f"{case:34s} {solver:14s} {n_el:5d} {count(summary):8d} {wall * 1e3:10.2f} ms  {extra}", flush=True)

    # 6 (first: the case). Before the fix the default DR cycled with period 3 on these
    # (20 and 24 elements) and stopped at the 200 000-step limit after ~10 minutes.
    for n in (20, 24):
        for loaded in (False, True):
            d = gfrp_rod(n, loaded)
            case = "issue 9: 12 m GFRP rod, pinned" + (", 500 N + self-weight" if loaded else "")
            for solver, data in (("dr (stiffness)", d), ("dr (lumped)", with_dr(d, "lumped")),
                                 ("newton", dict(d, solver={"method": "newton", "newton": {"load_steps": 4}}))):
                if solver == "dr (lumped)" and (n, loaded) != (20, True):
                    continue            # one lumped row: tens of seconds each
                wall, s = timed(data, repeats=1 if "lumped" in solver else REPEATS)
                add(case, solver, n, wall, s, f"midspan height {s['midspan_height'][0]:+.4f} m ({s['branch'][0]})")
    d = gfrp_rod(200, True, ratio=1.6, load=[0, 0, "100 N"])
    d.pop("gravity")
    for solver, data in (("dr (stiffness)", d),
                         ("newton", dict(d, solver={"method": "newton", "newton": {"load_steps": 4}}))):
        wall, s = timed(data)
        add("family: L/c 1.6, 100 N lateral", solver, 200, wall, s,
            f"midspan height {s['midspan_height'][0]:+.4f} m")

    def height(s):
        return f"midspan height error {s['midspan_height_error_pct'][0]:+.3f} %"

    # 1. elastica 3.6.1: the thesis's straight start, then from the arc of length L0
    base = config("formfind_elastica")
    for mass in ("stiffness", "lumped"):
        wall, s = timed(with_dr(base, mass), repeats=REPEATS if mass == "stiffness" else 1)
        add("3.6.1 elastica (clamped 30 deg)", f"dr ({mass})", 10, wall, s, height(s) + "; straight start (thesis)")
    wall, s = timed(config("formfind_elastica_newton"))
    add("3.6.1 elastica (clamped 30 deg)", "newton", 10, wall, s, height(s))
    for n in (10, 40):
        arc = from_arc(base)
        arc["rods"][0]["n_elements"] = n
        for mass in ("stiffness", "lumped"):
            data = with_dr(arc, mass, **({"beta": 1.0} if mass == "lumped" else {}))
            wall, s = timed(data, repeats=REPEATS if mass == "stiffness" else 1)
            add("3.6.1 elastica, DR from the L0 arc", f"dr ({mass})", n, wall, s, height(s))
    # 2. pinned elastica vs PyElastica / OpenSees
    for n in (10, 40):
        d = config("formfind_elastica_free_rotation")
        d["rods"][0]["n_elements"] = n
        for solver, data in (("dr (stiffness)", with_dr(d, "stiffness")), ("dr (lumped)", with_dr(d, "lumped")),
                             ("newton", pinned_newton(d))):
            wall, s = timed(data, repeats=1 if "lumped" in solver else REPEATS)
            add("3.6.1 pinned elastica", solver, n, wall, s,
                f"end angle {s['end_angle_to_chord'][0]:.3f} deg; height err {s['midspan_height_error_pct'][0]:+.3f} %; "
                f"PyElastica / ours = {PYELASTICA_S[n] / wall:.3g}; ours / OpenSees = {wall / OPENSEES_S[n]:.3g}")
    # 3. bending + torsion 3.6.3 (two stages)
    bt = config("formfind_bending_torsion")
    for solver, data in (("dr (stiffness)", with_dr(bt, "stiffness")), ("dr (lumped)", with_dr(bt, "lumped", beta=10)),
                         ("newton", config("formfind_bending_torsion_newton"))):
        wall, s = timed(data, repeats=1 if "lumped" in solver else REPEATS)
        off = s["mid_offset_over_length"][0]
        add("3.6.3 bending + torsion", solver, 8, wall, s, f"dy_P/L {off[1]:.4f}, dz_P/L {off[2]:.4f}")
    # 4. DR cost per step against the mesh: lumped (400 steps of the straight start), coupled
    #    (the whole solve from the L0 arc: factorisations at the resets included)
    per_step = []
    for n in (10, 30, 100, 300, 1000):
        d = with_dr(base, "lumped", max_steps=400)
        d["rods"][0]["n_elements"] = n
        best = float("inf")
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            try:
                run_formfind(problem_from_spec(validate_data(d, FormfindSpec)))
            except ConvergenceError:
                pass
            best = min(best, time.perf_counter() - t0)
        arc = with_dr(from_arc(base), "stiffness")
        arc["rods"][0]["n_elements"] = n
        wall, s = timed(arc)
        per_step.append((n, best / 400, wall / count(s), count(s), wall))
        print(f"DR cost per step, {n:5d} elements: lumped {best / 400 * 1e6:9.1f} us, coupled "
              f"{wall / count(s) * 1e6:9.1f} us ({count(s)} steps, {wall * 1e3:.0f} ms)", flush=True)
    # 5. why lumped masses need ~1e4 steps: steps against the axial/shear stiffness (EA, GA x s)
    stiffness_law = []
    for scale in (1e-3, 1e-2, 1e-1, 1.0):
        d = with_dr(from_arc(base), "lumped", beta=1.0)
        sec = d["rods"][0]["section"]
        for key in ("A", "AQ2", "AQ3"):
            value = float(str(sec[key]).split()[0])
            sec[key] = f"{value * scale} cm^2"
        wall, s = timed(d, repeats=1)
        kappa = scale * 1.0e-4 / 0.0208e-8 * (10.725 / 10) ** 2     # EA L_el^2 / EI of one element
        stiffness_law.append((scale, kappa, count(s), wall))
        print(f"lumped DR, EA and GA x {scale:g}: EA L^2/EI = {kappa:.3g}, {count(s)} steps", flush=True)
    write_results(rows, per_step, stiffness_law)


def write_results(rows, per_step, stiffness_law) -> None:
    lines = ["## formfind", "",
             f"`benchmarks/bench_formfind.py`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"Python {platform.python_version()}, {os.cpu_count()} CPUs, "
             f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}. Wall time = best of "
             f"{REPEATS} in-process runs of spec validation + model building + all stages (no figures).", "",
             "| case | solver | elements | steps / iterations | wall time | notes |",
             "| --- | --- | ---: | ---: | ---: | --- |"]
    for case, solver, n, it, wall, extra in rows:
        lines.append(f"| {case} | {solver} | {n} | {it} | {wall * 1e3:.1f} ms | {extra} |")
    lines += ["", "Thesis: 1780 DR steps for the elastica and about 100 000 for 3.6.3 (dt = 1e-4 s, viscous damping). "
              "`dr (stiffness)`: the coupled mass proportional to the rods' material stiffness (the default); "
              "`dr (lumped)`: the thesis's nodal masses (eq. 40).",
              "", "DR cost per step (command level). Lumped: 400 steps of the straight-start elastica. Coupled: "
              "the whole solve from the L0 arc divided by its steps (factorisations at the resets included):", "",
              "| elements | lumped, per step | per element | coupled, per step | coupled steps | coupled solve |",
              "| ---: | ---: | ---: | ---: | ---: | ---: |"]
    for n, t, tc, nc, wc in per_step:
        lines.append(f"| {n} | {t * 1e6:.1f} us | {t / n * 1e9:.0f} ns | {tc * 1e6:.1f} us | {nc} | {wc * 1e3:.0f} ms |")
    import numpy as np

    ns = np.array([r[0] for r in per_step], float)
    for label, col in (("lumped", 1), ("coupled", 2)):
        ts = np.array([r[col] for r in per_step])
        b, a = np.polyfit(ns, ts, 1)
        lines.append(f"\nLeast-squares fit, {label}: time per step = {a * 1e6:.0f} us + {b * 1e9:.0f} ns x elements.")
    lines += ["", "(A fixed per-step overhead of the NumPy kernels plus a cost linear in the elements; the coupled "
              "mass adds a banded factorisation per reset and a triangular solve per step, both linear in the "
              "elements.)", "",
              "Why lumped masses need ~1e4 steps here: steps of the lumped-mass DR (elastica from the L0 arc, "
              "beta = 1) with EA and GA scaled (the shape changes by < 0.2 %):", "",
              "| EA, GA x | EA L_el^2 / EI | steps | wall |", "| ---: | ---: | ---: | ---: |"]
    for scale, kappa, steps, wall in stiffness_law:
        lines.append(f"| {scale:g} | {kappa:.3g} | {steps} | {wall:.2f} s |")
    k = np.log([r[1] for r in stiffness_law])
    st = np.log([r[2] for r in stiffness_law])
    slope = np.polyfit(k, st, 1)[0]
    lines += ["", f"Log-log slope steps vs stiffness ratio: {slope:.2f} (an explicit scheme with diagonal masses "
              "needs O(sqrt(ratio)) steps: 0.5)."]
    path = record_section("formfind", "\n".join(lines))
    print(f"written to {path}")


_TIMER = """
import sys, time, json
root, stem, reps = sys.argv[1], sys.argv[2], int(sys.argv[3])
sys.path.insert(0, root)
from bendact_cli.cli.formfind import problem_from_spec
from bendact_cli.design.formfind import run_formfind
from bendact_cli.spec.formfind import FormfindSpec
from bendact_cli.spec.loading import load_spec
import bendact_cli
assert bendact_cli.__file__.startswith(root), bendact_cli.__file__
best = float("inf")
for _ in range(reps):
    t0 = time.perf_counter()
    r = run_formfind(problem_from_spec(load_spec(f"{root}/configs/{stem}.yaml", FormfindSpec), f"{root}/configs"))
    best = min(best, time.perf_counter() - t0)
print(json.dumps({"wall": best, "count": int(r.summary.get("steps", r.summary.get("iterations"))[0])}))
"""


def compare(old_root: str, stems=None, rounds: int = 2) -> None:
    """Time the shipped formfind configs in ``old_root`` and in this tree (see the module docstring)."""
    import json
    import subprocess

    stems = stems or sorted(p.stem for p in (ROOT / "configs").glob("formfind*.yaml"))
    env = dict(os.environ, OPENBLAS_NUM_THREADS=os.environ.get("OPENBLAS_NUM_THREADS", "1"))
    rows = []
    for stem in stems:
        best = {}
        for _ in range(rounds):
            for side, root in (("before", str(Path(old_root).resolve())), ("after", str(ROOT))):
                out = subprocess.run([sys.executable, "-c", _TIMER, root, stem, str(REPEATS)], capture_output=True,
                                     text=True, env=env, check=True, cwd=root)
                r = json.loads(out.stdout.strip().splitlines()[-1])
                if side not in best or r["wall"] < best[side]["wall"]:
                    best[side] = r
        b, a = best["before"], best["after"]
        rows.append((stem, b, a))
        print(f"{stem:34s} before {b['wall'] * 1e3:9.1f} ms ({b['count']:6d})  after {a['wall'] * 1e3:9.1f} ms "
              f"({a['count']:6d})  ratio {a['wall'] / b['wall']:.2f}", flush=True)
    lines = ["## formfind: before / after (bench_formfind.py --compare)", "",
             f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, Python {platform.python_version()}, "
             f"{os.cpu_count()} CPUs shared with other jobs, OPENBLAS_NUM_THREADS={env['OPENBLAS_NUM_THREADS']}. "
             f"Before: the tree at `{Path(old_root).name}`; after: this tree. Best of {REPEATS} in-process runs x "
             f"{rounds} alternating rounds per side (spec + model + stages, no figures).", "",
             "| config | before | steps / its | after | steps / its | after / before |",
             "| --- | ---: | ---: | ---: | ---: | ---: |"]
    for stem, b, a in rows:
        lines.append(f"| {stem} | {b['wall'] * 1e3:.1f} ms | {b['count']} | {a['wall'] * 1e3:.1f} ms | {a['count']} | "
                     f"{a['wall'] / b['wall']:.2f} |")
    path = record_section("formfind: before / after", "\n".join(lines))
    print(f"written to {path}")


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[1] == "--compare":
        args = sys.argv[3:]
        rounds = 2
        if args[:1] == ["--rounds"]:
            rounds, args = int(args[1]), args[2:]
        compare(sys.argv[2], args or None, rounds=rounds)
    else:
        main()
