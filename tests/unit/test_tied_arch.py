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
