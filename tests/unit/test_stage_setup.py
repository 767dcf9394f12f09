"""Unit tests of the per-analysis set-up shortcuts (issue 14): each shortcut gives what the long way gives,
and the checks it skips are still made where the data can be wrong."""

import numpy as np
import pytest

from bendact_cli.design.tied_arch import TiedArchParams, build_tied_arch
from bendact_cli.errors import DesignError
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.model import BeamSection
from bendact_cli.mechanics.stages import Jack, Stage, _check_options, run_stages
from bendact_cli.mechanics.structure import Member, StructureBuilder


def arch(**kw):
    d = dict(rod_length=4.0, EI=23.72e3, EA=3.06e7, GA=5.9e6, deviator_positions=(1.0, 2.0, 3.0),
             deviator_lengths=(0.3, 0.4, 0.3), cable_EA=8.6e6, cable_forces=(8000.0, 8000.0),
             elements_per_segment=4)
    d.update(kw)
    return TiedArchParams(**d)


@pytest.mark.parametrize("kw", [dict(), dict(rod_length=7.3, deviator_positions=(1.1, 3.65, 6.2),
                                              deviator_lengths=(0.5, 0.7, 0.5), elements_per_segment=7),
                                dict(rod_length=12.0, deviator_positions=(2.0, 4.0, 6.0, 8.0, 10.0),
                                     deviator_lengths=(0.4, 0.8, 1.0, 0.8, 0.4), cable_forces=(9e3, 8e3, 7e3),
                                     elements_per_segment=3),
                                dict(deviator_positions=(0.9, 2.0, 3.1), perpendicular=False,
                                     elements_per_segment=2, deviator_joint="rigid")])
def test_flat_rod_reference_is_what_stress_free_gives(kw):
    """The rod's reference built from the element lengths equals BeamGEM.stress_free of the flat
    geometry, bit for bit (other spans, meshes, deviator layouts)."""
    am = build_tied_arch(arch(**kw))
    s = am.structure
    rod = s.member("rod").group
    ref = BeamGEM.stress_free(rod.nodes, rod.section, s.positions, s.frames, name="rod")
    for attr in ("rest_length", "rest_curvature", "rest_strain"):
        np.testing.assert_array_equal(getattr(rod, attr), getattr(ref, attr))
    assert np.array_equal(np.signbit(rod.rest_curvature), np.signbit(ref.rest_curvature))


def _two_bar():
    b = StructureBuilder()
    n = b.add_nodes(np.array([[0.0, 1.0, 2.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.0]]))
    b.struts("bars", np.vstack([n[:-1], n[1:]]), 1e6)
    b.hold(n[0]).hold(n[-1])
    return b.build().planar()


def test_member_checks_kept_on_copies():
    s = _two_bar()
    with pytest.raises(DesignError, match="does not exist") as e:
        s.with_member(Member("tie", "cable", Cable.cut(np.array([[0], [5]]), 1e6, 1.0)))
    assert e.value.key == "members.tie"
    with pytest.raises(DesignError, match="member kind"):
        s.with_member(Member("odd", "spring", s.member("bars").group))
    t = s.with_member(Member("tie", "cable", Cable.cut(np.array([[0], [2]]), 1e6, 2.0)))
    assert t.names() == ["bars", "tie"] and s.names() == ["bars"]
    u = t.with_state(t.positions + 0.1, t.frames).with_loads(np.ones((6, 3)))
    assert u.members is t.members and np.array_equal(u.positions, t.positions + 0.1) and u.loads.sum() == 18
    assert t.without_member("bars").names() == ["tie"]
    with pytest.raises(DesignError, match="two members"):
        type(s)(s.positions, s.frames, s.members * 2, s.fixed, s.support_positions, s.support_frames, s.loads)


@pytest.mark.parametrize("build", [_two_bar, lambda: build_tied_arch(arch()).structure,
                                   lambda: build_tied_arch(arch(deviator_joint="rigid")).structure])
def test_unchecked_model_equals_checked(build):
    s = build()
    a, b = s.model(), s.model(check=False)
    assert vars(a).keys() == vars(b).keys()
    for k, v in vars(a).items():
        w = vars(b)[k]
        if isinstance(v, np.ndarray):
            assert np.array_equal(v, w, equal_nan=True) and v.dtype == w.dtype
        elif k == "groups":
            assert all(g is h for g, h in zip(v, w)) and len(v) == len(w)
        else:
            assert v == w
    assert b._cache == {} and b._cache is not a._cache
    x = np.random.default_rng(1).normal(size=(3, s.n_nodes))
    np.testing.assert_array_equal(a.internal_forces(x, s.frames), b.internal_forces(x, s.frames))


def test_first_stage_still_checks_the_frames():
    """The input structure's frames are checked (the Model of the first stage); not a rotation -> DesignError."""
    s = _two_bar()
    F = s.frames.copy()
    F[:, :, 1] *= 2.0
    with pytest.raises(DesignError, match="not a rotation"):
        run_stages(s.with_state(s.positions, F), [Stage("load", loads=np.zeros((6, 3)))])


def test_option_check_cached_and_still_strict():
    ok = Stage("a", options={"tol": 1e-9, "max_target_step": 0.1})
    for _ in range(3):
        _check_options(ok, 0)
    with pytest.raises(DesignError, match="unknown newton option 'tolerance'") as e:
        _check_options(Stage("b", options={"tolerance": 1e-9}), 4)
    assert e.value.key == "stages[4].options.tolerance"
    with pytest.raises(DesignError, match="unknown dr option 'max_target_step'"):
        _check_options(Stage("c", solver="dr", options={"max_target_step": 0.1}), 0)


def test_staged_run_unchanged_by_the_shortcuts():
    """A jacked arch-like rod run through two stages equals the same stages run with every Model checked."""
    import bendact_cli.mechanics.structure as st

    sec = BeamSection(EA=3e7, GA2=5e6, GA3=5e6, GJ=2e4, EI2=2.4e4, EI3=2.4e4)
    b = StructureBuilder()
    xs = np.linspace(0.0, 3.0, 13)
    rod = b.add_nodes(np.vstack([xs, np.zeros(13), np.zeros(13)]))
    tip = b.add_nodes(np.array([1.5, -0.3, 0.0]))
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), sec)
    b.struts("post", np.array([[rod[6]], [tip[0]]]), 3e9)
    b.cables("ties", np.array([[rod[0], tip[0]], [tip[0], rod[-1]]]), 5e6, force=0.0)
    b.hold(rod[0], ["ux", "uy"]).hold(rod[-1], ["uy"])
    s = b.build().planar()
    loads = np.zeros((6, s.n_nodes))
    loads[1, rod[3]] = -200.0
    stages = [Stage("jack", jack=(Jack("ties", 4e3),)), Stage("lock", lock=("ties",)),
              Stage("load", loads=loads)]
    fast = run_stages(s, stages)
    orig = st.Structure.model

    def checked(self, extra_groups=(), *, check=True):
        return orig(self, extra_groups, check=True)

    try:
        st.Structure.model = checked
        slow = run_stages(s, stages)
    finally:
        st.Structure.model = orig
    assert fast.success and slow.success
    for a, c in zip(fast.states, slow.states):
        assert a.iterations == c.iterations
        np.testing.assert_array_equal(a.x, c.x)
        np.testing.assert_array_equal(a.reactions, c.reactions)


def test_unchecked_model_falls_back_to_the_checks_for_odd_arrays():
    """Arrays that are not the Model's (wrong shape of the loads) go through the checked constructor."""
    s = _two_bar()
    bad = s._evolve(loads=np.zeros((2, 6, 3)))
    with pytest.raises(DesignError, match="nodal_loads"):
        bad.model(check=False)
