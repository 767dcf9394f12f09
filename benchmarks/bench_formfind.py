"""Benchmarks of ``bendact formfind`` at the command level (spec -> model -> stages -> outputs).

Measures, in-process (Python start-up and figure rendering excluded, spec loading and model
building included):

1. thesis §3.6.1 elastica (clamped +-30 deg, L0 = 10.725 m, 10 elements): DR steps and wall time,
   Newton iterations and wall time, midspan-height error against the closed form;
2. the pinned elastica (free end rotations) at 10 and 40 elements, the case the issue compares with
   PyElastica (~6 s / ~9 s) and OpenSees (~3 ms / ~8 ms) on this machine: our ratios;
3. thesis §3.6.3 bending + torsion (8 elements, two stages) with DR and Newton;
4. DR cost per step against the number of elements (10 .. 1000).

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_formfind.py`` (single-threaded BLAS:
the dense LU of the small Newton systems is slower with several threads on a shared machine).
The table is printed and written into the ``## formfind`` section of benchmarks/RESULTS.md.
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


def main() -> None:
    rows = []

    def add(case, solver, n_el, wall, summary, extra=""):
        rows.append((case, solver, n_el, count(summary), wall, extra))
        print(f"{case:34s} {solver:7s} {n_el:5d} {count(summary):8d} {wall * 1e3:10.2f} ms  {extra}", flush=True)

    # 1. elastica 3.6.1
    for stem, solver in (("formfind_elastica", "dr"), ("formfind_elastica_newton", "newton")):
        wall, s = timed(config(stem))
        add("3.6.1 elastica (clamped 30 deg)", solver, 10, wall, s,
            f"midspan height error {s['midspan_height_error_pct'][0]:+.3f} %")
    d = config("formfind_elastica")
    d["rods"][0]["geometry"] = {"arc": {"start": [0, 0, 0], "end": [10, 0, 0], "length": 10.725, "turn": "cw"}}
    d["rods"][0]["initial_frames"] = "geometry"
    d["solver"]["dr"]["beta"] = 1.0
    wall, s = timed(d)
    add("3.6.1 elastica, DR from the L0 arc", "dr", 10, wall, s,
        f"midspan height error {s['midspan_height_error_pct'][0]:+.3f} %")
    # 2. pinned elastica vs PyElastica / OpenSees
    for n in (10, 40):
        d = config("formfind_elastica_free_rotation")
        d["rods"][0]["n_elements"] = n
        for solver, data in (("dr", d), ("newton", pinned_newton(d))):
            wall, s = timed(data)
            add("3.6.1 pinned elastica", solver, n, wall, s,
                f"end angle {s['end_angle_to_chord'][0]:.3f} deg; height err {s['midspan_height_error_pct'][0]:+.3f} %; "
                f"PyElastica / ours = {PYELASTICA_S[n] / wall:.3g}; ours / OpenSees = {wall / OPENSEES_S[n]:.3g}")
    # 3. bending + torsion 3.6.3
    for stem, solver in (("formfind_bending_torsion", "dr"), ("formfind_bending_torsion_newton", "newton")):
        wall, s = timed(config(stem), repeats=1 if solver == "dr" else REPEATS)
        off = s["mid_offset_over_length"][0]
        add("3.6.3 bending + torsion", solver, 8, wall, s, f"dy_P/L {off[1]:.4f}, dz_P/L {off[2]:.4f}")
    # 4. DR cost per step
    per_step = []
    for n in (10, 30, 100, 300, 1000):
        d = config("formfind_elastica")
        d["rods"][0]["n_elements"] = n
        steps = 400
        d["solver"]["dr"]["max_steps"] = steps
        best = float("inf")
        for _ in range(REPEATS):
            t0 = time.perf_counter()
            try:
                run_formfind(problem_from_spec(validate_data(d, FormfindSpec)))
                done = None
            except ConvergenceError as exc:
                done = exc.result
            best = min(best, time.perf_counter() - t0)
        per_step.append((n, best / steps))
        print(f"DR cost per step, {n:5d} elements: {best / steps * 1e6:9.1f} us", flush=True)
    write_results(rows, per_step)


def write_results(rows, per_step) -> None:
    lines = ["## formfind", "",
             f"`benchmarks/bench_formfind.py`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"Python {platform.python_version()}, {os.cpu_count()} CPUs, "
             f"OPENBLAS_NUM_THREADS={os.environ.get('OPENBLAS_NUM_THREADS', 'unset')}. Wall time = best of "
             f"{REPEATS} in-process runs of spec validation + model building + all stages (no figures).", "",
             "| case | solver | elements | steps / iterations | wall time | notes |",
             "| --- | --- | ---: | ---: | ---: | --- |"]
    for case, solver, n, it, wall, extra in rows:
        lines.append(f"| {case} | {solver} | {n} | {it} | {wall * 1e3:.1f} ms | {extra} |")
    lines += ["", "Thesis: 1780 DR steps for the elastica and about 100 000 for 3.6.3 (dt = 1e-4 s, viscous damping).",
              "", "DR cost per step (command level, 400 steps of the 3.6.1 elastica):", "",
              "| elements | time per step | per element |", "| ---: | ---: | ---: |"]
    for n, t in per_step:
        lines.append(f"| {n} | {t * 1e6:.1f} us | {t / n * 1e9:.0f} ns |")
    import numpy as np

    ns = np.array([n for n, _ in per_step], float)
    ts = np.array([t for _, t in per_step])
    b, a = np.polyfit(ns, ts, 1)
    lines += ["", f"Least-squares fit: time per step = {a * 1e6:.0f} us + {b * 1e9:.0f} ns x elements "
              "(a fixed per-step overhead of the NumPy kernels plus a cost linear in the elements)."]
    section = "\n".join(lines) + "\n"
    path = ROOT / "benchmarks" / "RESULTS.md"
    text = path.read_text() if path.exists() else "# Benchmark results\n\n"
    start = text.find("## formfind")
    if start >= 0:
        end = text.find("\n## ", start + 1)
        text = text[:start] + section + (text[end + 1:] if end >= 0 else "")
    else:
        text = text.rstrip("\n") + "\n\n" + section
    path.write_text(text)
    print(f"written to {path}")


if __name__ == "__main__":
    main()
