"""Unit tests of the stage set-up reuse (issue 14, session 7): the group-only Model data shared between the
Models of the same element groups, the unvalidated copies of already validated cables, and the staged
runs they serve — each gives what the long way gives, and a changed input is not served from a cache."""

import gc

import numpy as np
import pytest

import bendact_cli.mechanics.model as model_mod
from bendact_cli.design.loads import eurocode_cases
from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch
from bendact_cli.errors import DesignError
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss, _element_values
from bendact_cli.mechanics.model import BeamSection
from bendact_cli.mechanics.stages import Jack, Stage, run_stages
from bendact_cli.mechanics.structure import Member, StructureBuilder


def _jacked_rod(n_el=12, span=3.0):
    sec = BeamSection(EA=3e7, GA2=5e6, GA3=5e6, GJ=2e4, EI2=2.4e4, EI3=2.4e4)
    b = StructureBuilder()
    xs = np.linspace(0.0, span, n_el + 1)
    rod = b.add_nodes(np.vstack([xs, np.zeros(n_el + 1), np.zeros(n_el + 1)]))
    tip = b.add_nodes(np.array([span / 2, -0.1 * span, 0.0]))
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), sec)
    b.struts("post", np.array([[rod[n_el // 2]], [tip[0]]]), 3e9)
    b.cables("ties", np.array([[rod[0], tip[0]], [tip[0], rod[-1]]]), 5e6, force=0.0)
    b.hold(rod[0], ["ux", "uy"]).hold(rod[-1], ["uy"])
    return b.build().planar(), rod


def _without_sharing(fn):
    """Run ``fn`` with the group data of every Model made afresh (the long way)."""
    orig = model_mod._share_group_data
    import bendact_cli.mechanics.structure as st

    try:
        st._share_group_data = lambda m: m
        return fn()
    finally:
        st._share_group_data = orig


# ---------------------------------------------------------------- group data shared between Models
def test_models_of_the_same_groups_share_the_plan():
    s, _ = _jacked_rod()
    m1 = s.model()
    plan = m1._assembly_plan()
    scatter = m1._scatter()
    m2 = s.with_loads(np.ones((6, s.n_nodes))).model(check=False)   # the same groups, other loads
    assert m2._assembly_plan() is plan and m2._scatter() is scatter
    # supports / loads / state are not group data: computed for each Model
    assert "held" not in m2._cache and "lc" not in m2._cache
    x, F = s.positions + 0.01, s.frames
    np.testing.assert_array_equal(m1.internal_forces(x, F), m2.internal_forces(x, F))


def test_a_changed_group_or_node_count_is_not_served_the_old_plan():
    s, rod = _jacked_rod()
    m1 = s.model()
    plan = m1._assembly_plan()
    # a new cable group (locked: other object, other data) -> a plan of its own, with that group
    g = s.member("ties").group
    x = s.positions
    locked = g.lock(x[:, g.nodes[0]], x[:, g.nodes[1]])
    s2 = s.with_member(Member("ties", "cable", locked))
    m2 = s2.model()
    p2 = m2._assembly_plan()
    assert p2 is not plan and any(item[0] is locked for item in p2.items)
    # a group left out -> other groups: its own data
    m3 = s.without_member("post").model()
    assert m3._assembly_plan() is not plan and len(m3._assembly_plan().items) == 2
    # the same groups, another node count (an extra held node) -> its own scatter indices
    b = StructureBuilder()
    b.add_nodes(s.positions, s.frames)
    b.add_nodes(np.array([9.0, 0.0, 0.0]))
    for mb in s.members:
        b.add_member(mb)
    b.hold(rod[0], ["ux", "uy"]).hold(rod[-1], ["uy"]).hold(s.n_nodes, "all")
    m4 = b.build().planar().model()
    assert m4._scatter() is not m1._scatter() and m4._scatter()[0].max() >= 6 * s.n_nodes - 6
    np.testing.assert_array_equal(m4.internal_forces(m4.positions, m4.frames)[:, :s.n_nodes],
                                  m1.internal_forces(s.positions, s.frames))


def test_a_collected_group_whose_id_is_reused_is_a_miss():
    """The key holds ids; the weak references decide: an entry whose group died does not serve a new group
    that happens to get the same id (simulated: the entry's reference replaced by a dead one)."""
    s, _ = _jacked_rod()
    m1 = s.model()
    m1._assembly_plan()
    key = (m1.n_nodes,) + tuple(id(g) for g in m1.groups)

    class Gone:
        pass

    dead = Gone()
    import weakref

    ref = weakref.ref(dead)
    del dead
    gc.collect()
    refs, cache = model_mod._GROUP_DATA[key]
    model_mod._GROUP_DATA[key] = ((ref,) + refs[1:], cache)
    m2 = s.model()
    assert "assembly" not in m2._cache and m2._assembly_plan() is not m1._assembly_plan()


def test_group_data_kept_for_a_few_group_sets_only():
    models = [_jacked_rod(n_el)[0].model() for n_el in range(2, 22)]
    assert len(model_mod._GROUP_DATA) <= model_mod._GROUP_DATA_SIZE
    assert all(m._assembly_plan().items[0][0] is m.groups[0] for m in models)


def test_staged_runs_equal_without_the_sharing():
    """Stages and load cases (their Models share the groups' data) give the same bits as every Model made
    afresh: a jacked rod over meshes and spans, and the Table 24 arch with its load cases."""
    for n_el, span in ((6, 2.0), (12, 3.0), (20, 5.0)):
        s, rod = _jacked_rod(n_el, span)
        loads = np.zeros((6, s.n_nodes))
        loads[1, rod[n_el // 3]] = -150.0
        stages = [Stage("jack", jack=(Jack("ties", 4e3),)), Stage("lock", lock=("ties",)),
                  Stage("load", loads=loads), Stage("load2", loads=2 * loads, start_from="lock"),
                  Stage("load3", loads=-loads, start_from="lock")]
        fast = run_stages(s, stages)
        slow = _without_sharing(lambda: run_stages(s, stages))
        assert fast.success and slow.success
        for a, c in zip(fast.states, slow.states):
            assert (a.iterations, a.steps, a.message) == (c.iterations, c.steps, c.message)
            np.testing.assert_array_equal(a.x, c.x)
            np.testing.assert_array_equal(a.frames, c.frames)
            np.testing.assert_array_equal(a.reactions, c.reactions)
            for k in a.history:
                np.testing.assert_array_equal(np.asarray(a.history[k]), np.asarray(c.history[k]))
    p = TiedArchParams(4.0, 23.72e3, 3.06e7, 5.9e6, (1.0, 2.0, 3.0), (0.3, 0.4, 0.3), cable_EA=8.6e6,
                       cable_forces=(11678.0, 11678.0), elements_per_segment=3)
    fast = analyse_tied_arch(p, eurocode_cases(4.0))
    slow = _without_sharing(lambda: analyse_tied_arch(p, eurocode_cases(4.0)))
    assert fast.success and fast.newton_iterations == slow.newton_iterations
    for name, cs in fast.cases.items():
        for attr in ("x", "M_ends", "N", "cable_forces", "reactions"):
            np.testing.assert_array_equal(getattr(cs, attr), getattr(slow.cases[name], attr))


# ---------------------------------------------------------------- unvalidated copies of validated cables
@pytest.mark.parametrize("forces", [(4e3, 4e3, 0.0), (1.0, 7.5e3, 2e2)])
def test_lock_equals_the_validated_copy(forces):
    """Cable.lock (no re-validation) makes the cable the checked constructor makes, field for field, with
    its own memos; mixed force / length modes."""
    nodes = np.array([[0, 1, 2], [1, 2, 3]])
    x = np.array([[0.0, 1.0, 2.1, 3.0], [0.0, 0.2, 0.1, 0.0], [0.0, 0.0, 0.0, 0.0]])
    g = Cable(nodes, np.array([5e6, 6e6, 7e6]), np.array([forces[0], forces[1], np.nan]),
              np.array([np.nan, np.nan, 0.93]), breaking_force=np.array([1e5, 2e5, 3e5]))
    g.end_forces(x[:, nodes[0]], x[:, nodes[1]])      # a filled memo, which the copy must not inherit
    locked = g.lock(x[:, nodes[0]], x[:, nodes[1]])
    L = np.sqrt(((x[:, nodes[1]] - x[:, nodes[0]]) ** 2).sum(axis=0))
    ref = Cable(nodes, g.EA, np.full(3, np.nan), np.where(g.force_mode, L / (1 + np.nan_to_num(g.prescribed_force)
                                                                           / g.EA), g.rest_length),
                g.breaking_force, g.name)
    for f in ("nodes", "EA", "prescribed_force", "rest_length", "breaking_force"):
        np.testing.assert_array_equal(getattr(locked, f), getattr(ref, f))
    assert locked.slack_tangent_fraction == ref.slack_tangent_fraction and locked.name == ref.name
    assert locked._memo is not g._memo and locked._memo == [None] and locked._modes == [None]
    np.testing.assert_array_equal(locked.end_forces(x[:, nodes[0]], x[:, nodes[1]]),
                                  ref.end_forces(x[:, nodes[0]], x[:, nodes[1]]))
    assert not g.force_mode[2] and np.isfinite(g.prescribed_force[:2]).all()   # the original unchanged


def test_lock_of_a_zero_length_cable_still_raises():
    """An unstressed length that is not positive (coincident end nodes) goes through the checks."""
    g = Cable.activated(np.array([[0], [1]]), 5e6, 1e3)
    x = np.zeros((3, 2))
    with pytest.raises(DesignError, match="positive"), np.errstate(invalid="ignore"):
        g.lock(x[:, [0]], x[:, [1]])


def test_element_values_is_the_broadcast_copy():
    n = 4
    for v in (2.5, np.float64(3.0), [1.0, 2.0, 3.0, 4.0], np.arange(4), np.arange(4.0), np.array([7.0]),
              np.array(float("nan"))):
        out = _element_values(v, n)
        ref = np.broadcast_to(np.asarray(v, float), (n,)).copy()
        np.testing.assert_array_equal(out, ref)
        assert out.dtype == np.float64 and out.shape == (n,) and out.flags.writeable and out.flags.owndata
    a = np.arange(4.0)
    assert _element_values(a, 4) is not a
    t = Truss(np.array([[0], [1]]), a[:1], a[1:2])
    assert t.EA is not a and t.rest_length[0] == 1.0
    with pytest.raises(ValueError):
        _element_values(np.arange(3.0), 4)


# ---------------------------------------------------------------- jack tensions without an evaluation
@pytest.mark.parametrize("numpy_path", [False, True])
def test_param_state_start_tension_is_the_evaluated_one(numpy_path, monkeypatch):
    """_ParamState takes the jacks' start tension from their prescribed force: exactly what evaluating the
    cables gives (compiled and NumPy element passes), NaN for the length-mode elements."""
    from bendact_cli.mechanics.elements import _axial_kernel
    from bendact_cli.mechanics.stages import _ParamState

    if numpy_path:
        monkeypatch.setattr(_axial_kernel, "kernel", lambda: None)
    nodes = np.array([[0, 1, 2, 0], [1, 2, 3, 3]])
    x = np.array([[0.0, 1.0, 2.1, 3.0], [0.0, 0.2, 0.1, 0.0], [0.0, 0.0, 0.3, 0.0]])
    g = Cable(nodes, 5e6, np.array([4e3, -0.0, np.nan, 1.234567e4]), np.array([np.nan, np.nan, 0.9, np.nan]))
    ps = _ParamState(Member("c", "cable", g), x)
    T = g.axial_force(x[:, nodes[0]], x[:, nodes[1]])
    ref = np.where(g.force_mode, T, np.nan)
    np.testing.assert_array_equal(ps.f0, ref)
    assert np.array_equal(np.signbit(ps.f0), np.signbit(ref))


# ---------------------------------------------------------------- BLAS limit only when it changes something
def test_blas_limit_applies_only_when_blas_has_more_threads():
    from threadpoolctl import threadpool_info, threadpool_limits

    from bendact_cli.design import tied_arch as ta

    def blas():
        return [i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"]

    with ta._blas_limit():
        pass                                      # (the controller made once)
    with threadpool_limits(limits=2, user_api="blas"):
        if max(blas(), default=1) < 2:
            pytest.skip("BLAS cannot be given two threads here")
        with ta._blas_limit():
            assert max(blas()) == 1
        assert max(blas()) == 2                   # restored
    with threadpool_limits(limits=1, user_api="blas"):
        ctx = ta._blas_limit()
        with ctx:
            assert max(blas()) == 1
        assert type(ctx).__name__ == "nullcontext"


# ---------------------------------------------------------------- the sine start's rod part kept per rod
def _sine_start_long_way(am):
    """_sine_start as it was computed before the rod part was kept (the reference)."""
    from bendact_cli.design.tied_arch import _sine_arc_length
    from bendact_cli.mechanics import rotations as rot

    p = am.params
    L, fa = float(p.rod_length), float(p.rise_to_span)
    u, S = _sine_arc_length(fa)
    a = L / S[-1]
    x0, R0 = am.structure.positions.copy(), am.structure.frames.copy()
    ur = np.interp(am.rod_s / a, S, u)
    rod = am.rod_nodes
    x0[0, rod] = a * ur
    x0[1, rod] = fa * a * np.sin(np.pi * ur)
    th = np.arctan(np.pi * fa * np.cos(np.pi * ur))
    z = np.zeros_like(th)
    R0[:, :, rod] = rot.expm_so3(np.vstack([z, z, th]))
    dn = am.deviator_rod_nodes
    i = np.searchsorted(rod, dn)
    h = np.asarray(p.deviator_lengths, float)
    x0[0, am.tip_nodes] = x0[0, dn] + h * np.sin(th[i])
    x0[1, am.tip_nodes] = x0[1, dn] - h * np.cos(th[i])
    if p.deviator_joint == "rigid":
        R0[:, :, am.tip_nodes] = R0[:, :, dn]
    return x0, R0


def test_sine_start_kept_per_rod_equals_the_long_way():
    """Over spans, meshes, targets, deviator lengths and joints (each asked twice: the second from the
    kept rod part), bit for bit; a changed target, span or mesh is not served another rod's sine."""
    from bendact_cli.design.tied_arch import _sine_start, build_tied_arch

    base = dict(rod_length=4.0, EI=23.72e3, EA=3.06e7, GA=5.9e6, deviator_positions=(1.0, 2.0, 3.0),
                deviator_lengths=(0.3, 0.4, 0.3), cable_EA=8.6e6, cable_forces=(0.0, 0.0), rise_to_span=0.06,
                elements_per_segment=4)
    seen = []
    for kw in (dict(), dict(rise_to_span=0.18), dict(elements_per_segment=7), dict(deviator_lengths=(0.5, 0.2, 0.5)),
               dict(rod_length=7.3, deviator_positions=(1.1, 3.65, 6.2)), dict(deviator_joint="rigid"),
               dict(rod_length=12.0, deviator_positions=(2.0, 4.0, 6.0, 8.0, 10.0),
                    deviator_lengths=(0.4, 0.8, 1.0, 0.8, 0.4), cable_forces=(0.0, 0.0, 0.0))):
        am = build_tied_arch(TiedArchParams(**{**base, **kw}))
        ref = _sine_start_long_way(am)
        for _ in range(2):
            x0, R0 = _sine_start(am)
            np.testing.assert_array_equal(x0, ref[0])
            np.testing.assert_array_equal(R0, ref[1])
            assert x0.flags.writeable and R0.flags.writeable
        seen.append(x0)
    for k in range(1, 3):      # another f/a, another mesh of the same rod: other rod positions
        assert seen[k].shape != seen[0].shape or not np.array_equal(seen[k], seen[0])


def test_mean_is_ndarray_mean():
    from bendact_cli.mechanics.stages import _mean

    rng = np.random.default_rng(7)
    for k in (1, 2, 3, 5, 8, 9, 17, 130, 1000):
        for v in (rng.normal(size=k) * 1e4, rng.uniform(1e-3, 1, size=k), np.full(k, -0.0)):
            ref = float(v.mean())
            out = _mean(v)
            assert out == ref and np.signbit(out) == np.signbit(ref)
    with pytest.warns(RuntimeWarning):
        assert np.isnan(_mean(np.zeros(0)))
    a = np.array([np.nan, 1.0, -np.inf, 3.0])
    np.testing.assert_equal(np.fmax.reduce(np.abs(a), initial=0.0), np.nanmax(np.abs(a), initial=0.0))


# ---------------------------------------------------------------- the rod's resultants and end forces in one pass
def _deformed_rod(n_el: int):
    """(beam, xa, xb, Ra, Rb): a stress-free straight rod of n_el elements (3 m) and a random deformed
    state of it (seeded by n_el), at the elements' ends: xa, xb (3, n_el), Ra, Rb (3, 3, n_el)."""
    from bendact_cli.mechanics import rotations as rot
    from bendact_cli.mechanics.elements.beam_gem import BeamGEM

    rng = np.random.default_rng(n_el)
    sec = BeamSection(EA=3e7, GA2=5e6, GA3=4e6, GJ=2e4, EI2=2.4e4, EI3=2.1e4)
    xs = np.linspace(0.0, 3.0, n_el + 1)
    x = np.vstack([xs, np.zeros(n_el + 1), np.zeros(n_el + 1)])
    F = np.repeat(np.eye(3)[:, :, None], n_el + 1, axis=2)
    nodes = np.vstack([np.arange(n_el), np.arange(1, n_el + 1)])
    beam = BeamGEM.stress_free(nodes, sec, x, F)
    x1 = x + 0.05 * rng.normal(size=x.shape)
    F1 = np.einsum("ijn,jkn->ikn", rot.expm_so3(0.2 * rng.normal(size=(3, n_el + 1))), F)
    return beam, x1[:, nodes[0]], x1[:, nodes[1]], F1[:, :, nodes[0]], F1[:, :, nodes[1]]


@pytest.mark.parametrize("n_el", [1, 6, 33])
def test_rod_resultants_in_one_pass_equal_the_two_methods(n_el):
    """state_of's one pass of the rod loop gives section_resultants' dict and end_forces, bit for bit, on
    deformed states (also through the NumPy kernel, where it calls the two methods)."""
    import bendact_cli.design.tied_arch as ta
    from bendact_cli.mechanics.elements import _rod_kernel

    beam, xa, xb, Ra, Rb = _deformed_rod(n_el)
    for numpy_path in (False, True):
        if numpy_path:
            orig = _rod_kernel.kernel
            _rod_kernel.kernel = lambda: None
        try:     # (everything in one kernel mode: the compiled and NumPy kernels differ in round-off)
            sr, fe = ta._rod_resultants(beam, xa, xb, Ra, Rb)
            ref_sr, ref_fe = beam.section_resultants(xa, xb, Ra, Rb), beam.end_forces(xa, xb, Ra, Rb)
            ends = ta._end_section_forces(beam, xa, xb, Ra, Rb, fe)
            ref_ends = ta._end_section_forces(beam, xa, xb, Ra, Rb)
        finally:
            if numpy_path:
                _rod_kernel.kernel = orig
        np.testing.assert_array_equal(fe, ref_fe)
        assert sorted(sr) == sorted(ref_sr)
        for k in sr:
            np.testing.assert_array_equal(sr[k], ref_sr[k])
        for a, b in zip(ends, ref_ends):
            np.testing.assert_array_equal(a, b)
