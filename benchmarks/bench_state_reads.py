"""Cost of the rod's state reads and constructor (issue 14 goal 4), interleaved A/B in one process.

A = the BeamGEM class of a base commit (default: the merge base with main, loaded from git under another
module name and swapped onto the class), B = this checkout. Per call (CPU time, ``time.process_time``,
best of the repeats, the two variants alternating): ``end_forces`` as a post-processing read,
``section_resultants``, the Newton pair ``end_forces`` + ``tangent`` at one state, ``end_forces`` alone
(a line-search residual), the constructors ``chain`` and ``stress_free``; then ms per
``analyse_tied_arch`` call on ``--genomes`` ch. 6 genomes (bench_engine_ch6.ch6_problems), the results
of both variants compared for bitwise equality.

Run: ``.venv/bin/python benchmarks/bench_state_reads.py [--genomes 8] [--repeat 5] [--base REV] [--no-record]``
(``BENDACT_NO_NUMBA=1``: the NumPy rod kernel); replaces the "## rod state reads, <kernel> kernel" section of RESULTS.md.
1 BLAS thread.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import platform  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import types  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))                      # benchmark the checkout this script is in
sys.path.insert(0, str(ROOT / "benchmarks"))
from _results import record_section  # noqa: E402

from bendact_cli.mechanics import rotations as rot  # noqa: E402
from bendact_cli.mechanics.elements import _rod_kernel  # noqa: E402
from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # noqa: E402
from bendact_cli.mechanics.model import BeamSection  # noqa: E402

SKIP = {"__dict__", "__weakref__", "__module__"}


def base_class(rev: str):
    """The BeamGEM class of ``rev`` (its beam_gem.py executed as module ``_beam_gem_base``)."""
    src = subprocess.run(["git", "show", f"{rev}:bendact_cli/mechanics/elements/beam_gem.py"], cwd=ROOT,
                         check=True, capture_output=True, text=True).stdout
    mod = types.ModuleType("_beam_gem_base")
    mod.__file__ = "<base beam_gem.py>"
    sys.modules[mod.__name__] = mod
    exec(compile(src, mod.__file__, "exec"), mod.__dict__)
    return mod.BeamGEM


def use(namespace: dict):
    """Put the attributes of a class namespace onto BeamGEM (every user of the class sees them)."""
    for k, v in namespace.items():
        if k not in SKIP:
            setattr(BeamGEM, k, v)


def arch_state(n: int, rng):
    """A 3D-bent arc of ``n`` elements (x (3, n+1), frames (3, 3, n+1)) with strained elements."""
    s = np.linspace(0.0, 1.0, n + 1)
    x = np.array([4.0 * s, 0.6 * np.sin(np.pi * s), 0.05 * np.sin(3 * np.pi * s)]) + 1e-3 * rng.normal(size=(3, n + 1))
    frames = rot.expm_so3(np.array([0.1 * np.sin(2 * np.pi * s), 0.05 * s, 0.8 * np.cos(np.pi * s)]))
    return x, frames


def per_call(fn, n: int) -> float:
    t = time.process_time()
    for _ in range(n):
        fn()
    return (time.process_time() - t) / n


def flatten(obj, out: list, depth=0):
    """Every float array / number inside a result (dataclasses, dicts, sequences), in a fixed order;
    ``timings`` fields are skipped."""
    if depth > 8:
        return out
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fiub":
            out.append(np.asarray(obj, float).ravel())
    elif isinstance(obj, (float, int, np.floating)) and not isinstance(obj, bool):
        out.append(np.array([float(obj)]))
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            if f.name != "timings":              # wall-clock fields, not results
                flatten(getattr(obj, f.name), out, depth + 1)
    elif isinstance(obj, dict):
        for k in sorted(obj, key=str):
            flatten(obj[k], out, depth + 1)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            flatten(v, out, depth + 1)
    return out


def compare(a, b):
    """(number of arrays not bitwise equal, largest difference relative to the array's max |value|)."""
    fa, fb = flatten(a, []), flatten(b, [])
    if len(fa) != len(fb) or any(x.shape != y.shape for x, y in zip(fa, fb)):
        return -1, np.inf
    n_diff, rel = 0, 0.0
    for x, y in zip(fa, fb):
        if not np.array_equal(x, y, equal_nan=True):
            n_diff += 1
            ok = np.isfinite(x) & np.isfinite(y)
            scale = np.abs(y[ok]).max() if ok.any() else 0.0
            rel = max(rel, float(np.abs(x[ok] - y[ok]).max() / scale) if scale > 0 else np.inf)
    return n_diff, rel


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--genomes", type=int, default=8)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--calls", type=int, default=400)
    ap.add_argument("--elements", type=int, default=40)
    ap.add_argument("--base", default="")
    ap.add_argument("--no-record", action="store_true")
    args = ap.parse_args()
    base = args.base or subprocess.run(["git", "merge-base", "HEAD", "main"], cwd=ROOT, check=True,
                                       capture_output=True, text=True).stdout.strip()
    ns = {"A": dict(base_class(base).__dict__), "B": dict(BeamGEM.__dict__)}
    rng = np.random.default_rng(1)
    n = args.elements
    x, F = arch_state(n, rng)
    sec = BeamSection(EA=2.0e7, GA2=8e6, GA3=8e6, GJ=900.0, EI2=1200.0, EI3=1200.0)
    nodes = np.array([np.arange(n), np.arange(1, n + 1)])
    x0, F0 = arch_state(n, np.random.default_rng(2))
    a, b = nodes
    st = (x[:, a], x[:, b], F[:, :, a], F[:, :, b])

    def fresh():   # a new state object each call, as post-processing reads get
        return (st[0].copy(), st[1], st[2], st[3])

    cases = {}
    for v in "AB":
        use(ns[v])
        g = BeamGEM.stress_free(nodes, sec, x0, F0)
        cases[v] = {
            "end_forces (read)": lambda g=g: g.end_forces(*fresh()),
            "section_resultants": lambda g=g: g.section_resultants(*st),
            "end_forces + tangent (Newton pair)": lambda g=g: (g.end_forces(*st), g.tangent(*st)),
            "chain (constructor)": lambda: BeamGEM.chain(0, n, sec, 0.1),
            "stress_free (constructor)": lambda: BeamGEM.stress_free(nodes, sec, x0, F0),
        }
        cases[v]["_check"] = (g.end_forces(*st), g.section_resultants(*st), np.array(g.tangent(*st)))
    chk_a, chk_b = cases["A"].pop("_check"), cases["B"].pop("_check")
    reads = {"end_forces": compare(chk_a[0], chk_b[0]), "tangent": compare(chk_a[2], chk_b[2])}
    reads.update({f"section_resultants[{k}]": compare(chk_a[1][k], chk_b[1][k]) for k in chk_a[1]})
    best = {(v, k): np.inf for v in "AB" for k in cases["A"]}
    # short alternating chunks (the machine is shared: a load spike then hits both variants)
    for _ in range(4 * args.repeat):
        for k in cases["A"]:
            for v in "AB":
                use(ns[v])
                best[v, k] = min(best[v, k], per_call(cases[v][k], max(args.calls // 4, 1)))
    use(ns["B"])

    from bench_engine_ch6 import ch6_problems
    from bendact_cli.design.tied_arch import analyse_tied_arch
    problems = ch6_problems(args.genomes)
    res = {"A": [None] * len(problems), "B": [None] * len(problems)}
    best_arch = {v: np.full(len(problems), np.inf) for v in "AB"}
    for r in range(args.repeat + 1):
        for i, p in enumerate(problems):          # A and B alternate per genome (shared machine)
            for v in ("AB" if (r + i) % 2 else "BA"):
                use(ns[v])
                t = time.process_time()
                res[v][i] = analyse_tied_arch(p.params, p.load_cases, options=p.options)
                if r:                              # the first round warms both up
                    best_arch[v][i] = min(best_arch[v][i], time.process_time() - t)
    use(ns["B"])
    t_arch = {v: float(best_arch[v].mean()) for v in "AB"}
    cmp = [compare(ra, rb) for ra, rb in zip(res["A"], res["B"])]
    n_fields = sum(len(flatten(r, [])) for r in res["B"])
    arch_diff = sum(c[0] for c in cmp) if all(c[0] >= 0 for c in cmp) else -1
    arch_rel = max(c[1] for c in cmp)

    kernel = "compiled (numba)" if _rod_kernel.kernel() is not None else "NumPy"
    heading = f"rod state reads, {'compiled' if _rod_kernel.kernel() is not None else 'NumPy'} kernel"
    lines = [f"## {heading} (issue 14 goal 4)", "",
             f"`benchmarks/bench_state_reads.py` — {platform.machine()}, Python {platform.python_version()}, "
             f"1 BLAS thread, rod kernel: {kernel}; A = BeamGEM of {base[:7]}, B = this checkout, "
             f"interleaved in one process, CPU time (process_time), per call: best of {4 * args.repeat} alternating "
             f"chunks of {max(args.calls // 4, 1)} calls, analyses: best of {args.repeat} rounds; {n} elements.", "",
             "| call | A [µs] | B [µs] | A/B |", "|---|---:|---:|---:|"]
    for k in cases["A"]:
        ta, tb = best["A", k] * 1e6, best["B", k] * 1e6
        lines.append(f"| {k} | {ta:.1f} | {tb:.1f} | {ta / tb:.2f} |")
    lines += ["", f"`analyse_tied_arch` on {len(problems)} ch. 6 genomes (mean over the genomes of the best of "
              f"{args.repeat} alternating calls each): A {t_arch['A'] * 1e3:.2f} ms, "
              f"B {t_arch['B'] * 1e3:.2f} ms per call (A/B {t_arch['A'] / t_arch['B']:.2f}); "
              f"result arrays not bitwise equal A vs B: {arch_diff} of {n_fields}, largest difference "
              f"{arch_rel:.1e} relative to the array's max |value|.", "",
              "Reads at the test state, A vs B (arrays not bitwise equal, relative difference): "
              + "; ".join(f"{k} {c[0]} ({c[1]:.1e})" for k, c in reads.items()) + ".", ""]
    lines += ["What B changes (bendact_cli/mechanics/elements/beam_gem.py): with the compiled kernel, "
              "`end_forces` runs the loop without the tangent and keeps no memo copy of the state (the "
              "tangent is recomputed by `tangent`, bitwise the same numbers); `section_resultants` takes "
              "Γd, Kd and Λr from the loop (`_rod_kernel.rod_forces_strains`) instead of the NumPy "
              "logarithm/einsum chain; the constructor checks scalar section stiffnesses once as one "
              "array. The NumPy path (`BENDACT_NO_NUMBA=1`) is unchanged but for the constructor. "
              "Section strains may differ by <= 1 ulp of the stretch Λrᵀd/L0 (~1): NumPy's einsum "
              "sums Λrᵀd in another order when the element states are gathered by fancy indexing "
              "(element axis not fastest in memory), the loop always in the order 0, 1, 2 (the order "
              "its end forces use); relative to the strain itself that is the ~4e-15 above (Γd = "
              "stretch - Γ0 cancels). Curvatures, moments, frames, end forces, tangents and all "
              "`analyse_tied_arch` results are bitwise equal.", ""]
    print("\n".join(lines))
    if not args.no_record:
        record_section(heading, "\n".join(lines))
    return 0 if arch_diff >= 0 and arch_rel <= 1e-9 else 1


if __name__ == "__main__":
    raise SystemExit(main())
