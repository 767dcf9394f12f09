"""A 3D staged analysis on the engine: two Table 24 arches side by side (the footbridge's layout in
miniature), activated independently, braced by transverse strut cells (rod level, cable level, X
diagonals at each deviator) inserted stress free, then loaded.

Independent checks: each activated arch equals the planar ``analyse_tied_arch`` arch (same mesh) to
1e-6 of the span although the 3D model has all six DoFs per node; the stress-free struts change
nothing at insertion; a load symmetric about the mid-plane between the arches gives a state mirror-
symmetric about it; a load on one arch only is shared through the struts; global equilibrium of every
stage.
"""

import importlib.util
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.design.loads import eurocode_cases, nodal_loads
from bendact_cli.design.tied_arch import analyse_tied_arch, build_tied_arch
from bendact_cli.mechanics.solvers.bordered import Combination, Perpendicular
from bendact_cli.mechanics.stages import AddMember, Jack, Stage, Support, Target, Unknown, run_stages
from bendact_cli.mechanics.structure import StructureBuilder

_tests = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("test_staged_vs_tied_arch",
                                               _tests / "verification" / "test_staged_vs_tied_arch.py")
arches = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(arches)

WIDTH = 1.0          # m between the arch planes (the thesis footbridge's width at rod level)
TOL_L = 1e-6
TOL_SOLVER = 1e-10   # m: states solved to a relative residual of 1e-10 (~1e-11 m here)
T0 = 11678.0


def two_arches():
    p = arches.table24_params()
    am = build_tied_arch(p)
    b = StructureBuilder()
    parts = []
    for side, z in (("left", -0.5 * WIDTH), ("right", 0.5 * WIDTH)):
        ns = am.rod_s.size
        rod = b.add_nodes(np.vstack([am.rod_s, np.zeros(ns), np.full(ns, z)]))
        n = p.n_deviators
        tips = b.add_nodes(np.vstack([np.asarray(p.deviator_positions), -np.asarray(p.deviator_lengths),
                                      np.full(n, z)]))
        b.rod(f"rod_{side}", np.vstack([rod[:-1], rod[1:]]), am.beam.section)
        dev_rod = rod[am.deviator_rod_nodes - am.rod_nodes[0]]
        b.struts(f"deviators_{side}", np.vstack([dev_rod, tips]), am.deviators.EA)
        cn = np.vstack([np.concatenate([[rod[0]], tips]), np.concatenate([tips, [rod[-1]]])])
        b.cables(f"cables_{side}", cn, am.cables.EA, force=0.0)
        b.hold(rod[0], ["ux", "uy", "uz", "wx"])    # pin, and no spin about the rod chord
        b.hold(rod[-1], ["uy", "uz"])               # roller
        b.hold(tips, ["uz"])                        # deviator tips held out of plane (hinged links)
        parts.append({"rod": rod, "tips": tips, "dev_rod": dev_rod, "side": side})
    return p, am, b.build(), parts


def activation(p, am, part):
    side = part["side"]
    fam = am.cable_family
    perp = [Perpendicular(int(part["dev_rod"][k]), int(part["tips"][k])) for k in range(3)]
    return (tuple(Jack(f"cables_{side}", T0, np.flatnonzero(fam == k)) for k in range(2)),
            (Target(Combination(((perp[0], 0.5), (perp[2], -0.5))), 0.0),),
            (Unknown(f"cables_{side}", "force", np.flatnonzero(fam == 1), guess=T0),))


def run(load_left=1.0, load_right=1.0):
    p, am, s, parts = two_arches()
    stages = []
    # both arches activated independently, one stage each; the right arch's deviator tips are held
    # while its jacks are slack (zero-force cables leave them a mechanism), then released
    tips_r = parts[1]["tips"]
    for part, sup in zip(parts, (Support(tips_r, ("ux", "uy")), Support(tips_r, ("ux", "uy"), release=True))):
        jacks, targets, unknowns = activation(p, am, part)
        stages.append(Stage(f"activate_{part['side']}", jack=jacks, targets=targets, unknowns=unknowns,
                            supports=(sup,), options={"tol": 1e-10}))
    L, R = parts[0]["rod"], parts[1]["rod"]
    q = [int(np.argmin(np.abs(am.rod_s - v))) for v in (1.0, 2.0, 3.0)]   # transverse cells at the deviators
    TL, TR = parts[0]["tips"], parts[1]["tips"]
    cells = np.hstack([np.vstack([L[q], R[q]]), np.vstack([TL, TR]),     # rod-level and cable-level struts
                       np.vstack([L[q], TR]), np.vstack([R[q], TL])])    # X diagonals
    struts = AddMember("struts", "strut", cells, EA=2e7)
    stages.append(Stage("brace", lock=("cables_left", "cables_right"), add=(struts,)))
    case = eurocode_cases(4.0)[1]    # SLS half span
    P1 = nodal_loads(case, am.rod_nodes, am.rod_s, am.model.n_nodes)
    P = np.zeros((6, s.n_nodes))
    P[:, L] = load_left * P1[:, am.rod_nodes]
    P[:, R] = load_right * P1[:, am.rod_nodes]
    stages.append(Stage("load", loads=P, options={"tol": 1e-10}))
    res = run_stages(s, stages)
    assert res.success, res.message
    return p, am, parts, res, case


def test_each_activated_arch_equals_the_planar_arch():
    p, am, parts, res, case = run()
    ref = analyse_tied_arch(p, [case])
    for part in parts:
        st = res.state(f"activate_{part['side']}")
        x = st.x[:, np.concatenate([part["rod"], part["tips"]])]
        assert np.abs(x[:2] - ref.activation.x[:2, np.concatenate([am.rod_nodes, am.tip_nodes])]).max() < TOL_L * 4
        assert np.allclose(x[2], x[2, 0], atol=1e-12)                       # stayed in its plane
        assert st.members[f"cables_{part['side']}"].axial_force[1] == pytest.approx(ref.family_forces[1], rel=1e-8)
    # the left arch activated first is untouched by the right one's activation (to the solver tolerance)
    a, b = res.state("activate_left"), res.state("activate_right")
    assert np.abs(a.x[:, parts[0]["rod"]] - b.x[:, parts[0]["rod"]]).max() < TOL_SOLVER
    brace = res.state("brace")
    assert np.abs(brace.x - b.x).max() < 1e-14 and np.abs(brace.members["struts"].axial_force).max() < 1e-9
    for st in res.states:
        assert st.equilibrium_error() < 1e-7, st.name


def test_symmetric_load_gives_a_mirror_symmetric_state_and_one_sided_load_is_shared():
    p, am, parts, res, case = run()
    L, R = parts[0]["rod"], parts[1]["rod"]
    x = res.state("load").x
    assert np.abs(x[:2, L] - x[:2, R]).max() < TOL_SOLVER
    assert np.abs(x[2, L] + x[2, R]).max() < TOL_SOLVER
    # nothing to share: strut forces at the solver's noise (out-of-plane sway ~1e-10 m x EA/L), < 1e-5 T0
    assert np.abs(res.state("load").members["struts"].axial_force).max() < 1e-5 * T0
    # one arch loaded: the braced pair deflects less there than the arch alone, the other arch follows
    _, _, _, one, _ = run(load_left=1.0, load_right=0.0)
    ref = analyse_tied_arch(p, [case])
    mid = int(np.argmin(np.abs(am.rod_s - 1.0)))
    w_alone = ref.deflections[case.name]
    x0, x1 = one.state("brace").x, one.state("load").x
    w_left = x0[1, L[mid]] - x1[1, L[mid]]
    w_right = x0[1, R[mid]] - x1[1, R[mid]]
    w_alone_q = ref.activation.x[1, am.rod_nodes[mid]] - ref.cases[case.name].x[1, am.rod_nodes[mid]]
    assert w_alone["quarter_left"] == pytest.approx(w_alone_q, rel=1e-9)
    assert 0.0 < w_right < w_left < w_alone_q
    assert np.abs(one.state("load").members["struts"].axial_force).max() > 1e-2 * T0
    assert one.state("load").equilibrium_error() < 1e-7
