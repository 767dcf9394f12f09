"""Unit tests of design/tied_arch.py: model building, bad input, staging, equilibrium."""

import numpy as np
import pytest

from bendact_cli.design.loads import LineLoad, LoadCaseDef, PointLoad, eurocode_cases
from bendact_cli.design.tied_arch import (STATUS_INFEASIBLE, AddedMember, TiedArchParams,
                                          analyse_tied_arch, build_tied_arch)
from bendact_cli.errors import DesignError


def base(**kw):
    d = dict(rod_length=4.0, EI=23.72e3, EA=3.06e7, GA=5.9e6, deviator_positions=(1.0, 2.0, 3.0),
             deviator_lengths=(0.3, 0.4, 0.3), cable_EA=8.6e6, cable_forces=(8000.0, 8000.0),
             elements_per_segment=4)
    d.update(kw)
    return TiedArchParams(**d)


def test_mesh_has_stations_and_deviator_nodes():
    am = build_tied_arch(base(deviator_positions=(0.9, 2.0, 3.1)))
    s = am.rod_s
    for v in (0.0, 0.9, 1.0, 2.0, 3.0, 3.1, 4.0):
        assert np.min(np.abs(s - v)) < 1e-12
    assert am.cable_family.tolist() == [0, 1, 1, 0]


@pytest.mark.parametrize("kw, key", [
    (dict(deviator_positions=(1.0, 1.0, 3.0)), "deviators.positions"),       # overlapping deviators
    (dict(deviator_positions=(0.0, 2.0, 3.0)), "deviators.positions"),       # at the rod end
    (dict(deviator_positions=(1.0, 2.0, 4.5)), "deviators.positions"),       # beyond the rod
    (dict(deviator_lengths=(0.3, -0.4, 0.3)), "deviators.lengths"),
    # non-finite numbers from a library caller (the spec layer rejects them): NaN passes every comparison
    (dict(deviator_positions=(1.0, float("nan"), 3.0), perpendicular=False, cable_forces=(8000.0, 7000.0)),
     "deviators.positions"),
    (dict(deviator_positions=(1.0, 2.0, float("inf"))), "deviators.positions"),
    (dict(deviator_lengths=(0.3, float("nan"), 0.3)), "deviators.lengths"),
    (dict(deviator_lengths=(0.3, 0.4, float("nan")), perpendicular=False, cable_forces=(8000.0, 7000.0)),
     "deviators.lengths"),
    (dict(deviator_positions=(0.9, 2.0, 3.0)), "deviators"),                  # asymmetric + perpendicular
    (dict(cable_forces=(-1.0, 1.0)), "activation.cable_forces"),             # a cable cannot push
    (dict(rise_to_span=0.7), "activation.rise_to_span"),
])
def test_bad_input_names_the_cause(kw, key):
    with pytest.raises(DesignError) as e:
        build_tied_arch(base(**kw))
    assert e.value.key == key
    r = analyse_tied_arch(base(**kw))
    assert r.status == STATUS_INFEASIBLE and not r.success and key in r.message


def test_given_forces_without_targets():
    r = analyse_tied_arch(base(perpendicular=False, cable_forces=(8000.0, 7000.0)))
    assert r.success
    assert np.allclose(r.activation.cable_forces, [8000, 7000, 7000, 8000])
    assert np.max(np.abs(r.activation.deviator_cosines)) > 1e-4  # not perpendicular in general


def test_lock_and_load_cases_equilibrium():
    """Reactions balance the applied loads; the locked cables start at the activation forces."""
    cases = eurocode_cases(4.0) + [LoadCaseDef("point", "sls", "point", point_loads=(PointLoad(1000.0, 1.0),))]
    r = analyse_tied_arch(base(), cases)
    assert r.success, r.message
    for name, st in r.cases.items():
        total = st.reactions.sum(axis=1)[:3] + st.load_total[:3]
        assert np.allclose(total, 0.0, atol=1e-6 * np.abs(st.load_total).max()), name
    sym = r.deflections["sls_symmetric"]
    assert sym["midspan"] > 0 and sym["quarter_left"] == pytest.approx(sym["quarter_right"], rel=1e-6)
    half = r.deflections["sls_half_span"]
    assert half["quarter_left"] > half["quarter_right"]
    # the locked model reproduces the activation state with zero load
    zero = analyse_tied_arch(base(), [LoadCaseDef("zero", line_loads=(LineLoad(0.0, 0.0, 4.0),))])
    assert np.allclose(zero.cases["zero"].cable_forces, zero.activation.cable_forces, rtol=1e-7)


def test_slack_cable_reported():
    """A large upward load unloads the cables: they go slack (zero force) rather than push."""
    case = LoadCaseDef("uplift", "other", line_loads=(LineLoad(-30000.0, 0.0, 4.0),))
    r = analyse_tied_arch(base(), [case])
    assert r.success, r.message
    st = r.cases["uplift"]
    assert np.all(st.cable_forces == 0.0) and np.all(st.cable_slack)


def test_rigid_deviators():
    r = analyse_tied_arch(base(deviator_joint="rigid"), eurocode_cases(4.0)[:1])
    assert r.success, r.message
    assert np.max(np.abs(r.activation.deviator_cosines)) < 1e-7


def test_rigid_and_pinned_deviators_carry_the_same_activation_force():
    """With perpendicular deviators the rod exerts no moment on a rigid deviator at activation, so the
    strut force is that of the pinned strut."""
    pinned = analyse_tied_arch(base())
    rigid = analyse_tied_arch(base(deviator_joint="rigid"))
    assert np.all(pinned.activation.deviator_forces < 0)  # struts in compression
    assert np.allclose(rigid.activation.deviator_forces, pinned.activation.deviator_forces, rtol=1e-3)


def test_removing_a_cable_between_stages():
    """A stage may remove members: the removed cable's force is released gradually; it carries nothing
    afterwards and the rest is in equilibrium (each tip next to the cut still forms a triangle with its
    deviator, its other cable and the rod)."""
    case = LoadCaseDef("inner_cut", "other", line_loads=(LineLoad(0.0, 0.0, 4.0),), removed_cables=(1,))
    r = analyse_tied_arch(base(), [case])
    assert r.success, r.message
    st = r.cases["inner_cut"]
    assert st.cable_forces[1] == 0.0 and st.cable_slack[1]
    assert np.allclose(st.reactions.sum(axis=1)[:3], 0.0, atol=1e-6 * 8000)
    bad = analyse_tied_arch(base(), [LoadCaseDef("x", removed_cables=(9,))])
    assert bad.status == STATUS_INFEASIBLE and "removed cable" in bad.message


def test_supports_on_any_node():
    """Supports may sit on any node (here under the quarter deviators, and mirrored): the self-stress
    state is unchanged (a statically determinate support set carries no self-stress)."""
    ref = analyse_tied_arch(base())
    for sup in ((("pin", 1.0), ("roller", 3.0)), (("roller", 0.0), ("pin", 4.0))):
        moved = analyse_tied_arch(base(supports=sup))
        assert moved.success, moved.message
        assert moved.cable_force_ratio == pytest.approx(ref.cable_force_ratio, rel=1e-6)
        assert moved.span == pytest.approx(ref.span, rel=1e-6)
        assert np.max(np.abs(moved.activation.reactions[:3])) < 1e-6 * 8000
    tip = analyse_tied_arch(base(supports=(("pin", "tip:1"), ("roller", 4.0))), eurocode_cases(4.0)[:1])
    assert tip.status in (0, 3)  # accepted input (activating on a tip support may find another equilibrium)
    bad = analyse_tied_arch(base(supports=(("roller", 0.0), ("roller", 4.0))))
    assert bad.status == STATUS_INFEASIBLE and "pin" in bad.message


def test_failed_load_case_reports_the_load_reached():
    from bendact_cli.design.loads import nodal_loads
    from bendact_cli.design.tied_arch import NewtonOptions, activate, analyse_load_case

    am = build_tied_arch(base())
    state, locked, fam, its, steps = activate(am)
    loads = nodal_loads(LoadCaseDef("big", line_loads=(LineLoad(1e5, 0.0, 2.0),)), locked.rod_nodes, locked.rod_s,
                        locked.model.n_nodes)
    st, msg, its, steps, lf = analyse_load_case(locked, loads, "big", NewtonOptions(max_iterations=4, min_step=0.2))
    assert st is None and "big" in msg and "reached" in msg
    assert 0.0 <= lf < 1.0


@pytest.mark.parametrize("n", [1, 2, 4, 5])
def test_n_deviators_perpendicular_and_symmetric_mesh(n):
    """Any number of deviators: the mesh of a symmetric layout is symmetric, and every deviator (not only
    the mirror-pair average that is constrained) ends perpendicular to the rod, for given T0 and for a
    rise-to-span target."""
    s = tuple(np.linspace(0.0, 4.0, n + 2)[1:-1])
    h = tuple(0.3 + 0.1 * np.sin(np.pi * np.asarray(s) / 4.0))
    am = build_tied_arch(base(deviator_positions=s, deviator_lengths=h, cable_forces=(8000.0,) * ((n + 2) // 2)))
    assert np.allclose(am.rod_s, 4.0 - am.rod_s[::-1], atol=1e-12)
    for target in (None, 0.08):
        r = analyse_tied_arch(base(deviator_positions=s, deviator_lengths=h, cable_forces=(8000.0,) * ((n + 2) // 2),
                                   rise_to_span=target))
        assert r.success, r.message
        assert np.max(np.abs(r.activation.deviator_cosines)) < 1e-7
        if target:
            assert r.rise_to_span == pytest.approx(target, abs=1e-9)


def test_asymmetric_layout_with_per_cable_unknowns():
    """An asymmetric layout: with one force per cable as unknown, every deviator is made perpendicular
    (n constraints, cables 1..n unknown) and a rise-to-span target frees T0 too."""
    kw = dict(deviator_positions=(0.9, 2.0, 3.2), deviator_lengths=(0.3, 0.4, 0.25), cable_forces=(8000.0,) * 4)
    for target in (None, 0.07):
        r = analyse_tied_arch(base(rise_to_span=target, **kw), eurocode_cases(4.0)[:1])
        assert r.success, r.message
        assert np.max(np.abs(r.activation.deviator_cosines)) < 1e-7
        assert r.family_forces.size == 4
        if target is None:
            assert r.family_forces[0] == 8000.0
        else:
            assert r.rise_to_span == pytest.approx(target, abs=1e-9)


def test_rise_to_span_continuation_stays_on_one_branch():
    """f/a grows monotonically with T0 along the branch of Table 24; a large target reached in one jump
    once landed on another equilibrium (T0 = 314 kN for f/a = 0.3): the continuation on f/a is stepped
    and checks the force predictions."""
    forces = []
    for target in (0.25, 0.3, 0.35):
        r = analyse_tied_arch(base(EA=3.06e7, rise_to_span=target, cable_forces=(0.0, 0.0)))
        assert r.success, r.message
        forces.append(r.cable_force_outer)
    assert forces[0] < forces[1] < forces[2] < 2 * forces[0]


@pytest.mark.parametrize("sup", [(("pin", 0.0),), (("pin", 0.0), ("roller", 0.0)), (("pin", 1.0), ("roller", "tip:0"))])
def test_support_mechanism_is_bad_input(sup):
    r = analyse_tied_arch(base(supports=sup))
    assert r.status == STATUS_INFEASIBLE and "mechanism" in r.message


# members added between stages (thesis ch. 7: struts / bracing cables inserted after activation)
ADDED = (AddedMember("tip:0", 2.0, 8.6e6, "cable", "diagonal"), AddedMember(1.0, 3.0, 1.0e7, "strut", "tie"))
ACTIVATED_STATE_TOL = 1e-10  # of the rod length: inserting stress-free members must not move the state


def test_inserting_members_leaves_the_activated_state_unchanged():
    """Added members are stress-free in the activated geometry: the activation is the one without them
    (their end nodes are mesh nodes already), and a load case without loads stays there with zero force."""
    empty = [LoadCaseDef("inserted")]
    without = analyse_tied_arch(base(), empty)
    added = analyse_tied_arch(base(added_members=ADDED), empty)
    assert without.success and added.success, added.message
    L = 4.0
    assert np.max(np.abs(added.activation.x - without.activation.x)) < ACTIVATED_STATE_TOL * L
    st = added.cases["inserted"]
    assert np.max(np.abs(st.x - added.activation.x)) < ACTIVATED_STATE_TOL * L
    assert np.all(np.abs(st.added_forces) < 1e-9 * 8000.0) and st.added_forces.shape == (2,)
    assert np.allclose(st.cable_forces, added.activation.cable_forces, rtol=1e-10)
    assert added.arch.added_strut_ids.tolist() == [1] and added.arch.added_cable_ids.tolist() == [0]


def test_added_members_carry_load_and_stiffen_the_arch():
    """An asymmetric point load after activation: the diagonal cable (tip 0 -> midspan) is stretched, the
    tie between the quarter points takes a force, and the largest station deflection drops."""
    case = [LoadCaseDef("point_q", "other", point_loads=(PointLoad(2000.0, 1.0),))]
    without = analyse_tied_arch(base(), case)
    added = analyse_tied_arch(base(added_members=ADDED), case)
    assert without.success and added.success, added.message
    st = added.cases["point_q"]
    assert st.added_forces[0] > 100.0 and not st.added_slack[0]  # the bracing cable is taut
    assert abs(st.added_forces[1]) > 10.0
    w0 = max(abs(v) for v in without.deflections["point_q"].values())
    w1 = max(abs(v) for v in added.deflections["point_q"].values())
    assert w1 < 0.7 * w0
    assert np.allclose(st.reactions.sum(axis=1)[:2], [0.0, 2000.0], atol=1e-6 * 8000)


@pytest.mark.parametrize("member, key", [
    (AddedMember("tip:3", 2.0, 1e7), "added_members[0].start"),       # only tips 0..2
    (AddedMember(1.0, "support:2", 1e7), "added_members[0].end"),     # only supports 0..1
    (AddedMember(1.0, "node:4", 1e7), "added_members[0].end"),
    (AddedMember(1.0, 5.0, 1e7), "added_members[0].end"),             # beyond the rod
    (AddedMember(1.0, 3.0, -1.0), "added_members[0].EA"),
    (AddedMember(1.0, 3.0, 1e7, "rope"), "added_members[0].kind"),
])
def test_bad_added_member_names_the_key(member, key):
    with pytest.raises(DesignError) as e:
        build_tied_arch(base(added_members=(member,)))
    assert e.value.key == key


# ---------------------------------------------------------------------------------------------- peak section forces
# The checks read the rod's section forces at both ends of every element (recovered from the element end
# forces) as well as at the Gauss points: the moment peaks at the deviator nodes, between Gauss points.
TOL_PEAK_MESH = 0.01       # issue #9: the default mesh keeps the peak within 1 % of the mesh-converged value
TOL_PEAK_CLOSED = 5e-4     # FE vs a closed form on the same structure (measured 6e-5: discretisation of the shape)


def _simple_beam(n_el, load_at, P=1.0, L=2.0, EI=1e4):
    """Pin-roller beam on the x axis (frames a1 = e_x, a3 = e_z: in-plane bending about a3), a point load
    P [N] downward at the node nearest to ``load_at`` [m], solved by the core's Newton. Returns
    (model, solver result, load node, its x)."""
    from bendact_cli.mechanics.elements.beam_gem import BeamGEM
    from bendact_cli.mechanics.model import BeamSection, ModelBuilder
    from bendact_cli.mechanics.solvers.newton import solve_newton

    x = np.vstack([np.linspace(0.0, L, n_el + 1), np.zeros(n_el + 1), np.zeros(n_el + 1)])
    F = np.repeat(np.eye(3)[:, :, None], n_el + 1, axis=2)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    sec = BeamSection(EA=1e9, GA2=1e9, GA3=1e9, GJ=EI, EI2=EI, EI3=EI)
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]), sec, x, F, name="rod"))
    b.hold(int(idx[0]), ["ux", "uy"])
    b.hold(int(idx[-1]), ["uy"])
    k = int(np.argmin(np.abs(x[0] - load_at)))
    b.add_load(int(idx[k]), force=(0.0, -P, 0.0))
    model = b.build().planar()
    res = solve_newton(model, load_steps=1)
    assert res.success, res.message
    return model, res, k, float(x[0, k])


@pytest.mark.parametrize("n_el, load_at", [(4, 1.0), (10, 1.0), (10, 0.6), (7, 0.571428)])
def test_end_section_forces_of_a_simple_beam_match_the_closed_form(n_el, load_at):
    """Closed form: a pin-roller beam under a point load P at a has M(x) = P x (L - a) / L left of the load,
    peak P a b / L under it, V = P b / L then -P a / L. The element end values give it exactly at every node
    (statics), while the Gauss points read it half an element away (P a b / L (1 - h / (2 a)) at best)."""
    from bendact_cli.design.tied_arch import _element_end_section_forces

    P, L = 1.0, 2.0
    model, res, k, a = _simple_beam(n_el, load_at, P, L)
    beam = model.groups[0]
    N_e, V_e, M_e = _element_end_section_forces(beam, res.x, res.frames)
    xs = np.linspace(0.0, L, n_el + 1)
    exact = np.where(xs <= a, P * xs * (L - a) / L, P * a * (L - xs) / L)
    peak = P * a * (L - a) / L
    assert np.max(np.abs(M_e)) == pytest.approx(peak, rel=1e-6)
    assert np.allclose(np.abs(M_e[0]), exact[:-1], atol=1e-6 * peak)
    assert np.allclose(np.abs(M_e[1]), exact[1:], atol=1e-6 * peak)
    # shear: constant in each element, P b / L left of the load, P a / L right of it (signs per convention)
    assert np.allclose(np.abs(V_e[:, :k]), P * (L - a) / L, rtol=1e-6)
    assert np.allclose(np.abs(V_e[:, k:]), P * a / L, rtol=1e-6)
    assert np.max(np.abs(N_e)) < 1e-4 * P  # only V x (section rotation ~ 3e-5 rad)
    gauss = beam.section_resultants(res.x[:, beam.nodes[0]], res.x[:, beam.nodes[1]],
                                    res.frames[:, :, beam.nodes[0]], res.frames[:, :, beam.nodes[1]])["moment"][2]
    assert np.max(np.abs(gauss)) < peak * (1 - 0.4 / n_el)  # the Gauss points miss the peak


def _chs_for(EI, E=30e9):
    from bendact_cli.mechanics import sections as sec

    R = (EI / E / (np.pi / 4 * (1 - 0.9**4))) ** 0.25
    return sec.chs(2 * R, t=0.1 * R)


def _family_arch(L, n, joint="pinned", fa=0.08, T0=None, mesh=8):
    """A tied arch of the verification family: n equally spaced deviators, lengths 0.1 L (1 - (2 s/L - 1)^2)
    (Table 24's 0.3 / 0.4 / 0.3 m for n = 3, scaled), a GFRP CHS t = 0.1 R with EI = 23.72 kN m^2 (L / 4 m)^3,
    G = 3 GPa, steel rope d = 10 mm x L / 4 m; T0 given (Table 24 rows) or solved for f/a; deviators
    perpendicular."""
    from bendact_cli.mechanics import sections as sec

    E = 30e9
    s = _chs_for(23.72e3 * (L / 4.0) ** 3, E)
    rope = sec.WireRope(d=0.01 * L / 4.0)
    sd = np.arange(1, n + 1) * L / (n + 1)
    h = np.array([0.3, 0.4, 0.3]) * L / 4.0 if n == 3 else 0.1 * L * (1 - (2 * sd / L - 1) ** 2)
    p = TiedArchParams(L, E * s.I, E * s.A, 3e9 * s.A_shear, tuple(sd), tuple(h), cable_EA=rope.EA,
                       cable_breaking_force=rope.breaking_force, cable_forces=(T0 or 1e3,) * ((n + 2) // 2),
                       rise_to_span=None if T0 else fa, elements_per_segment=mesh, deviator_joint=joint)
    return p, s


def _peaks(p, s, fu=500e6):
    """{check name: value} of the rod checks (activation, ULS symmetric and half span) and the peak |M| per
    state, via run_checks (what verify reports)."""
    from dataclasses import replace

    from bendact_cli.design.checks import run_checks

    both = ("symmetric", "half_span")
    cases = eurocode_cases(p.rod_length, sls_patterns=both, uls_patterns=both)
    r = analyse_tied_arch(p, cases)
    assert r.success, r.message
    checks = run_checks(r, rod_A=s.A, rod_W=s.W, rod_E=30e9, rod_fu=fu, cable_breaking_force=p.cable_breaking_force)
    out = {c.name: c.value for c in checks if c.name.startswith("rod_")}
    for st in [r.activation] + list(r.cases.values()):
        out[f"M_peak:{st.name}"] = float(np.max(np.abs(st.M_ends)))
    return out, r


FAMILY = [  # Table 24 rows 1, 3, 6 (T0 given), other spans, 3-7 deviators, pinned and rigid joints
    dict(L=4.0, n=3, T0=2475.0), dict(L=4.0, n=3, T0=11678.0), dict(L=4.0, n=3, T0=23629.0),
    dict(L=4.0, n=3, T0=2475.0, joint="rigid"), dict(L=6.0, n=5), dict(L=6.0, n=5, joint="rigid"),
    pytest.param(dict(L=10.0, n=7, fa=0.05), marks=pytest.mark.slow),
    pytest.param(dict(L=10.0, n=3, fa=0.1, joint="rigid"), marks=pytest.mark.slow),
    pytest.param(dict(L=8.0, n=4, fa=0.06), marks=pytest.mark.slow),
    pytest.param(dict(L=5.0, n=6, fa=0.12, joint="rigid"), marks=pytest.mark.slow),
]


@pytest.mark.parametrize("arch", FAMILY, ids=lambda a: "L{L:g}_n{n}_{j}_{t}".format(
    L=a["L"], n=a["n"], j=a.get("joint", "pinned"), t=f"T0={a['T0']:g}" if "T0" in a else f"fa={a.get('fa', 0.08):g}"))
def test_default_mesh_peak_within_1pc_of_mesh_converged(arch):
    """The rod checks (activation, ULS symmetric and half span) and the peak moments of every state at the
    default mesh (8 elements per deviator spacing) are within 1 % of the mesh-converged value, Richardson-
    extrapolated from 16 and 32 elements per spacing (the end values converge like h^2 until ~0.01 %, where
    the shape's own mesh dependence takes over; 16 and 32 agree to < 0.03 %). Measured: <= 0.43 %
    over this family (Table 24 row 1 ULS); the Gauss-point maxima the checks used before were up to 7.6 % low."""
    vals = {m: _peaks(*_family_arch(mesh=m, **arch))[0] for m in (8, 16, 32)}
    assert vals[8].keys() == vals[32].keys()
    for key in vals[8]:
        converged = vals[32][key] + (vals[32][key] - vals[16][key]) / 3.0
        # the reference is mesh-converged: the two fine meshes agree to well within the tolerance
        assert abs(vals[16][key] - vals[32][key]) < 0.25 * TOL_PEAK_MESH * converged, key
        assert vals[8][key] == pytest.approx(converged, rel=TOL_PEAK_MESH), key


def test_table24_row1_uls_check_uses_the_peak():
    """Issue #9: at the default mesh the Table 24 row 1 ULS rod check read the Gauss points and was 5.7 %
    optimistic. Now it reports the peak: the largest N/Nu + M/Mu over the element end values, found at the
    midspan deviator, and larger than every Gauss-point value."""
    p, s = _family_arch(4.0, 3, T0=2475.0)
    vals, r = _peaks(p, s)
    st = r.cases["uls_symmetric"]
    gauss = np.max(np.abs(st.N) / (500e6 * s.A) + np.abs(st.M) / (500e6 * s.W))
    ends = np.max(np.abs(st.N_ends) / (500e6 * s.A) + np.abs(st.M_ends) / (500e6 * s.W))
    assert vals["rod_uls:uls_symmetric"] == pytest.approx(ends, rel=1e-12)
    assert ends > 1.05 * gauss
    k = np.unravel_index(np.argmax(np.abs(st.M_ends)), st.M_ends.shape)
    assert st.node_s[k[1] + k[0]] == pytest.approx(2.0)  # the midspan deviator


def test_pinned_deviator_nodes_carry_no_moment_jump_rigid_ones_do():
    """At a node without an external couple the two elements' end moments agree (nodal moment balance);
    a rigid deviator joint brings the deviator's moment into the rod, a jump at the deviator node."""
    for joint in ("pinned", "rigid"):
        p, _ = _family_arch(4.0, 3, joint=joint, T0=11678.0)
        r = analyse_tied_arch(p, eurocode_cases(4.0))
        assert r.success, r.message
        st = r.cases["sls_half_span"]
        jump = np.abs(st.M_ends[1, :-1] - st.M_ends[0, 1:])
        at_dev = np.isin(st.node_s[1:-1], p.deviator_positions)
        scale = np.max(np.abs(st.M_ends))
        assert np.max(jump[~at_dev]) < 1e-8 * scale
        assert (np.max(jump[at_dev]) < 1e-8 * scale) == (joint == "pinned")


def test_deviator_node_moments_match_the_archgen_statics():
    """Closed form on an activated archgen shape (Table 13 design, n = 5, EI = 1/pi^2, T0 = 1): cutting the
    self-stressed arch through rod section i and cable i, the rod moment is M = T_i x (distance of the rod
    point to the cable line); at the deviator joints with the design's geometry. The FE element end moments
    at the deviator nodes (default mesh, stiff EA, GA as the inextensible elastica) agree to 5e-4; the
    Gauss points, half an element away, are several times further off."""
    from bendact_cli.design import archgen as ag

    d = np.radians
    pa = ag.ArchParameters(phi=d([-15, -7.5, -7.5, -15]), alpha=[-1.0471976, -1.3962634, -1.6580628, -1.8325957],
                           theta_prev=d([30, 10, -5, -15]), k0=np.sin(d(20)), EI=np.full(5, 1 / np.pi**2), T0=1.0)
    des = ag.generate_arch(pa)
    assert des.success
    sm = des.samples
    p = TiedArchParams(des.rod_length, 1 / np.pi**2, 1e5, 1e5, tuple(np.cumsum(des.section_length)[:-1]),
                       tuple(des.deviator_length), cable_EA=1e5, cable_forces=tuple(des.T), perpendicular=False,
                       initial_shape=(sm["s"], sm["x"], sm["y"], sm["theta"], des.cable_nodes[:, 1:-1]))
    r = analyse_tied_arch(p)
    assert r.success, r.message
    st, am = r.activation, r.arch
    rod, cab = np.asarray(des.rod_nodes), np.asarray(des.cable_nodes)
    errors, errors_gauss = [], []
    for k in range(1, p.n_deviators + 1):          # joint k: end of section k-1
        a, b = cab[:, k - 1], cab[:, k]
        e = (b - a) / np.linalg.norm(b - a)
        rel = rod[:, k] - a
        M_closed = des.T[k - 1] * abs(rel[0] * e[1] - rel[1] * e[0])
        node = int(np.flatnonzero(np.isclose(st.node_s, p.deviator_positions[k - 1]))[0])
        M_fe = (st.M_ends[1, node - 1], st.M_ends[0, node])
        assert abs(M_fe[0]) == pytest.approx(M_closed, rel=TOL_PEAK_CLOSED)
        assert abs(M_fe[1]) == pytest.approx(M_closed, rel=TOL_PEAK_CLOSED)
        errors.append(abs(abs(M_fe[0]) / M_closed - 1))
        errors_gauss.append(max(abs(abs(st.M[node - 1]) / M_closed - 1), abs(abs(st.M[node]) / M_closed - 1)))
    print(f"deviator-node moments vs statics: element ends {max(errors):.1e}, Gauss points {max(errors_gauss):.1e}")
    assert max(errors_gauss) > 5 * max(errors)  # the Gauss points read the moment half an element away


def test_engine_runs_blas_on_one_thread_and_restores_the_callers_setting(monkeypatch):
    """Issue #9: the library must be fast when called plainly: inside analyse_tied_arch the BLAS libraries run
    one thread (small dense solves; threads only cost, see benchmarks/bench_verify.py), and the caller's
    setting (here 2 threads) is back afterwards."""
    from threadpoolctl import threadpool_info, threadpool_limits

    from bendact_cli.mechanics.model import Model

    def blas_threads():
        return max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas")

    seen = []
    internal = Model.internal_forces

    def spy(self, *args, **kwargs):
        seen.append(blas_threads())
        return internal(self, *args, **kwargs)

    monkeypatch.setattr(Model, "internal_forces", spy)
    with threadpool_limits(2, user_api="blas"):
        before = blas_threads()
        r = analyse_tied_arch(base(), eurocode_cases(4.0)[:1])
        after = blas_threads()
    assert r.success, r.message
    assert seen and max(seen) == 1
    assert before == after == 2


def test_a_load_case_named_like_a_stage_is_bad_input():
    """The load cases are stages next to "activation", "rise_to_span" and "erected": a case of one of those
    names is refused naming it (status 2), not mixed up with the activation."""
    for name in ("activation", "erected"):
        r = analyse_tied_arch(base(), [LoadCaseDef(name, line_loads=(LineLoad(500.0, 0.0, 4.0),))])
        assert r.status == STATUS_INFEASIBLE and f"load_cases.{name}" in r.message


def test_stage_functions_on_their_own_give_the_analysis_results():
    """activate -> insert_members -> analyse_load_case (each its own run of the engine) give the states of
    analyse_tied_arch (one run of all stages): with added members and a load case that removes a cable."""
    from bendact_cli.design.loads import nodal_loads
    from bendact_cli.design.tied_arch import activate, analyse_load_case, insert_members

    p = base(added_members=ADDED)
    cases = [eurocode_cases(4.0)[0], LoadCaseDef("cut", line_loads=(LineLoad(400.0, 0.0, 4.0),), removed_cables=(1,))]
    r = analyse_tied_arch(p, cases)
    assert r.success, r.message
    state, locked, fam, its, steps = activate(build_tied_arch(p))
    assert np.array_equal(fam, r.family_forces) and np.abs(state.x - r.activation.x).max() == 0.0
    erected = insert_members(locked)
    assert erected.added_strut_ids.tolist() == [1] and erected.added_cable_ids.tolist() == [0]
    for case in cases:
        loads = nodal_loads(case, erected.rod_nodes, erected.rod_s, erected.model.n_nodes)
        st, msg, _, _, lf = analyse_load_case(erected, loads, case.name, removed_cables=case.removed_cables)
        ref = r.cases[case.name]
        assert st is not None and lf == 1.0, msg
        assert np.abs(st.x - ref.x).max() < 1e-12 * 4.0
        assert np.allclose(st.cable_forces, ref.cable_forces, rtol=0, atol=1e-9 * 8000)
        assert np.allclose(st.added_forces, ref.added_forces, rtol=0, atol=1e-9 * 8000)
    assert r.cases["cut"].cable_slack[1] and r.cases["cut"].cable_forces[1] == 0.0
