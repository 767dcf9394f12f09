"""Modal and linear buckling analyses (issue #15): wall times on the ch. 7 footbridge and the Table 24 arch.

Run: ``.venv/bin/python benchmarks/bench_dynamics.py`` — prints the table and replaces the "## dynamics"
section of benchmarks/RESULTS.md. Targets of the issue: the first 10 modes of the ch. 7 footbridge under
0.5 s, a buckling analysis under 0.2 s, a 5 s cable-loss time history at 1 ms steps under 30 s
(``mechanics.transient.cable_loss_response``: damaged tangent, static response, two modal analyses, Newmark
with the effective stiffness factorised once; the ch. 7 footbridge at its default mesh and a 4x finer rod mesh).
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))
sys.path.insert(0, str(ROOT))

from _results import best_of, record_section  # noqa: E402

from bendact_cli.design.loads import eurocode_cases  # noqa: E402
from bendact_cli.design.prototype import PrototypeParams, build_footbridge, run_footbridge  # noqa: E402
from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch  # noqa: E402
from bendact_cli.mechanics.buckling import linear_buckling  # noqa: E402
from bendact_cli.mechanics.modal import modal_analysis  # noqa: E402
from bendact_cli.mechanics.transient import cable_loss_response  # noqa: E402


def footbridge(n_elements: int = 24):
    fb = build_footbridge(PrototypeParams(n_elements=n_elements))
    res = run_footbridge(fb)
    er = res.state("erected")
    p = fb.params
    lm = {}
    for m in er.structure.members:
        lm[m.name] = 0.0 if m.name.startswith("virtual") else {
            "rod": fb.section_rod.A * p.rod_density, "strut": fb.section_strut.A * p.steel_density,
            "cable": p.cable_area * p.cable_density}.get(m.kind, 0.0)
    return er, res.state("symmetric"), lm


def cable_loss_rows():
    """5 s of the linear response to the sudden loss of an inner arch cable from the symmetric sandbag case,
    1 ms steps (5000 Newmark steps), ζ = 1 %."""
    rows = []
    for n_el in (24, 96):
        _, sym, lm = footbridge(n_el)
        m = sym.structure.model()
        nf = int(m.free_dofs().sum())
        t, r = best_of(lambda: cable_loss_response(m, sym.x, sym.frames, "cables_left", 1, line_mass=lm,
                                                   damping_ratio=0.01, duration=5.0, dt=1e-3), 2)
        rows.append((f"ch. 7 footbridge (rod {n_el} el.), loss of cables_left[1]: 5 s at 1 ms "
                     f"({r.transient.t.size - 1} Newmark steps)", nf, t,
                     f"DAF = {r.amplification:.4f}, T1 = {r.periods[0] * 1e3:.1f} ms"))
    return rows


def main():
    rows = []
    er, sym, lm = footbridge()
    model = er.structure.model()
    nf = int(model.free_dofs().sum())
    for dense, what in ((True, "dense eigh"), (False, "eigsh shift-invert")):
        t, md = best_of(lambda: modal_analysis(model, er.x, er.frames, n_modes=10, line_mass=lm, axes=(0, 1),
                                               dense=dense), 3)
        rows.append((f"ch. 7 footbridge, 10 modes, {what}", nf, t, f"f1..3 = {md.frequency[0]:.3f}, "
                     f"{md.frequency[1]:.3f}, {md.frequency[2]:.3f} Hz"))
    ms = sym.structure.model()
    t, b = best_of(lambda: linear_buckling(ms, (er.x, er.frames), (sym.x, sym.frames)), 3)
    rows.append(("ch. 7 footbridge, buckling of the symmetric sandbag case", nf, t, f"αcr = {b.alpha_cr:.4g}"))
    p = TiedArchParams(rod_length=4.0, EI=23.72e3, EA=3.06e7, GA=5.9e6, deviator_positions=(1.0, 2.0, 3.0),
                       deviator_lengths=(0.3, 0.4, 0.3), cable_EA=8.6e6, cable_forces=(11678.0, 11678.0),
                       elements_per_segment=8, rod_mass_per_length=2.0)
    r = analyse_tied_arch(p, eurocode_cases(4.0, sls_patterns=(), uls_patterns=("symmetric",)))
    m, a, st = r.arch.model, r.activation, r.cases["uls_symmetric"]
    nfa = int(m.free_dofs().sum())
    t, md = best_of(lambda: modal_analysis(m, a.x, a.frames, n_modes=6, axes=(0, 1)), 5)
    rows.append(("Table 24 arch (8 el./segment), 6 modes", nfa, t, f"f1 = {md.frequency[0]:.3f} Hz"))
    t, b = best_of(lambda: linear_buckling(m, (a.x, a.frames), (st.x, st.frames)), 5)
    rows.append(("Table 24 arch, buckling of uls_symmetric", nfa, t, f"αcr = {b.alpha_cr:.4g}"))
    rows += cable_loss_rows()
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    lines = ["## dynamics (bench_dynamics.py)", "",
             f"{time.strftime('%Y-%m-%d')}, {platform.machine()}, Python {platform.python_version()}, "
             f"load average {load:.1f} (shared 2-core machine); best of 3-5.", "",
             "| analysis | free DoFs | wall time | result |", "| --- | ---: | ---: | --- |"]
    lines += [f"| {a} | {n} | {1e3 * t:.0f} ms | {res} |" for a, n, t, res in rows]
    lines += ["", "Targets (issue #15): 10 modes < 0.5 s, buckling < 0.2 s, 5 s cable-loss history at 1 ms < 30 s."]
    text = "\n".join(lines) + "\n"
    print(text)
    record_section("dynamics", text)


if __name__ == "__main__":
    main()
