"""Benchmark of ``bendact prototype``'s engine: the whole thesis ch. 7 run (build the footbridge, 9
erection stages a..erected, self-weight, pallets and the three sandbag cases) — target under 2 s.

Reports the best / median wall time of REPEAT runs of the default layout, the best of the previous
layout (stress-free quarter links at c, quarter braces, deck + arch X cables) in the same session (the
shared machine's load moves absolute times by 2-5x, the ratio is what a layout change costs), the time
per stage (steps, Newton iterations), and a cProfile summary of where the time goes. Run:
``.venv/bin/python benchmarks/bench_prototype.py [--append]`` (``--append`` puts the table into the
``## bendact prototype`` section of RESULTS.md, replacing the previous one). BLAS threads are limited
to 1 (small dense systems).
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import cProfile  # noqa: E402
import io  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))   # benchmark the checkout this script is in

from bendact_cli.design.prototype import (PrototypeParams, build_footbridge, footbridge_report,  # noqa: E402
                                          run_footbridge)

REPEAT = 5
PREVIOUS_LAYOUT = dict(braces="quarters", diagonals="both", links_stage="c", link_length="stress_free")


def job(p=PrototypeParams()):
    fb = build_footbridge(p)
    res = run_footbridge(fb)
    rep = footbridge_report(fb, res)
    return fb, res, rep


def main():
    job()   # warm-up (imports, caches)
    times = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        fb, res, rep = job()
        times.append(time.perf_counter() - t0)
    assert res.success, res.message
    t_prev = []
    for _ in range(REPEAT):
        t0 = time.perf_counter()
        job(PrototypeParams(**PREVIOUS_LAYOUT))
        t_prev.append(time.perf_counter() - t0)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [f"## bendact prototype (bench_prototype.py, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, "
             f"{platform.machine()}, Python {platform.python_version()}, numpy {np.__version__}, 1 BLAS thread)",
             "",
             f"Whole ch. 7 run (build + {len(res.states)} stages + report), {REPEAT} runs: best "
             f"{min(times):.3f} s, median {np.median(times):.3f} s (target < 2 s); the previous layout in the same "
             f"session: best {min(t_prev):.3f} s, median {np.median(t_prev):.3f} s (load average {load:.1f} "
             f"on {os.cpu_count()} cores).",
             "",
             "| stage | steps | Newton iterations | wall time [ms] |", "| --- | ---: | ---: | ---: |"]
    for st in res.states:
        lines.append(f"| {st.name} | {st.steps} | {st.iterations} | {1e3 * st.wall_time:.1f} |")
    pr = cProfile.Profile()
    pr.enable()
    job()
    pr.disable()
    buf = io.StringIO()
    pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(8)
    top = [ln for ln in buf.getvalue().splitlines() if ln.strip() and ln.strip()[0].isdigit()][:8]
    lines += ["", "Where the time goes (cProfile, tottime, top 8):", "", "```"] + top + ["```", ""]
    text = "\n".join(lines)
    print(text)
    if "--append" in sys.argv:
        from _results import record_section

        record_section("bendact prototype", text)


if __name__ == "__main__":
    main()
