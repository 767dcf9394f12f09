"""Write tests/verification/tied_arch_reference.json: the results of analyse_tied_arch for the arch family of
test_staged_vs_tied_arch.py, as computed by the private bordered Newton of design/tied_arch.py at commit
9af0d87 (deleted when the tied arch moved onto the staged engine). It is the second method the engine's
tied arch is checked against; it was run once, at that commit, from the worktree root:
``git archive 9af0d87 | tar -x -C /tmp/base && cd /tmp/base && python <this file>``.
Running it on later code would compare the engine with itself."""
import importlib.util, json, sys
from dataclasses import replace
from pathlib import Path
import numpy as np
sys.path.insert(0, str(Path.cwd()))
spec = importlib.util.spec_from_file_location("t", "tests/verification/test_staged_vs_tied_arch.py")
t = importlib.util.module_from_spec(spec); spec.loader.exec_module(t)
from bendact_cli.design.tied_arch import analyse_tied_arch
from bendact_cli.design.loads import eurocode_cases

def arr(a):
    return np.asarray(a, float).round(15).tolist() if np.asarray(a).dtype != bool else np.asarray(a).tolist()

def dump(r):
    out = {"span": r.span, "rise_to_span": r.rise_to_span, "family_forces": arr(r.family_forces),
           "activation": {"x": arr(r.activation.x), "cable_forces": arr(r.activation.cable_forces),
                          "deviator_cosines": arr(r.activation.deviator_cosines)},
           "cases": {}, "deflections": r.deflections}
    for name, st in r.cases.items():
        out["cases"][name] = {"x": arr(st.x), "cable_forces": arr(st.cable_forces), "cable_slack": arr(st.cable_slack),
                              "deviator_forces": arr(st.deviator_forces), "N": arr(st.N), "M": arr(st.M),
                              "added_forces": arr(st.added_forces)}
    return out

ref = {"_about": "analyse_tied_arch of commit 9af0d87 (the private bordered Newton of design/tied_arch.py, "
                 "deleted in the migration onto the staged engine): the second method the engine is checked "
                 "against. Do not regenerate with the engine it checks.", "cases": {}}
for key, (mp, mc) in t.CASES.items():
    r = analyse_tied_arch(mp(), mc())
    assert r.success, (key, r.message)
    ref["cases"][key] = dump(r)
    print(key, "ok")
# the designed initial shape of test_activation_from_a_designed_initial_shape (rise scaled by 1.04)
p = t.table24_params()
base = analyse_tied_arch(p)
am = base.arch; x = base.activation.x
ang = np.array([t.rot_angle(base.activation.frames[:, :, k]) for k in am.rod_nodes])
ref["table24_base"] = dump(base)
shape = (am.rod_s, x[0, am.rod_nodes], 1.04 * x[1, am.rod_nodes], ang, 1.04 * x[:2, am.tip_nodes])
r2 = analyse_tied_arch(replace(p, initial_shape=shape), eurocode_cases(4.0, uls_patterns=()))
assert r2.success
ref["table24_shape_1.04"] = dump(r2)
Path("tests/verification/tied_arch_reference.json").write_text(json.dumps(ref, indent=None, separators=(",", ":")))
