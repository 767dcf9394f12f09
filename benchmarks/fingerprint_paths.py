"""Fingerprint of every staged solve_path call over a family (issue 14: bitwise checks of a speed change).

``python benchmarks/fingerprint_paths.py capture ROOT OUT [--quick]`` runs, with the checkout ROOT, the Table 24
arch (2-32 el/segment, both T0 rows), rise-to-span arches of other spans, ch. 6 genomes (the run_stages adapter
and analyse_tied_arch), the prototype footbridge and four formfind configs, and pickles each path's final state,
unknowns, targets, steps, iterations, message, status and history to OUT. ``... compare A B``: how many paths
are bitwise equal, and the largest differences per family. Use: ``git archive <base> | tar -x -C /tmp/base``,
capture both checkouts (also with BENDACT_NO_NUMBA=1) and compare. Not a timed benchmark; records nothing.
"""

from __future__ import annotations

import functools
import os
import pickle
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def capture(root: str, out: str, quick: bool) -> None:
    sys.path.insert(0, root)
    sys.path.insert(0, root + "/benchmarks")
    sys.path.insert(0, root + "/tests/golden")
    import numpy as np

    from bendact_cli.mechanics import stages

    recs, tag = [], [""]
    orig = stages.solve_path

    @functools.wraps(orig)
    def wrapped(path, x0, F0, **k):
        r = orig(path, x0, F0, **k)
        h = r.history or {}
        recs.append(dict(tag=tag[0], m=path.m, x=np.array(r.x), F=np.array(r.frames), mu=np.array(r.unknowns),
                         tv=np.array(r.targets), steps=r.steps, it=r.iterations, msg=r.message, status=r.status,
                         hist={k2: np.array(v) for k2, v in h.items() if isinstance(v, (list, np.ndarray))}))
        return r

    stages.solve_path = wrapped
    import bench_engine_ch6 as be

    from bendact_cli.design.loads import eurocode_cases
    from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch
    from bendact_cli.mechanics import sections as sec

    E = 30e9

    def params(mesh, T0=11678.0, L=4.0, **kw):
        I = 23.72e3 / E  # noqa: E741
        R = (I / (np.pi / 4 * (1 - 0.9**4))) ** 0.25
        s = sec.chs(2 * R, t=0.1 * R)
        rope = sec.WireRope(d=0.010)
        sc = L / 4.0
        return TiedArchParams(L, E * s.I, E * s.A, E / 2.6 * s.A_shear, (1.0 * sc, 2.0 * sc, 3.0 * sc),
                              (0.3 * sc, 0.4 * sc, 0.3 * sc), cable_EA=rope.EA, cable_breaking_force=rope.breaking_force,
                              cable_forces=(T0, T0), elements_per_segment=mesh, **kw)

    for T0 in (11678.0, 23629.0):
        for mesh in (2, 4, 8, 16) if quick else (2, 3, 4, 6, 8, 12, 16, 32):
            tag[0] = f"t24 T0={T0} mesh={mesh}"
            analyse_tied_arch(params(mesh, T0), eurocode_cases(4.0))
    for L, fa in ((3.0, 0.06), (6.0, 0.10), (4.0, 0.12)):
        for mesh in (4, 8) if quick else (4, 8, 16):
            tag[0] = f"rise L={L} fa={fa} mesh={mesh}"
            try:
                analyse_tied_arch(params(mesh, 1000.0 * L, L=L, rise_to_span=fa), eurocode_cases(L))
            except Exception as exc:  # noqa: BLE001 - a failure is part of the fingerprint's log
                print("fail", tag[0], exc)
    for i, pr in enumerate(be.ch6_problems(4 if quick else 12)):
        tag[0] = f"ch6 {i} engine"
        be.engine(pr)
        tag[0] = f"ch6 {i} ata"
        analyse_tied_arch(pr.params, pr.load_cases)
    if not quick:
        from bendact_cli.design.prototype import PrototypeParams, build_footbridge, run_footbridge

        tag[0] = "prototype"
        run_footbridge(build_footbridge(PrototypeParams()))
    import test_formfind_golden as tfg

    os.chdir(root)
    for stem in ("formfind_bathe_bolourchi", "formfind_elastica_newton", "formfind_bending_torsion_newton",
                 "formfind_bathe_bolourchi_ff"):
        tag[0] = "formfind " + stem
        tfg.run_config(stem)
    with open(out, "wb") as fh:
        pickle.dump(recs, fh)
    print(len(recs), "paths,", sum(r["m"] > 0 for r in recs), "with unknowns; iterations", sum(r["it"] for r in recs))


def compare(fa: str, fb: str) -> int:
    import numpy as np

    with open(fa, "rb") as fh:
        a = pickle.load(fh)
    with open(fb, "rb") as fh:
        b = pickle.load(fh)
    if len(a) != len(b):
        print(f"different numbers of paths: {len(a)} vs {len(b)}")
        return 1
    worst, nbit = {}, 0
    for ra, rb in zip(a, b):
        assert ra["tag"] == rb["tag"]
        same = True
        for k in ("steps", "it", "msg", "status"):
            if ra[k] != rb[k]:
                print("DIFF", ra["tag"], ra["m"], k, ra[k], rb[k])
                same = False
        for k in ("x", "F", "mu", "tv"):
            if ra[k].shape != rb[k].shape:
                print("SHAPE", ra["tag"], k)
                same = False
                continue
            if ra[k].tobytes() != rb[k].tobytes():
                same = False
            d = float(np.abs(ra[k] - rb[k]).max(initial=0.0))
            if k == "x":
                d /= float(np.ptp(ra["x"][0])) or 1.0
            if k == "mu":
                d /= max(float(np.abs(ra[k]).max(initial=0.0)), 1e-300)
            key = (ra["tag"].split()[0], k)
            worst[key] = max(worst.get(key, 0.0), d)
        for k, v in ra["hist"].items():
            w = rb["hist"].get(k)
            if w is None or w.shape != v.shape or not np.array_equal(v, w, equal_nan=True):
                same = False
                print("HIST", ra["tag"], k)
        nbit += same
    print(f"{nbit}/{len(a)} paths bitwise equal (state, unknowns, targets, steps, iterations, messages, history)")
    for k, v in sorted(worst.items()):
        print(*k, f"largest difference {v:.2e}")
    return 0 if nbit == len(a) else 1


if __name__ == "__main__":
    if len(sys.argv) >= 4 and sys.argv[1] == "capture":
        capture(sys.argv[2], sys.argv[3], "--quick" in sys.argv)
    elif len(sys.argv) == 4 and sys.argv[1] == "compare":
        sys.exit(compare(sys.argv[2], sys.argv[3]))
    else:
        sys.exit(__doc__)
