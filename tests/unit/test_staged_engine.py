"""Unit tests of the staged-analysis engine (mechanics/structure.py, stages.py, solvers/bordered.py).

Invariants of staged analysis on small 3D structures: global equilibrium of every stage, rigid
rotation, stress-free insertion, gradual removal / support release against structures built
without the member / support, jack-then-lock against a cut cable, bordered targets, the plain
Newton special case against ``solve_newton``, eccentric joints, bad input and non-convergence.
"""

import numpy as np
import pytest

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.truss import chord
from bendact_cli.mechanics.model import BeamSection, straight_rod
from bendact_cli.mechanics.solvers.bordered import Distance
from bendact_cli.mechanics.solvers.newton import solve_newton
from bendact_cli.mechanics.stages import AddMember, Jack, Shorten, Stage, Support, Target, Unknown, run_stages
from bendact_cli.mechanics.structure import StructureBuilder

SEC = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=8e3, EI2=1e4, EI3=1.5e4)
CABLE_EA = 2e6
TOL_STATE = 1e-8        # positions [m] of structures ~2 m across, solved to the default relative residual 1e-9
TOL_EQ = 1e-9           # global equilibrium, relative to the total load + reaction


def frame3d(strut=True, bracket=True, cable_force=200.0, cable_L0=None):
    """A clamped 2 m rod along x with a tip cable to an anchor, an optional strut to the ground and an
    eccentric bracket (rigid offset from rod node 6) with a second cable; returns (builder, nodes)."""
    b = StructureBuilder()
    x, F = straight_rod((0, 0, 0), (2, 0, 0), 8)
    rod = b.add_nodes(x, F)
    A = b.add_nodes(np.array([2.0, 0.0, -1.0]))[0]
    B = b.add_nodes(np.array([1.0, -0.8, -0.6]))[0]
    C = b.add_nodes(np.array([1.5, 0.1, 0.05]))[0]
    D = b.add_nodes(np.array([2.0, 0.8, -0.5]))[0]
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), SEC)
    if cable_L0 is None:
        b.cables("tie", [[rod[-1]], [A]], CABLE_EA, force=cable_force)
    else:
        b.cables("tie", [[rod[-1]], [A]], CABLE_EA, rest_length=cable_L0)
    if strut:
        b.struts("strut", [[rod[4]], [B]], 5e7)
    if bracket:
        b.joints("bracket", [[rod[6]], [C]], kind="rigid")
        b.cables("stay", [[C], [D]], CABLE_EA, force=80.0)
    b.hold(rod[0], "all")
    b.hold([A, B, D], "translations")
    return b, {"rod": rod, "A": A, "B": B, "C": C, "D": D}


def tip_load(n_nodes, node, force=(0.0, 50.0, -100.0)):
    P = np.zeros((6, n_nodes))
    P[:3, node] = force
    return P


def moment_balance(state):
    """|Σ x × (R + P) + Σ (M_R + M_P)| about the origin (loads and reactions)."""
    q = state.reactions + state.loads
    return float(np.abs(np.cross(state.x, q[:3], axis=0).sum(axis=1) + q[3:].sum(axis=1)).max())


def test_every_stage_in_global_equilibrium():
    b, nd = frame3d()
    s = b.build()
    stages = [Stage("jack", jack=(Jack("tie", 300.0), Jack("stay", 120.0))),
              Stage("lock", lock=("tie", "stay")),
              Stage("load", loads=tip_load(s.n_nodes, nd["rod"][-1])),
              Stage("more", add_loads=tip_load(s.n_nodes, nd["rod"][5], (30.0, 0.0, -60.0)))]
    res = run_stages(s, stages)
    assert res.success, res.message
    assert [st.name for st in res.states] == ["jack", "lock", "load", "more"]
    for st in res.states:
        assert st.equilibrium_error() < TOL_EQ
        ref = np.abs(st.loads).sum() + np.abs(st.reactions).sum()
        assert moment_balance(st) < TOL_EQ * ref * 2.0
    # the jacks reached their forces, the locked cables keep them until the load changes the geometry
    assert res.state("jack").members["tie"].axial_force[0] == pytest.approx(300.0, rel=1e-12)
    assert res.state("lock").members["tie"].axial_force[0] == pytest.approx(300.0, rel=1e-9)
    assert not res.state("lock").members["tie"].jack[0]
    assert res.state("load").members["tie"].axial_force[0] != pytest.approx(300.0, rel=1e-3)


def test_rigidly_rotated_problem_gives_rotated_answer():
    R = rot.rotation_about_axis(np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]), 1.1)
    b, nd = frame3d()
    s = b.build()
    P = tip_load(s.n_nodes, nd["rod"][-1])
    PR = np.concatenate([R @ P[:3], R @ P[3:]])
    st = [Stage("jack", jack=(Jack("tie", 300.0),)), Stage("load", lock=("tie",), loads=P)]
    stR = [Stage("jack", jack=(Jack("tie", 300.0),)), Stage("load", lock=("tie",), loads=PR)]
    a = run_stages(s, st)
    r = run_stages(s.rotated(R), stR)
    assert a.success and r.success
    for sa, sr in zip(a.states, r.states):
        assert np.abs(R @ sa.x - sr.x).max() < TOL_STATE
        assert np.abs(np.einsum("ij,jkn->ikn", R, sa.frames) - sr.frames).max() < 1e-8
        for name in sa.members:
            # a penalty joint's force is k_t x (a gap at rounding level): ~1e-6 relative at k_t ~ 1e11 N/m
            rtol = 1e-5 if sa.members[name].kind == "joint" else 1e-8
            assert np.allclose(sa.members[name].axial_force, sr.members[name].axial_force, rtol=rtol, atol=1e-6)
        assert np.abs(R @ sa.reactions[:3] - sr.reactions[:3]).max() < 1e-6


def test_inserting_a_stress_free_member_changes_nothing_until_load():
    b, nd = frame3d(strut=False)
    s = b.build()
    P = tip_load(s.n_nodes, nd["rod"][-1])
    add = AddMember("strut", "strut", [[nd["rod"][4]], [nd["B"]]], EA=5e7)
    res = run_stages(s, [Stage("jack", jack=(Jack("tie", 300.0),)), Stage("insert", add=(add,)),
                         Stage("load", loads=P)])
    without = run_stages(s, [Stage("jack", jack=(Jack("tie", 300.0),)), Stage("load", loads=P)])
    assert res.success and without.success
    jack, ins = res.state("jack"), res.state("insert")
    assert np.abs(ins.x - jack.x).max() < 1e-14            # nothing moved
    assert abs(ins.members["strut"].axial_force[0]) < 1e-6  # N: stress free
    assert np.allclose(ins.reactions[:, :nd["A"] + 1], jack.reactions[:, :nd["A"] + 1], atol=1e-8)
    # under load the strut works and the states differ
    assert abs(res.state("load").members["strut"].axial_force[0]) > 1.0
    assert np.abs(res.state("load").x - without.state("load").x).max() > 1e-4


def test_gradually_removed_member_leaves_the_state_of_a_structure_built_without_it():
    b, nd = frame3d()
    s = b.build()
    P = tip_load(s.n_nodes, nd["rod"][-1])
    with_strut = run_stages(s, [Stage("jack", jack=(Jack("tie", 300.0), Jack("stay", 120.0)), loads=P),
                                Stage("remove", remove=("strut",))])
    b2, _ = frame3d(strut=False)
    s2 = b2.build()
    without = run_stages(s2, [Stage("jack", jack=(Jack("tie", 300.0), Jack("stay", 120.0)), loads=P)])
    assert with_strut.success and without.success
    assert "strut" not in with_strut.final.members
    assert np.abs(with_strut.final.x - without.final.x).max() < TOL_STATE
    assert with_strut.final.equilibrium_error() < TOL_EQ
    # removing every element of a member by index removes the member (part removal: the tied-arch
    # cable-loss cases of tests/verification/test_staged_vs_tied_arch.py)
    part = run_stages(s, [Stage("jack", jack=(Jack("tie", 300.0),), loads=P),
                          Stage("remove", remove=(("stay", [0]),))])
    assert part.success and "stay" not in part.final.members


def test_jack_then_lock_equals_cable_of_the_corresponding_unstressed_length():
    b, nd = frame3d(bracket=False)
    s = b.build()
    P = tip_load(s.n_nodes, nd["rod"][-1])
    F = 350.0
    jacked = run_stages(s, [Stage("jack", jack=(Jack("tie", F),)), Stage("lock", lock=("tie",)),
                            Stage("load", loads=P)])
    assert jacked.success
    L0 = jacked.state("lock").members["tie"].rest_length[0]
    L = float(chord(jacked.state("jack").x[:, [nd["rod"][-1]]], jacked.state("jack").x[:, [nd["A"]]])[0][0])
    assert L0 == pytest.approx(L / (1.0 + F / CABLE_EA), rel=1e-14)
    b2, _ = frame3d(bracket=False, cable_L0=L0)
    cut = run_stages(b2.build(), [Stage("pull", shorten=(Shorten("tie", L0),)), Stage("load", loads=P)])
    direct = run_stages(b2.build(), [Stage("load", loads=P)])   # cut cable pulled in at once
    assert cut.success and direct.success
    assert np.abs(cut.final.x - jacked.final.x).max() < TOL_STATE
    assert np.abs(direct.final.x - jacked.final.x).max() < TOL_STATE
    assert cut.state("pull").members["tie"].axial_force[0] == pytest.approx(F, rel=1e-8)


def test_distance_target_solved_with_a_cable_length_unknown():
    b, nd = frame3d(bracket=False)
    s = b.build()
    tip, A = int(nd["rod"][-1]), int(nd["A"])
    d0 = float(np.linalg.norm(s.positions[:, tip] - s.positions[:, A]))
    target = 0.97 * d0
    res = run_stages(s, [Stage("lock", lock=("tie",)),
                         Stage("pull", targets=(Target(Distance(tip, A), target),),
                               unknowns=(Unknown("tie", "length"),))])
    assert res.success, res.message
    st = res.final
    assert float(np.linalg.norm(st.x[:, tip] - st.x[:, A])) == pytest.approx(target, abs=1e-10)
    assert st.unknowns[0] == pytest.approx(st.members["tie"].rest_length[0], rel=1e-14)
    # the same cut length given directly reproduces the state
    b2, _ = frame3d(bracket=False, cable_L0=float(st.unknowns[0]))
    direct = run_stages(b2.build(), [Stage("load")])
    assert np.abs(direct.final.x - st.x).max() < TOL_STATE
    # a target the cable can only reach by pushing: DesignError
    with pytest.raises(DesignError, match="push") as exc:
        run_stages(s, [Stage("push", targets=(Target(Distance(tip, A), 1.02 * d0),),
                             unknowns=(Unknown("tie", "force"),))])
    assert exc.value.key == "stages[0].targets"
    # a force unknown for the same target: the tension of the cut cable above
    res_f = run_stages(s, [Stage("pull", targets=(Target(Distance(tip, A), target),),
                                 unknowns=(Unknown("tie", "force"),))])
    assert res_f.success
    assert res_f.final.unknowns[0] == pytest.approx(st.members["tie"].axial_force[0], rel=1e-7)


def continuous_beam(middle_support=True):
    """Planar 4 m rod on three supports (x-y plane) under a downward line of nodal loads."""
    b = StructureBuilder()
    x, F = straight_rod((0, 0, 0), (4, 0, 0), 16)
    rod = b.add_nodes(x, F)
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), SEC)
    b.hold(rod[0], ["ux", "uy"])
    b.hold(rod[-1], ["uy"])
    if middle_support:
        b.hold(rod[8], ["uy"])
    P = np.zeros((6, rod.size))
    P[1, 1:-1] = -400.0
    b.load(rod[1:-1], (0.0, -400.0, 0.0))
    return b.build().planar(), rod


def test_released_support_equals_structure_built_without_it():
    s, rod = continuous_beam(True)
    res = run_stages(s, [Stage("load"), Stage("release", supports=(Support(int(rod[8]), ("uy",), release=True),))])
    s2, _ = continuous_beam(False)
    ref = run_stages(s2, [Stage("load")])
    assert res.success and ref.success
    assert abs(res.state("load").reactions[1, rod[8]]) > 100.0       # the support carried load
    assert res.final.reactions[1, rod[8]] == 0.0
    assert np.abs(res.final.x - ref.final.x).max() < TOL_STATE
    assert res.final.equilibrium_error() < TOL_EQ


def test_moved_support_plain_path_equals_solve_newton():
    """With no unknowns the bordered solver is plain Newton: the same discrete equations as
    solve_newton, so a moved and rotated clamp gives the same state (an independent stepping)."""
    b, nd = frame3d(bracket=False, cable_force=None, cable_L0=None)
    s = b.build()
    tip = int(nd["rod"][-1])
    Rz = rot.rotation_about_axis(np.array([0.0, 0.0, 1.0]), 0.4) @ s.frames[:, :, 0]
    stage = Stage("move", supports=(Support(0, "all", move=np.array([0.1, 0.05, -0.1]), frame=Rz),),
                  options={"initial_step": 0.25, "max_step": 0.25})
    res = run_stages(s, [stage])
    model = res.final.structure.model()
    ref = solve_newton(model.with_state(s.positions, s.frames), load_steps=4, tol=1e-10)
    assert res.success and ref.success
    assert np.abs(res.final.x - ref.x).max() < TOL_STATE
    assert np.abs(res.final.x[:, 0] - (s.positions[:, 0] + [0.1, 0.05, -0.1])).max() < 1e-15
    assert res.final.x[0, tip] != pytest.approx(s.positions[0, tip], abs=1e-3)


def test_eccentric_joint_carries_its_offset_like_a_stiff_bracket():
    """A cantilever with a rigid bracket (offset e from rod node 6, a RigidLink) loaded at the bracket
    tip equals the same bracket built as a very stiff GEM beam element: the arm turns with the rod
    node (the load's moment changes with the rotation) and the deflection is large."""
    P = np.array([0.0, -300.0, 200.0])
    e = np.array([0.0, 0.15, 0.1])
    out = []
    for bracket in ("link", "beam"):
        b = StructureBuilder()
        x, F = straight_rod((0, 0, 0), (2, 0, 0), 8)
        rod = b.add_nodes(x, F)
        b.rod("rod", np.vstack([rod[:-1], rod[1:]]), SEC)
        b.hold(rod[0], "all")
        c = b.add_nodes(x[:, 6] + e, rot.frame_from_tangent(e))[0]
        if bracket == "link":
            b.joints("bracket", [[rod[6]], [c]], kind="rigid", stiffness_factor=1e4)
        else:
            stiff = BeamSection(EA=1e13, GA2=1e13, GA3=1e13, GJ=1e10, EI2=1e10, EI3=1e10)
            b.rod("bracket", [[rod[6]], [c]], stiff)
        b.load(c, P)
        res = run_stages(b.build(), [Stage("load", options={"initial_step": 0.5})])
        assert res.success, res.message
        out.append(res.final.x)
    w = np.abs(out[1][:, :9] - x).max()
    assert w > 1e-2                                      # a large, nonlinear deflection
    assert np.abs(out[0] - out[1]).max() < 1e-5 * w
    # the arm kept its length and turned with the rod node
    assert np.linalg.norm(out[0][:, 9] - out[0][:, 6]) == pytest.approx(np.linalg.norm(e), rel=1e-7)


def test_bad_input_names_the_key():
    b, nd = frame3d()
    s = b.build()
    with pytest.raises(DesignError) as exc:
        run_stages(s, [Stage("add", add=(AddMember("brace", "strut", [[0], [999]], EA=1e6),))])
    assert "999" in str(exc.value) and exc.value.key == "stages[0].add[0].nodes"
    with pytest.raises(DesignError) as exc:
        run_stages(s, [Stage("t", targets=(Target(Distance(0, 3), 1.0),))])
    assert exc.value.key == "stages[0].unknowns"
    with pytest.raises(DesignError) as exc:
        run_stages(s, [Stage("j", jack=(Jack("strut", 10.0),))])
    assert "only cables" in str(exc.value)
    with pytest.raises(DesignError):
        run_stages(s, [Stage("c", start_from="nowhere")])
    with pytest.raises(DesignError) as exc:
        run_stages(s, [Stage("o", options={"tolerance": 1e-9})])
    assert exc.value.key == "stages[0].options.tolerance"
    with pytest.raises(DesignError):
        run_stages(s, [Stage("r", remove=("no_such_member",))])
    with pytest.raises(DesignError) as exc:
        StructureBuilder().add_nodes(np.zeros(3)) is not None
        bb = StructureBuilder()
        bb.add_nodes(np.zeros((3, 2)))
        bb.struts("s", [[0], [2]], 1.0)
    assert "does not exist" in str(exc.value)


def test_non_convergence_keeps_the_stages_done():
    b, nd = frame3d()
    s = b.build()
    P = tip_load(s.n_nodes, nd["rod"][-1], (0.0, 0.0, -2e5))   # far beyond the first step's reach
    res = run_stages(s, [Stage("jack", jack=(Jack("tie", 300.0),)),
                         Stage("crush", loads=P, options={"max_iterations": 2, "min_step": 0.25})])
    assert not res.success and res.status == 3
    assert res.failed_stage == "crush" and [st.name for st in res.states] == ["jack"]
    assert "crush" in res.message


def test_step_hook_sees_every_step_and_can_stop_the_path():
    b, nd = frame3d()
    s = b.build()
    P = tip_load(s.n_nodes, nd["rod"][-1])
    seen = []
    res = run_stages(s, [Stage("load", loads=P, options={"initial_step": 0.25, "max_step": 0.25})],
                     on_step=lambda name, info: seen.append((name, info.t)))
    assert res.success and [t for _, t in seen] == [0.25, 0.5, 0.75, 1.0]
    stop = run_stages(s, [Stage("load", loads=P, options={"initial_step": 0.25, "max_step": 0.25})],
                      on_step=lambda name, info: "limit point" if info.t >= 0.5 else None)
    assert stop.status == 2 and "limit point" in stop.message


def test_target_gradients_match_central_differences():
    from bendact_cli.mechanics.solvers import bordered as bd

    rng = np.random.default_rng(7)
    x = rng.normal(size=(3, 6))
    F = rot.expm_so3(rng.normal(size=(3, 6)))
    perp = bd.Perpendicular(1, 4)
    for tg in (bd.RiseToSpan(0, 5, 2), perp, bd.Distance(2, 3), bd.Distance(2, 3, axis=(0.0, 0.6, 0.8)),
               bd.Combination(((perp, 0.5), (bd.Perpendicular(3, 0, director=1), -0.5)))):
        g = bd._gradient6(tg, x, F)

        class NoGrad:   # the same target seen without its analytic gradient
            nodes = tg.nodes
            value = staticmethod(tg.value)

        g_fd = bd._gradient6(NoGrad(), x, F)
        assert np.abs(g - g_fd).max() < 1e-7 * max(np.abs(g).max(), 1.0), type(tg).__name__


def fan(cables=(0, 1, 2)):
    """Clamped rod along x held up by cables from nodes 2, 4, 6 to anchors above; a tip load."""
    b = StructureBuilder()
    x, F = straight_rod((0, 0, 0), (3, 0, 0), 6)
    rod = b.add_nodes(x, F)
    anchors = b.add_nodes(np.array([[0.5, 1.5, 2.5], [1.0, 1.0, 1.0], [0.2, -0.2, 0.0]]))
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), SEC)
    pick = list(cables)
    b.cables("stays", np.vstack([rod[[2, 4, 6]][pick], anchors[pick]]), CABLE_EA)
    b.hold(rod[0], "all")
    b.hold(anchors, "translations")
    b.load(rod[-1], (0.0, -400.0, 150.0))
    return b.build()


def test_removing_elements_refers_to_the_member_at_the_stage_start():
    whole = run_stages(fan(), [Stage("load"), Stage("cut", remove=(("stays", [2]), ("stays", [0])))])
    once = run_stages(fan(), [Stage("load"), Stage("cut", remove=(("stays", [0, 2]),))])
    ref = run_stages(fan(cables=(1,)), [Stage("load")])
    assert whole.success and once.success and ref.success
    assert whole.final.members["stays"].axial_force.size == 1
    assert np.abs(whole.final.x - ref.final.x).max() < TOL_STATE
    assert np.abs(once.final.x - ref.final.x).max() < TOL_STATE
    assert whole.final.members["stays"].axial_force[0] == pytest.approx(ref.final.members["stays"].axial_force[0],
                                                                        rel=1e-7)
    with pytest.raises(DesignError, match="only be removed whole"):
        run_stages(fan(), [Stage("cut", remove=(("rod", [0]),))])


def test_analytic_unknown_sensitivity_matches_central_differences():
    """∂f_int/∂μ of force and length unknowns (stages._unknown_sensitivity) against the solver's
    generic central differences of the parametric groups."""
    from bendact_cli.mechanics import stages as stg
    from bendact_cli.mechanics.solvers.bordered import _sensitivity
    from bendact_cli.mechanics.solvers.newton import _Pattern

    s = fan()
    x = s.positions + 0.01 * np.random.default_rng(2).normal(size=s.positions.shape)
    stage = Stage("u", unknowns=(Unknown("stays", "force", [0, 2], weights=[1.0, 0.5]),
                                 Unknown("stays", "length", [1])),
                  targets=(Target(Distance(2, 7), 1.0), Target(Distance(4, 8), 1.0)))
    s0, params, _, _, (mu0, mu1, scale) = stg._prepare(s, stage, 0)
    wrapped = s0
    for name, ps in params.items():
        ps.wrapper.update(ps.group_at(0.0, mu0))
        wrapped = wrapped.with_member(stg.Member(name, ps.member.kind, ps.wrapper))
    model = wrapped.model()
    pat = _Pattern(model, model.free_dofs())
    mu = np.array([250.0, 0.97 * mu0[1]])     # the length unknown shortened: a taut cable

    def set_parameters(t, m_):
        for ps in params.values():
            ps.wrapper.update(ps.group_at(t, m_))

    from bendact_cli.mechanics.solvers.bordered import BorderedPath
    idx = tuple(i for i, m_ in enumerate(wrapped.members) if m_.name in params)
    fd = BorderedPath(model, None, None, set_parameters, idx, stage.targets)
    an = BorderedPath(model, None, None, set_parameters, idx, stage.targets,
                      sensitivity=lambda t, m_, xx, FF: stg._unknown_sensitivity(params, t, m_, xx, 2, s.n_nodes))
    S_fd = _sensitivity(fd, 0.0, mu, x, s.frames, pat, scale)
    S_an = _sensitivity(an, 0.0, mu, x, s.frames, pat, scale)
    assert np.abs(S_an).max() > 0
    assert np.abs(S_an - S_fd).max() < 1e-6 * np.abs(S_an).max()


def test_added_member_with_a_given_unstressed_length_and_an_added_jack():
    """A cable added with a cut length shorter than the gap is pulled in over the stage: the end state
    equals the structure built with that cable from the start; a cable added as a jack reaches its
    force (and equals a Jack on an existing zero-force cable)."""
    b, nd = frame3d(bracket=False, strut=False)
    s = b.build()
    tip, B = int(nd["rod"][-1]), int(nd["B"])
    first = run_stages(s, [Stage("jack", jack=(Jack("tie", 300.0),))])
    gap = float(np.linalg.norm(first.final.x[:, tip] - first.final.x[:, B]))
    L0 = 0.98 * gap      # shorter than the gap at the stage start: pulled in over the stage
    added = run_stages(s, [Stage("jack", jack=(Jack("tie", 300.0),)),
                           Stage("add", add=(AddMember("brace", "cable", [[tip], [B]], EA=CABLE_EA, rest_length=L0),))])
    b2, _ = frame3d(bracket=False, strut=False)
    b2.cables("brace", [[tip], [B]], CABLE_EA, rest_length=L0)
    built = run_stages(b2.build(), [Stage("jack", jack=(Jack("tie", 300.0),))])
    assert added.success and built.success
    assert np.abs(added.final.x - built.final.x).max() < TOL_STATE
    assert added.final.members["brace"].axial_force[0] > 100.0
    jacked = run_stages(s, [Stage("add", add=(AddMember("brace", "cable", [[tip], [B]], EA=CABLE_EA, force=150.0),))])
    b3, _ = frame3d(bracket=False, strut=False)
    b3.cables("brace", [[tip], [B]], CABLE_EA, force=0.0)
    ref = run_stages(b3.build(), [Stage("jack", jack=(Jack("brace", 150.0),))])
    assert jacked.success and ref.success
    assert jacked.final.members["brace"].axial_force[0] == pytest.approx(150.0, rel=1e-12)
    assert jacked.final.members["brace"].jack[0]
    assert np.abs(jacked.final.x - ref.final.x).max() < TOL_STATE


def test_a_released_support_held_again_holds_the_node_where_it_is():
    s, rod = continuous_beam(True)
    mid = int(rod[8])
    res = run_stages(s, [Stage("load"), Stage("release", supports=(Support(mid, ("uy",), release=True),)),
                         Stage("hold", supports=(Support(mid, ("uy",)),), add_loads=-s.loads)])
    assert res.success, res.message
    y_released = res.state("release").x[1, mid]
    assert y_released < -1e-4
    assert res.final.x[1, mid] == pytest.approx(y_released, abs=1e-15)   # propped where it had sagged to
    assert res.final.reactions[1, mid] != 0.0
