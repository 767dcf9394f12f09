"""The per-analysis shortcuts of the tied-arch engine outside the Newton iterations (issue 14): each gives
what the long way gives, bit for bit, on a family of arches, and nothing cached is shared with a result."""

import dataclasses

import numpy as np
import pytest

from bendact_cli.design import tied_arch as ta
from bendact_cli.design.loads import LineLoad, LoadCaseDef, PointLoad, eurocode_cases
from bendact_cli.design.tied_arch import AddedMember, TiedArchParams, build_tied_arch
from bendact_cli.errors import DesignError
from bendact_cli.mechanics.model import BeamSection
from bendact_cli.mechanics.stages import member_states, run_stages
from bendact_cli.mechanics.structure import StructureBuilder


def arch(**kw):
    d = dict(rod_length=4.0, EI=23.72e3, EA=3.06e7, GA=5.9e6, deviator_positions=(1.0, 2.0, 3.0),
             deviator_lengths=(0.3, 0.4, 0.3), cable_EA=8.6e6, cable_forces=(8000.0, 8000.0),
             cable_breaking_force=1e5, elements_per_segment=4)
    d.update(kw)
    return TiedArchParams(**d)


FAMILY = [
    dict(),
    dict(rod_length=7.3, deviator_positions=(1.1, 3.65, 6.2), deviator_lengths=(0.5, 0.7, 0.5), elements_per_segment=7),
    dict(rod_length=12.0, deviator_positions=(2.0, 4.0, 6.0, 8.0, 10.0), deviator_lengths=(0.4, 0.8, 1.0, 0.8, 0.4),
         cable_forces=(9e3, 8e3, 7e3), elements_per_segment=3),
    dict(deviator_joint="rigid", deviator_EI=2e6, elements_per_segment=2),
    dict(supports=(("pin", 0.3), ("roller", "tip:2"))),
    dict(supports=(("pin", 0.0), ("pin", 4.0)), cable_forces=(8e3, 7e3, 7e3, 8e3)),
    dict(added_members=(AddedMember(0.7, "tip:1", 1e6, "strut", "s"), AddedMember("tip:0", "support:1", 2e6, "cable"))),
    dict(deviator_positions=(1.5,), deviator_lengths=(0.35,), cable_forces=(5e3,), perpendicular=False),
]


def reference_arch(p: TiedArchParams):
    """The flat arch through the StructureBuilder, node by node (the construction build_tied_arch had before
    its topology cache): an independent route to the same Structure."""
    L = float(p.rod_length)
    s_dev, h = np.asarray(p.deviator_positions, float), np.asarray(p.deviator_lengths, float)
    n = s_dev.size
    sup_s = [float(w) for _, w in p.supports if not isinstance(w, str)]
    sup_s += [float(v) for m in p.added_members for v in (m.start, m.end) if not isinstance(v, str)]
    s = ta._rod_mesh(L, s_dev, int(p.elements_per_segment), sup_s)
    b = StructureBuilder()
    rod = b.add_nodes(np.vstack([s, np.zeros(s.size), np.zeros(s.size)]), names=[f"rod.{k}" for k in range(s.size)])
    tip = b.add_nodes(np.vstack([s_dev, -h, np.zeros(n)]), names=[f"tip.{k}" for k in range(n)])

    def node_at(v):
        return int(rod[int(np.argmin(np.abs(s - v)))])

    dev = np.array([node_at(v) for v in s_dev], int)
    EI, EA, GA = float(p.EI), float(p.EA), float(p.GA)
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]),
          BeamSection(EA=EA, GA2=GA, GA3=GA, GJ=EI / 1.3, EI2=EI, EI3=EI, mass_per_length=float(p.rod_mass_per_length)),
          rest_length=np.diff(s))
    dEA = float(p.deviator_EA) if p.deviator_EA is not None else 1e3 * EA
    if p.deviator_joint == "rigid":
        dEI = float(p.deviator_EI) if p.deviator_EI is not None else 1e3 * EI
        b.rod("deviators", np.vstack([dev, tip]), BeamSection(EA=dEA, GA2=dEA, GA3=dEA, GJ=dEI, EI2=dEI, EI3=dEI))
    else:
        b.struts("deviators", np.vstack([dev, tip]), dEA)
    cab = np.vstack([np.concatenate([[rod[0]], tip]), np.concatenate([tip, [rod[-1]]])])
    b.cables("cables", cab, np.broadcast_to(np.asarray(p.cable_EA, float), (n + 1,)), force=0.0,
             breaking_force=p.cable_breaking_force)
    sup = []
    for kind, where in p.supports:
        node = int(tip[int(where.split(":")[1])]) if isinstance(where, str) else node_at(float(where))
        sup.append(node)
        b.hold(node, ["ux", "uy"] if kind == "pin" else ["uy"])
    return b.build().planar(), s, rod, tip, dev, np.array(sup), node_at(0.5 * L), [node_at(0.25 * L), node_at(0.75 * L)]


def assert_same_array(a, b):
    a, b = np.asarray(a), np.asarray(b)
    assert a.dtype == b.dtype and a.shape == b.shape
    assert a.tobytes() == b.tobytes()       # bit for bit (signed zeros, NaN payloads)


def assert_same_structure(s, r):
    for attr in ("positions", "frames", "fixed", "support_positions", "support_frames", "loads"):
        assert_same_array(getattr(s, attr), getattr(r, attr))
    assert s.node_names == r.node_names and s.names() == r.names()
    for m, q in zip(s.members, r.members):
        assert m.kind == q.kind and type(m.group) is type(q.group)
        for k, v in vars(q.group).items():
            if isinstance(v, np.ndarray):
                assert_same_array(getattr(m.group, k), v)


@pytest.mark.parametrize("kw", FAMILY)
def test_cached_layout_builds_the_builder_arch(kw):
    """build_tied_arch (topology from the per-topology cache) equals the arch assembled node by node with
    the StructureBuilder: spans, meshes, 1-5 deviators, rigid deviators, supports on tips and inside the
    rod, two pins, added members."""
    p = arch(**kw)
    for _ in range(2):                                   # a cache miss, then a hit
        am = build_tied_arch(p)
        r, s, rod, tip, dev, sup, mid, q = reference_arch(p)
        assert_same_structure(am.structure, r)
        for a, b in ((am.rod_s, s), (am.rod_nodes, rod), (am.tip_nodes, tip), (am.deviator_rod_nodes, dev),
                     (am.support_nodes, sup), (am.quarter_nodes, np.array(q))):
            assert_same_array(a, b)
        assert am.mid_node == mid


def test_arrays_of_an_arch_are_its_own():
    """Editing one arch's arrays in place leaves the next arch of the same topology as it should be (the
    cached layout is read only and copied into every arch); the cache itself refuses writes."""
    p = arch(elements_per_segment=5)
    am = build_tied_arch(p)
    for a in (am.rod_s, am.rod_nodes, am.tip_nodes, am.deviator_rod_nodes, am.cable_family, am.quarter_nodes,
              am.support_nodes, am.structure.positions, am.structure.frames, am.structure.fixed,
              am.structure.member("rod").group.nodes, am.structure.member("cables").group.nodes):
        assert a.flags.writeable
        a[...] = 0
    assert_same_structure(build_tied_arch(p).structure, reference_arch(p)[0])
    lay = next(v for k, v in vars(ta).items() if k == "_layout").cache_info()
    assert lay.hits >= 1
    with pytest.raises(ValueError):
        ta._layout(4.0, (1.0, 2.0, 3.0), 5, (("pin", 0.0), ("roller", 4.0)), (0.0, 4.0), False).s[0] = 1.0


def test_bad_input_keeps_its_message_and_order():
    """A structure-level error still names its key, and an input with two faults reports the first in the
    order of the checks (the cable EA before the supports' mechanism, cached topology or not)."""
    mech = dict(supports=(("pin", 0.0), ("roller", 0.0)))
    for _ in range(2):
        with pytest.raises(DesignError) as e:
            build_tied_arch(arch(**mech))
        assert e.value.key == "supports"
        with pytest.raises(DesignError) as e:
            build_tied_arch(arch(cable_EA=-1.0, **mech))
        assert e.value.key == "cables.EA"
    with pytest.raises(DesignError) as e:
        build_tied_arch(arch(deviator_lengths=(0.3, 0.4, 0.31), perpendicular=True))
    assert e.value.key == "deviators"
    build_tied_arch(arch(deviator_lengths=(0.3, 0.4, 0.3 * (1 + 1e-13))))   # symmetric within rtol 1e-12


def test_allclose_formula_is_numpys():
    rng = np.random.default_rng(7)
    special = np.array([0.0, -0.0, 1.0, 1.0 + 1e-12, 1.0 - 1e-9, np.nan, np.inf, -np.inf, 1e-300, 3.0])
    for _ in range(3000):
        n = int(rng.integers(1, 6))
        a = rng.choice(special, n)
        b = a + rng.normal(0.0, 1e-9, n) if rng.random() < 0.5 else rng.choice(special, n)
        for rtol, atol in ((0.0, 4e-9), (1e-12, 0.0), (1e-5, 1e-8)):
            with np.errstate(all="ignore"):
                assert ta._allclose(a, b, rtol, atol) == np.allclose(a, b, rtol=rtol, atol=atol)


CASES = eurocode_cases(4.0) + [LoadCaseDef("no_cable_1", removed_cables=(1,), line_loads=(LineLoad(400.0, 0.0, 4.0),)),
                               LoadCaseDef("no_cables_0_3", removed_cables=(0, 3), point_loads=(PointLoad(80.0, 2.0),))]


@pytest.mark.parametrize("kw", [dict(), dict(deviator_joint="rigid"), FAMILY[6], FAMILY[1]])
def test_arch_states_are_the_member_states(kw):
    """Every ArchState of an analysis holds the numbers the stage's member_states give (the long way:
    every member's full MemberState), for activation and load cases, removed cables and added members."""
    p = arch(**kw)
    s, stages, am = ta.tied_arch_stages(p, CASES)
    res = run_stages(s, stages)
    assert res.success
    erected = res.state("erected")
    arch_after = dataclasses.replace(am.with_structure(erected.structure),
                                     **(ta._added_ids(am) if p.added_members else {}))
    for st in res.states:
        if st.name == "erected":
            continue
        case = next((c for c in CASES if c.name == st.name), None)
        removed = case.removed_cables if case else ()
        a = ta.state_of(arch_after if case else am, st, st.name, removed)
        ms = member_states(st.structure)
        assert_same_array(a.N, ms["rod"].section_forces[0])
        assert_same_array(a.V, ms["rod"].section_forces[1])
        assert_same_array(a.M, ms["rod"].section_forces[5])
        assert_same_array(a.rod_xy, ms["rod"].midpoints[:2])
        assert_same_array(a.deviator_forces, ms["deviators"].axial_force)
        keep = np.setdiff1d(np.arange(am.cable_family.size), np.asarray(removed, int))
        assert_same_array(a.cable_forces[keep], ms["cables"].axial_force)
        assert_same_array(a.cable_slack[keep], ms["cables"].slack)
        assert np.all(a.cable_forces[list(removed)] == 0.0) and np.all(a.cable_slack[list(removed)])
        if p.added_members and "added_struts" in ms:
            ids = ta._added_ids(am)
            assert_same_array(a.added_forces[ids["added_strut_ids"]], ms["added_struts"].axial_force)
            assert_same_array(a.added_forces[ids["added_cable_ids"]], ms["added_cables"].axial_force)
            assert_same_array(a.added_slack[ids["added_cable_ids"]], ms["added_cables"].slack)
        N_ends, V_ends, M_ends = ta._element_end_section_forces(st.structure.member("rod").group, st.x, st.frames)
        for u, v in ((a.N_ends, N_ends), (a.V_ends, V_ends), (a.M_ends, M_ends)):
            assert_same_array(u, v)
    # the lazy members of the stage states were not evaluated by reading the arch states
    assert all(dict.__len__(st.members) == 0 for st in res.states)


def test_sine_start_from_the_cached_arc_length():
    """The one-stage activation's start is the trapezoidal arc length of the sine, computed per f/a and
    kept read only: the same shape as computing it anew, for several f/a and rod lengths."""
    for fa, L in ((0.06, 4.0), (0.12, 7.3), (0.3, 12.0)):
        p = arch(rise_to_span=fa, rod_length=L, deviator_positions=(L / 4, L / 2, 3 * L / 4))
        am = build_tied_arch(p)
        x0, R0 = ta._sine_start(am)
        u = np.linspace(0.0, 1.0, 2001)
        ds = np.sqrt(1.0 + (np.pi * fa * np.cos(np.pi * u)) ** 2)
        S = np.concatenate([[0.0], np.cumsum(0.5 * (ds[1:] + ds[:-1]) * np.diff(u))])
        uc, Sc = ta._sine_arc_length(fa)
        assert_same_array(uc, u) and assert_same_array(Sc, S)
        assert not Sc.flags.writeable
        a = L / S[-1]
        ur = np.interp(am.rod_s / a, S, u)
        assert_same_array(x0[0, am.rod_nodes], a * ur)
        assert_same_array(x0[1, am.rod_nodes], fa * a * np.sin(np.pi * ur))


def test_verify_without_tables_is_the_same_outcome():
    """run_verify(tables=False) (the optimiser's and the sweeps' call) gives the same result, checks, status
    and message as the full verify, without the output tables; also for a non-converged and an infeasible arch."""
    from bendact_cli.design.checks import CheckCriteria
    from bendact_cli.design.verify import VerifyProblem, run_verify
    from bendact_cli.mechanics import sections as sec

    s = sec.chs(0.06, t=0.003)
    rope = sec.WireRope(d=0.008)
    for kw, status in ((dict(), {"ok", "checks_failed"}), (dict(cable_forces=(40e3, 40e3)), {"not_converged"}),
                       (dict(deviator_positions=(1.0, 1.0, 3.0)), {"failed"})):
        p = arch(EI=30e9 * s.I, EA=30e9 * s.A, cable_EA=rope.EA, cable_breaking_force=rope.breaking_force, **kw)
        pr = VerifyProblem(p, tuple(eurocode_cases(4.0)), CheckCriteria(), s, 30e9, 400e6, rope)
        full, lean = run_verify(pr), run_verify(pr, tables=False)
        assert status is None or full.status in status
        assert lean.tables == {} and bool(full.tables) == (full.result.activation is not None)
        assert [c.as_dict() for c in lean.checks] == [c.as_dict() for c in full.checks]
        assert (lean.status, lean.exit_code, lean.message) == (full.status, full.exit_code, full.message)
        for name in full.result.cases:
            assert_same_array(lean.result.cases[name].M_ends, full.result.cases[name].M_ends)
        assert lean.result.deflections == full.result.deflections


def test_nodal_loads_kept_per_case_and_mesh_are_fresh_arrays():
    """The nodal loads of a case on a mesh are computed once and handed out as new arrays (editing one
    leaves the next as computed); another mesh, mass or an unhashable case is computed anew."""
    from bendact_cli.design import loads as ld

    am = build_tied_arch(arch(elements_per_segment=6))
    n = am.structure.n_nodes
    for case in eurocode_cases(4.0, self_weight_factor_uls=1.0) + CASES[-2:]:
        direct = ld._nodal_loads(case, am.rod_nodes, am.rod_s, n, 3.0)
        first = ld.nodal_loads(case, am.rod_nodes, am.rod_s, n, 3.0)
        assert_same_array(first, direct)
        first[...] = 7.0
        again = ld.nodal_loads(case, am.rod_nodes, am.rod_s, n, 3.0)
        assert_same_array(again, direct) and again.flags.writeable
        assert_same_array(ld.nodal_loads(case, am.rod_nodes, am.rod_s, n, 0.0), ld._nodal_loads(case, am.rod_nodes,
                                                                                                  am.rod_s, n, 0.0))
    other = build_tied_arch(arch(elements_per_segment=3))
    c = eurocode_cases(4.0)[1]
    assert_same_array(ld.nodal_loads(c, other.rod_nodes, other.rod_s, other.structure.n_nodes),
                      ld._nodal_loads(c, other.rod_nodes, other.rod_s, other.structure.n_nodes))
    listed = LoadCaseDef("listed", line_loads=[LineLoad(100.0, 0.0, 2.0)])        # a list: not hashable
    assert_same_array(ld.nodal_loads(listed, am.rod_nodes, am.rod_s, n), ld._nodal_loads(listed, am.rod_nodes,
                                                                                           am.rod_s, n))
