"""Unit tests of the cheaper per-stage set-up (issue 14 goals 2 and 4, session 7 wave 2, helper ch6setup):
the characteristic length kept per initial geometry, the Structure's compiled-members data, the per-group
assembled nodal stiffness, the trusted member replacement of run_stages and the fast paths of the stage
checks. Each gives what the long way gives, a changed input is not served from a cache, and bad input is
still refused with the key named."""

import sys
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.design.loads import eurocode_cases
from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch
from bendact_cli.errors import DesignError
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.stages import Jack, Stage, Unknown, _elements, _with_same_nodes, run_stages
from bendact_cli.mechanics.structure import Member, StructureBuilder

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_stage_reuse import _jacked_rod  # noqa: E402  (the same jacked rod as the sharing tests)


def _mean_chord(model):
    """The mean element chord of the model's initial geometry, computed here (the long way)."""
    L = [np.linalg.norm(model.positions[:, g.nodes[1]] - model.positions[:, g.nodes[0]], axis=0)
         for g in model.groups if g.nodes.shape[1]]
    return float(np.mean(np.concatenate(L)))


# ---------------------------------------------------------------- characteristic length per geometry
@pytest.mark.parametrize("n_el", [4, 12, 30])
def test_characteristic_length_is_kept_per_geometry_and_recomputed_for_another(n_el):
    s, _ = _jacked_rod(n_el)
    m1 = s.model()
    lc1 = m1.characteristic_length()
    assert lc1 == pytest.approx(_mean_chord(m1), rel=1e-14)
    # the same groups and geometry (another load case from the same state): the kept value, the same bits
    m2 = s.with_loads(np.ones((6, s.n_nodes))).model(check=False)
    assert "lc" not in m2._cache
    assert m2.characteristic_length() == lc1 == m2._chord_mean()
    # the same groups in another geometry: computed for it, not the kept one
    x = s.positions.copy()
    x[0] *= 1.5
    m3 = s.with_state(x, s.frames).model(check=False)
    assert m3._cache.get("lc_of") is m1._cache["lc_of"]    # (shared between the Models of the groups)
    assert m3.characteristic_length() == m3._chord_mean() == pytest.approx(_mean_chord(m3), rel=1e-14)
    assert m3.characteristic_length() != lc1
    # a geometry changed in place after it was kept: its bytes are the key, so it is computed afresh
    y = s.positions.copy()
    m4 = s.with_state(y, s.frames).model(check=False)
    assert m4.characteristic_length() == lc1
    y *= 2.0     # (the whole geometry scaled: every chord doubles)
    m5 = s.with_state(y, s.frames).model(check=False)
    assert m5.characteristic_length() == m5._chord_mean() == pytest.approx(2.0 * lc1, rel=1e-12)


def test_characteristic_length_of_other_groups_is_not_shared():
    s, _ = _jacked_rod(8)
    lc = s.model().characteristic_length()
    # a member removed: other groups, the same positions -> computed from the groups left
    s2 = s.without_member("post")
    m2 = s2.model(check=False)
    assert "lc_of" not in m2._cache or m2._cache["lc_of"] is not s.model(check=False)._cache["lc_of"]
    assert m2.characteristic_length() == pytest.approx(_mean_chord(m2), rel=1e-14) != lc


# ---------------------------------------------------------------- Structure.model's kept member data
def test_structure_model_follows_member_changes():
    s, rod = _jacked_rod(6)
    tip = s.n_nodes - 1
    m1 = s.model()
    assert not m1.fixed[:, tip].all()
    again = s.with_loads(np.zeros((6, s.n_nodes))).model(check=False)   # a copy with the same members
    assert again.groups is m1.groups or again.groups == m1.groups
    # the post and the ties removed: the tip is attached to nothing and is held where it is
    s2 = s.without_member("post").without_member("ties")
    m2 = s2.model()
    assert m2.fixed[:, tip].all() and len(m2.groups) == 1
    # a member replaced by one of other nodes: the Model has the new group
    c = s.member("ties").group
    new = Cable.activated(np.array([[rod[0]], [rod[-1]]]), 5e6, 10.0, name="ties")
    s3 = s.with_member(Member("ties", "cable", new))
    m3 = s3.model()
    assert m3.groups[-1] is new and m3.groups[-1] is not c
    assert m3.fixed[:, tip].all() is np.False_ or not m3.fixed[:3, tip].all()   # still on the post
    # extra groups appended
    m4 = s.model(extra_groups=(new,))
    assert m4.groups[:-1] == m1.groups and m4.groups[-1] is new


# ---------------------------------------------------------------- assembled nodal stiffness per group
def test_nodal_stiffness_kept_per_group_equals_the_scatter_and_follows_new_groups():
    s, rod = _jacked_rod(10)
    m1 = s.model()

    def long_way(model):
        n = model.n_nodes
        total = np.zeros(6 * n)
        for g, idx in model._active():
            total += np.bincount(idx.ravel(), weights=np.asarray(g.nodal_stiffness(), float).ravel(),
                                 minlength=6 * n)
        return total.reshape(6, n)

    k1 = m1.nodal_stiffness()
    np.testing.assert_array_equal(k1, long_way(m1))
    np.testing.assert_array_equal(s.model(check=False).nodal_stiffness(), k1)   # served: the same bits
    # a stiffer cable group (locked, length mode): the new group's estimates, not the kept ones
    locked = s.member("ties").group.lock(s.positions[:, s.member("ties").nodes[0]],
                                          s.positions[:, s.member("ties").nodes[1]])
    s2 = s.with_member(Member("ties", "cable", locked))
    k2 = s2.model().nodal_stiffness()
    np.testing.assert_array_equal(k2, long_way(s2.model()))
    assert not np.array_equal(k2, k1)
    # another node count (a node added): the kept sums of the old count are not used
    b = StructureBuilder()
    xs = np.linspace(0.0, 3.0, 11)
    r = b.add_nodes(np.vstack([xs, np.zeros(11), np.zeros(11)]))
    b.add_nodes(np.array([9.0, 9.0, 0.0]))
    b.add_member(s.member("rod"))
    b.hold(r[0], "all")
    s3 = b.build()
    m3 = s3.model()
    k3 = m3.nodal_stiffness()
    assert k3.shape == (6, s3.n_nodes)
    np.testing.assert_array_equal(k3, long_way(m3))


# ---------------------------------------------------------------- trusted member replacement, checks
def test_member_replacement_on_other_nodes_is_checked():
    s, rod = _jacked_rod(6)
    g = s.member("ties").group
    same = Cable.activated(g.nodes, g.EA, 5.0, name="ties")
    # another node array object with the same numbers: the checked path, the same structure
    out = _with_same_nodes(s, Member("ties", "cable", same))
    assert out.member("ties").group is same and out.names() == s.names()
    bad = Cable.activated(np.array([[0], [s.n_nodes + 3]]), 5e6, 5.0, name="ties")
    with pytest.raises(DesignError, match="does not exist"):
        _with_same_nodes(s, Member("ties", "cable", bad))
    # the same node array: replaced in place of the old member, in its position
    import copy
    twin = copy.copy(g)
    out = _with_same_nodes(s, Member("ties", "cable", twin))
    assert out.names() == s.names() and out.member("ties").group is twin


def test_element_index_fast_path_checks_bounds_like_the_general_one():
    s, _ = _jacked_rod(6)
    mb = s.member("ties")
    ok = np.flatnonzero(np.array([True, False]))
    assert _elements(mb, ok, "here") is ok
    for bad in (np.array([2], dtype=np.intp), np.array([-1], dtype=np.intp), [0, 5], np.array([7])):
        with pytest.raises(DesignError, match="out of range") as exc:
            _elements(mb, bad, "stages[0].jack[0]")
        assert exc.value.key == "stages[0].jack[0]"
    np.testing.assert_array_equal(_elements(mb, None, "x"), [0, 1])
    np.testing.assert_array_equal(_elements(mb, 1, "x"), [1])


@pytest.mark.parametrize("force", [-1.0, np.float64(-2.0), np.array([-1.0, 3.0])])
def test_a_negative_jack_force_is_refused(force):
    s, _ = _jacked_rod(6)
    with pytest.raises(DesignError, match="cannot push") as exc:
        run_stages(s, [Stage("a", jack=(Jack("ties", force),))])
    assert exc.value.key == "stages[0].jack[0].force"


@pytest.mark.parametrize("weights", [1.0, 2, np.float64(0.5), np.array([1.0, 1.0])])
def test_unknown_weights_scalar_or_array_give_the_same_path(weights):
    """A scalar weight and its (k,) array give the same stage, bit for bit (the fast path's array)."""
    s, rod = _jacked_rod(8)
    from bendact_cli.mechanics.stages import Target
    from bendact_cli.mechanics.solvers.bordered import RiseToSpan

    def run(w):
        tgt = Target(RiseToSpan(int(rod[0]), int(rod[-1]), int(rod[len(rod) // 2])), 0.02)
        return run_stages(s, [Stage("a", jack=(Jack("ties", 100.0),), targets=(tgt,),
                                    unknowns=(Unknown("ties", "force", weights=w),))])

    w_arr = np.broadcast_to(np.asarray(weights, float), (2,)).copy()
    r1, r2 = run(weights), run(w_arr)
    assert r1.success and r2.success
    np.testing.assert_array_equal(r1.final.x, r2.final.x)
    np.testing.assert_array_equal(r1.final.unknowns, r2.final.unknowns)
    assert r1.final.iterations == r2.final.iterations


def test_cable_checks_still_name_the_element():
    nodes = np.array([[0, 1, 2], [1, 2, 3]])
    with pytest.raises(DesignError, match="exactly one") as exc:
        Cable(nodes, 1e6, np.array([1.0, np.nan, 2.0]), np.array([np.nan, np.nan, 1.0]))
    assert exc.value.key == "cables[1]"
    with pytest.raises(DesignError, match="cannot push") as exc:
        Cable(nodes, 1e6, np.array([1.0, -3.0, np.nan]), np.array([np.nan, np.nan, 1.0]))
    assert exc.value.key == "cables[1]"
    with pytest.raises(DesignError, match="positive"):
        Cable(nodes, 1e6, np.array([1.0, 2.0, np.nan]), np.array([np.nan, np.nan, 0.0]))
    with pytest.raises(DesignError, match="positive"):
        Cable(nodes, np.array([1e6, 0.0, 1e6]), np.array([1.0, 2.0, np.nan]), np.array([np.nan, np.nan, 1.0]))
    # -inf is no force (length mode) and a finite length then: accepted, as before
    c = Cable(nodes, 1e6, np.array([1.0, 2.0, -np.inf]), np.array([np.nan, np.nan, 1.0]))
    assert c.force_mode.tolist() == [True, True, False]


# ---------------------------------------------------------------- the tied arch: load cases unchanged
def test_tied_arch_with_and_without_removed_cables():
    E = 30e9
    p = TiedArchParams(4.0, 23.72e3, E * 1e-3, E / 2.6 * 5e-4, (1.0, 2.0, 3.0), (0.3, 0.4, 0.3),
                       cable_EA=1e7, cable_forces=(11678.0, 11678.0), elements_per_segment=3)
    r = analyse_tied_arch(p, eurocode_cases(4.0))
    assert r.success
    from bendact_cli.design.tied_arch import build_tied_arch, load_case_stage

    am = build_tied_arch(p)
    loads = np.zeros((6, am.structure.n_nodes))
    assert load_case_stage(am, "c", loads).remove == ()
    assert load_case_stage(am, "c", loads, removed_cables=[]).remove == ()
    st = load_case_stage(am, "c", loads, removed_cables=(1,))
    assert st.remove[0][0] == "cables" and st.remove[0][1].tolist() == [1]
    with pytest.raises(DesignError, match="out of range"):
        load_case_stage(am, "c", loads, removed_cables=(9,))
    with pytest.raises(DesignError, match="out of range"):
        load_case_stage(am, "c", loads, removed_cables=np.array([-1]))


# ---------------------------------------------------------------- cable kernel data, state reads
def _where_data(c):
    fm = np.isfinite(c.prescribed_force)
    from bendact_cli.mechanics.elements import _axial_kernel as ak
    return (np.where(fm, ak.JACK, ak.TIE).astype(np.int64), np.where(fm, 1.0, c.rest_length),
            np.where(fm, c.prescribed_force, 0.0))


@pytest.mark.parametrize("n", [1, 3, 8])
def test_cable_kernel_data_of_uniform_and_mixed_modes_is_np_where_s(n):
    nodes = np.vstack([np.arange(n), np.arange(1, n + 1)])
    jacks = Cable.activated(nodes, 1e6, np.linspace(0.0, 5.0, n))
    locked = Cable.cut(nodes, 1e6, np.linspace(1.0, 2.0, n))
    pf = np.where(np.arange(n) % 2 == 0, 3.0, np.nan)
    mixed = Cable(nodes, 1e6, pf, np.where(np.isnan(pf), 1.5, np.nan))
    for c in (jacks, locked, mixed, jacks.with_forces(7.0)):
        got = c._kernel_data(c._reference())
        for a, b in zip(got, _where_data(c)):
            assert a.dtype == b.dtype and a.flags.writeable
            np.testing.assert_array_equal(a, b)
    # the kept data follow a changed group: new forces / lengths give new T / L0, the modes of the size
    j2 = jacks.with_forces(9.0)
    assert j2._kernel_data(j2._reference())[2].tolist() == [9.0] * n
    assert jacks._kernel_data(jacks._reference())[2].tolist() == np.linspace(0.0, 5.0, n).tolist()
    m2 = Cable.activated(np.vstack([np.arange(n + 1), np.arange(1, n + 2)]), 1e6, 1.0)
    assert m2._kernel_data(m2._reference())[0].shape == (n + 1,)


@pytest.mark.parametrize("no_numba", [False, True])
def test_state_read_of_cables_and_struts_is_the_groups_own(monkeypatch, no_numba):
    from bendact_cli.design.tied_arch import _axial_read
    from bendact_cli.mechanics.elements.truss import Truss

    if no_numba:
        monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    rng = np.random.default_rng(3)
    xa, xb = rng.normal(size=(3, 5)), rng.normal(size=(3, 5))
    nodes = np.vstack([np.arange(5), np.arange(5, 10)])
    L = np.linalg.norm(xb - xa, axis=0)
    for c in (Cable.cut(nodes, 2e6, L * np.array([0.9, 1.1, 0.95, 1.2, 1.0])),     # taut and slack
              Cable.activated(nodes, 2e6, 40.0), Cable(nodes, 2e6, np.array([1.0, np.nan] * 2 + [np.nan]),
                                                      np.array([np.nan, 1.0] * 2 + [2.0]))):
        N, taut = _axial_read(c, xa, xb)
        np.testing.assert_array_equal(N, c.axial_force(xa, xb))
        np.testing.assert_array_equal(~c.force_mode & ~taut, c.is_slack(xa, xb))
    t = Truss(nodes, 3e6, L * 0.97)
    N, _ = _axial_read(t, xa, xb)
    np.testing.assert_array_equal(N, t.axial_force(xa, xb))


# ---------------------------------------------------------------- the tied arch's build
@pytest.mark.parametrize("ea", [0.0, -1e6, float("nan"), float("inf"), (1e7, 0.0, 1e7, 1e7), (1e7, float("nan"), 1e7, 1e7)])
def test_tied_arch_refuses_bad_cable_EA(ea):
    from bendact_cli.design.tied_arch import build_tied_arch

    p = TiedArchParams(4.0, 23.72e3, 3e7, 1e7, (1.0, 2.0, 3.0), (0.3, 0.4, 0.3), cable_EA=ea,
                       cable_forces=(11678.0, 11678.0))
    with pytest.raises(DesignError, match="cable EA must be positive") as exc:
        build_tied_arch(p)
    assert exc.value.key == "cables.EA"


@pytest.mark.parametrize("ea", [1e7, (1e7, 2e7, 2e7, 1e7)])
def test_tied_arch_structure_is_what_the_checked_constructor_makes(ea):
    from bendact_cli.design.tied_arch import build_tied_arch
    from bendact_cli.mechanics.structure import Structure

    p = TiedArchParams(4.0, 23.72e3, 3e7, 1e7, (1.0, 2.0, 3.0), (0.3, 0.4, 0.3), cable_EA=ea,
                       cable_forces=(11678.0, 11678.0), elements_per_segment=2)
    s = build_tied_arch(p).structure
    ref = Structure(s.positions, s.frames, s.members, s.fixed, s.support_positions, s.support_frames, s.loads,
                    s.node_names)
    from dataclasses import fields
    for f in fields(Structure):
        a, b = getattr(s, f.name), getattr(ref, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        else:
            assert a == b
    np.testing.assert_array_equal(s.member("cables").group.EA, np.broadcast_to(np.asarray(ea, float), (4,)))


@pytest.mark.parametrize("pos, lengths, forces, key", [
    ((1.0, float("nan"), 3.0), (0.3, 0.4, 0.3), (1e4, 1e4), "deviators.positions"),
    ((0.0, 2.0, 3.0), (0.3, 0.4, 0.3), (1e4, 1e4), "deviators.positions"),
    ((1.0, 2.0, 4.0), (0.3, 0.4, 0.3), (1e4, 1e4), "deviators.positions"),
    ((1.0, 1.0 + 1e-10, 3.0), (0.3, 0.4, 0.3), (1e4, 1e4, 1e4, 1e4), "deviators.positions"),
    ((1.0, 2.0, 3.0), (0.3, 0.0, 0.3), (1e4, 1e4), "deviators.lengths"),
    ((1.0, 2.0, 3.0), (0.3, 8.0 + 1e-9, 0.3), (1e4, 1e4), "deviators.lengths"),
    ((1.0, 2.0, 3.0), (0.3, float("inf"), 0.3), (1e4, 1e4), "deviators.lengths"),
    ((1.0, 2.0, 3.0), (0.3, 0.4, 0.3), (1e4, -1.0), "activation.cable_forces"),
    ((1.0, 2.0, 3.0), (0.3, 0.4, 0.3), (1e4, float("nan")), "activation.cable_forces"),
    ((1.0, 2.0, 3.1), (0.3, 0.4, 0.3), (1e4, 1e4), "deviators"),          # not symmetric: per-cable forces
    ((1.0, 2.0, 3.0), (0.3, 0.4, 0.3 + 1e-9), (1e4, 1e4), "deviators"),
])
def test_tied_arch_validation_names_the_key(pos, lengths, forces, key):
    from bendact_cli.design.tied_arch import build_tied_arch

    p = TiedArchParams(4.0, 23.72e3, 3e7, 1e7, pos, lengths, cable_EA=1e7, cable_forces=forces)
    with pytest.raises(DesignError) as exc:
        build_tied_arch(p)
    assert exc.value.key == key


@pytest.mark.parametrize("pos, lengths, forces", [
    ((1.0, 2.0, 3.0), (0.3, 0.4, 0.3), (1e4, 1e4)),
    ((1.0, 2.0, 3.0 + 1e-10), (0.3, 0.4, 0.3 * (1 + 1e-13)), (1e4, 1e4)),      # symmetric within tolerance
    ((1.0, 2.5, 3.1), (0.3, 0.4, 0.2), (1e4, 1e4, 1e4, 1e4)),                   # per cable: no symmetry needed
    ((0.5, 3.5), (8.0, 8.0), (1e4, 0.0)),                                       # twice the rod long, T1 = 0
])
def test_tied_arch_validation_accepts(pos, lengths, forces):
    from bendact_cli.design.tied_arch import build_tied_arch

    p = TiedArchParams(4.0, 23.72e3, 3e7, 1e7, pos, lengths, cable_EA=1e7, cable_forces=forces)
    assert build_tied_arch(p).structure.n_nodes > 0


def test_translation_stiffness_max_shared_between_models_of_the_same_groups_only():
    from bendact_cli.mechanics.solvers.newton import _translation_stiffness_max

    s, _ = _jacked_rod(8)
    m1 = s.model()
    k1 = _translation_stiffness_max(m1)
    assert k1 == float(m1.nodal_stiffness()[:3].max())
    m2 = s.with_loads(np.ones((6, s.n_nodes))).model(check=False)     # the same groups: the kept value
    assert m2._cache["kmax"][0] == m1._cache["kmax"][0] and _translation_stiffness_max(m2) == k1
    # a far stiffer strut (another group): its own k_max, not the shared one
    post = s.member("post").group
    from dataclasses import replace
    s3 = s.with_member(Member("post", "strut", replace(post, EA=post.EA * 1e3)))
    m3 = s3.model()
    assert "kmax" not in m3._cache
    k3 = _translation_stiffness_max(m3)
    assert k3 == float(m3.nodal_stiffness()[:3].max()) and k3 > k1
