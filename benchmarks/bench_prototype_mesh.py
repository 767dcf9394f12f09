"""Mesh study of ``bendact prototype`` (thesis ch. 7 footbridge): the rods' midspan N, My, Mz after
erection (stage e, Table 32 e) and in the symmetric load test (Table 35) for 12, 24, 48 and 96 GEM
elements per rod, with a Richardson extrapolation from the three finest meshes (refinement ratio 2):
observed order p = log2((f24 - f48) / (f48 - f96)), converged f = f96 + (f96 - f48) / (2^p - 1), and
the discretisation error of the shipped config (24 elements per rod) against it.

Run: ``.venv/bin/python benchmarks/bench_prototype_mesh.py [--append]`` (``--append`` records the
table in RESULTS.md). Takes ~30 s (the 96-element run dominates).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import platform  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # the checkout this script is in

from bendact_cli.design.prototype import (PrototypeParams, build_footbridge, rod_midspan_forces,  # noqa: E402
                                          run_footbridge)

MESHES = (12, 24, 48, 96)
SHIPPED = 24
QUANTITIES = ("N", "My", "Mz")
STATES = ("e", "symmetric")


def midspan_forces(n_elements: int) -> dict:
    """{(state, quantity): value [N, N m]} of the left rod at midspan for ``n_elements`` per rod."""
    fb = build_footbridge(replace(PrototypeParams(), n_elements=n_elements))
    res = run_footbridge(fb)
    if not res.success:
        raise RuntimeError(f"{n_elements} elements: {res.message}")
    out = {}
    for st in STATES:
        out.update({(st, q): v for q, v in zip(QUANTITIES, rod_midspan_forces(fb, res.state(st), "left"))})
    return out


def richardson(f1: float, f2: float, f3: float, ratio: float = 2.0) -> tuple[float, float]:
    """(observed order p, extrapolated value) from three meshes h, h/ratio, h/ratio^2 (f1 coarsest).
    p = log((f1 - f2) / (f2 - f3)) / log(ratio); NaN when the differences change sign (no
    asymptotic range), then the finest value is returned."""
    d1, d2 = f1 - f2, f2 - f3
    if d2 == 0.0 or d1 / d2 <= 0.0:
        return float("nan"), float(f3)
    p = float(np.log(d1 / d2) / np.log(ratio))
    return p, float(f3 + (f3 - f2) / (ratio ** p - 1.0))


def study() -> dict:
    """The mesh table and the Richardson estimates: {"values": {n: {...}}, "estimates": {(state, q):
    (p, converged, error of the shipped mesh)}, "times": {n: s}}."""
    values, times = {}, {}
    for n in MESHES:
        t = time.perf_counter()
        values[n] = midspan_forces(n)
        times[n] = time.perf_counter() - t
    est = {}
    for key in values[MESHES[0]]:
        p, f = richardson(values[24][key], values[48][key], values[96][key])
        est[key] = (p, f, (values[SHIPPED][key] - f) / abs(f))
    return {"values": values, "estimates": est, "times": times}


def main():
    out = study()
    v, est = out["values"], out["estimates"]
    lines = [f"## prototype mesh study (bench_prototype_mesh.py, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"{platform.machine()}, Python {platform.python_version()})", "",
             "Left rod at midspan (node value extrapolated from the Gauss points, `rod_midspan_forces`); "
             "Richardson from 24 / 48 / 96 elements per rod (ratio 2); error = (f24 - f_conv) / |f_conv| "
             "(the shipped config uses 24).", "",
             "| state | quantity | " + " | ".join(f"{n} el." for n in MESHES) + " | order p | converged | error of 24 el. |",
             "| --- | --- | " + " | ".join("---:" for _ in MESHES) + " | ---: | ---: | ---: |"]
    for key in v[MESHES[0]]:
        p, f, e = est[key]
        unit = "N" if key[1] == "N" else "N m"
        lines.append(f"| {key[0]} | {key[1]} [{unit}] | " + " | ".join(f"{v[n][key]:.2f}" for n in MESHES)
                     + f" | {p:.2f} | {f:.2f} | {100 * e:+.2f} % |")
    lines += ["", "Run times: " + ", ".join(f"{n} el. {t:.1f} s" for n, t in out["times"].items()) + "."]
    text = "\n".join(lines)
    print(text)
    if "--append" in sys.argv:
        from _results import record_section

        print(f"recorded in {record_section('prototype mesh study', text)}")


if __name__ == "__main__":
    main()
