"""Fingerprint of staged results, to compare two checkouts bit for bit (issue 14, session 7: helper ch6setup).

Run with the checkout as the working directory, e.g. the branch start and the branch:

    mkdir /tmp/base && git -C /work/main archive <commit> | tar -x -C /tmp/base
    (cd /tmp/base && python /path/to/scripts/fingerprint_staged.py /tmp/fp_base.json)
    python scripts/fingerprint_staged.py /tmp/fp_new.json      # then compare the two JSON files

One SHA-256 per case over every stage state (positions, frames, reactions, loads, unknowns, targets, iterations,
steps, residual, inertia counts, history, message, snapshots, member states, the members' group data, the
supports) and of every roundoff_floor value taken: ch. 6 genomes (configs/optimize_ch6.yaml) through
run_stages (tests/staged_adapters.py) and analyse_tied_arch (also run again: caches warm), the Table 24 arch at
2-32 el/segment, other spans / rise-to-span targets, rigid deviators, the prototype footbridge and the formfind
staged configs. Environment: NGEN (genomes, default 12), NOPROTO=1 / NOFF=1 skip the prototype / formfind;
BENDACT_NO_NUMBA=1 for the NumPy kernels. Not a test: a tool for before / after comparisons."""
import os, sys, hashlib, json, importlib.util
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
ROOT = os.getcwd(); sys.path.insert(0, ROOT); sys.path.insert(0, ROOT + "/benchmarks")
import numpy as np
from dataclasses import replace
from bendact_cli.mechanics.solvers import newton as nw, bordered as bo
FLOORS = []
_orig = nw.roundoff_floor
def rf(model, x):
    v = _orig(model, x); FLOORS.append(v); return v
nw.roundoff_floor = rf; bo.roundoff_floor = rf
from bendact_cli.mechanics.solvers import dynamic_relaxation as drm; drm.roundoff_floor = rf

def h_obj(o, hs):
    if o is None: hs.update(b"None"); return
    if isinstance(o, np.ndarray):
        hs.update(str(o.dtype).encode() + str(o.shape).encode()); hs.update(np.ascontiguousarray(o).tobytes()); return
    if isinstance(o, (list, tuple)):
        hs.update(b"[%d" % len(o)); [h_obj(v, hs) for v in o]; hs.update(b"]"); return
    if isinstance(o, dict):
        for k in o: hs.update(str(k).encode()); h_obj(o[k], hs)
        return
    if isinstance(o, (float, np.floating)): hs.update(np.float64(o).tobytes()); return
    if hasattr(o, "__dataclass_fields__"):
        for k in o.__dataclass_fields__: hs.update(k.encode()); h_obj(getattr(o, k), hs)
        return
    hs.update(repr(o).encode())

def h_staged(res):
    hs = hashlib.sha256()
    hs.update(repr((res.success, res.status, res.message, res.failed_stage)).encode())
    for st in res.states + ([res.partial] if res.partial is not None else []):
        hs.update(st.name.encode())
        h_obj([st.x, st.frames, st.reactions, st.loads, st.unknowns, st.targets, st.iterations, st.steps,
               st.residual, st.negative_eigenvalues, st.history, st.message, st.solver], hs)
        if st.snapshots: h_obj(st.snapshots, hs)
        for name, ms in dict(st.members).items():
            hs.update(name.encode()); h_obj(ms, hs)
        for mb in st.structure.members:
            g = mb.group
            hs.update(mb.name.encode() + mb.kind.encode())
            for k, v in vars(g).items():
                if k.startswith("_"): continue
                h_obj(v, hs)
        h_obj([st.structure.fixed, st.structure.support_positions, st.structure.support_frames], hs)
    if res.failed is not None:
        h_obj([res.failed.x, res.failed.message, res.failed.history], hs)
    return hs.hexdigest()[:16]

def h_arch(r):
    hs = hashlib.sha256()
    hs.update(repr((r.success, r.status, r.message, r.newton_iterations, r.newton_steps)).encode())
    h_obj(r.family_forces, hs)
    for st in ([r.activation] if r.activation else []) + list(r.cases.values()):
        h_obj({k: v for k, v in vars(st).items()}, hs)
    h_obj(r.deflections, hs)
    return hs.hexdigest()[:16]

out = {}
def rec(name, fn):
    FLOORS.clear()
    h = fn()
    hf = hashlib.sha256(np.array(FLOORS).tobytes()).hexdigest()[:12]
    out[name] = (h, hf, len(FLOORS)); print(name, h, hf, len(FLOORS), flush=True)

import bench_engine_ch6 as b
from bendact_cli.design.tied_arch import analyse_tied_arch, TiedArchParams
from bendact_cli.mechanics.stages import run_stages
probs = b.ch6_problems(int(os.environ.get("NGEN", "12")))
for i, pr in enumerate(probs):
    rec(f"ch6_stages_{i}", lambda: h_staged(b.engine(pr)))
    rec(f"ch6_arch_{i}", lambda: h_arch(analyse_tied_arch(pr.params, pr.load_cases, options=pr.options)))
    rec(f"ch6_stages_rep_{i}", lambda: h_staged(b.engine(pr)))   # again (caches hot)
import bench_verify as bv
from bendact_cli.design.loads import eurocode_cases
for mesh in (2, 3, 4, 8, 16, 32):
    p = bv.params(mesh)
    cases = eurocode_cases(p.rod_length)
    rec(f"t24_{mesh}", lambda: h_arch(analyse_tied_arch(p, cases)))
    rec(f"t24_stages_{mesh}", lambda: h_staged(b.adapters.tied_arch_stages(p, cases)[0:2] and run_stages(*b.adapters.tied_arch_stages(p, cases)[0:2])))
for L, fa in ((3.0, 0.05), (6.0, 0.1), (10.0, 0.15), (4.0, None)):
    p = bv.params(6)
    p = replace(p, rod_length=L, deviator_positions=tuple(np.array([1.0, 2.0, 3.0]) * L / 4), rise_to_span=fa)
    cases = eurocode_cases(L)
    rec(f"span_{L}_{fa}", lambda: h_arch(analyse_tied_arch(p, cases)))
p = replace(bv.params(8), deviator_joint="rigid")
rec("rigid_dev", lambda: h_arch(analyse_tied_arch(p, eurocode_cases(4.0))))
from bendact_cli.design.prototype import PrototypeParams, build_footbridge, run_footbridge
if not os.environ.get("NOPROTO"):
    rec("prototype", lambda: h_staged(run_footbridge(build_footbridge(PrototypeParams()))))
from bendact_cli.cli.formfind import problem_from_spec
from bendact_cli.design.formfind import run_formfind
from bendact_cli.spec.formfind import FormfindSpec
from bendact_cli.spec.loading import load_spec
from pathlib import Path
import bendact_cli.design.formfind as ffm
_rs = ffm.run_stages
CAP = {}
def cap(*a, **k):
    r = _rs(*a, **k); CAP["r"] = r; return r
ffm.run_stages = cap
for stem in () if os.environ.get("NOFF") else ("formfind_bathe_bolourchi", "formfind_elastica_newton", "formfind_bending_torsion_newton",
             "formfind_example_cross_arch", "formfind_elastica", "formfind_circle"):
    spec = load_spec(Path(ROOT) / "configs" / f"{stem}.yaml", FormfindSpec)
    prob = problem_from_spec(spec, Path(ROOT) / "configs")
    def f():
        try: run_formfind(prob)
        except Exception as e: return "ERR " + type(e).__name__ + str(e)[:50]
        return h_staged(CAP["r"])
    rec(stem, f)
json.dump(out, open(sys.argv[1], "w"), indent=0)
