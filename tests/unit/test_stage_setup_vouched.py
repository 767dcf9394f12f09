"""Unit tests of the session 8 cuts of the stage set-up (issue 14 goal 4, helper stagesetup): the first
stage's Model made without its checks for a structure its builder vouched for (Structure._vouch), the held /
free DoFs shared by Structure.model between Models of the same members and held DoFs, the loads at a stage
start without zero arrays, and the tied arch's end section forces as one einsum. Each gives what the long
way gives, each key of a kept value is tested with a changed input, and bad input is still refused."""

import sys
from pathlib import Path

import numpy as np
import pytest

from bendact_cli.design import tied_arch as ta
from bendact_cli.design.loads import eurocode_cases
from bendact_cli.errors import DesignError
from bendact_cli.mechanics import model as model_mod
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.stages import Jack, Stage, Support, _prepare, _scatter_forces, run_stages
from bendact_cli.mechanics.structure import Member, RigidLink

sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_stage_reuse import _deformed_rod, _jacked_rod  # noqa: E402


def _arch(n_per_seg=2, joint="pinned", L=4.0):
    p = ta.TiedArchParams(L, 23.72e3, 3e7, 1e7, tuple(np.array([1.0, 2.0, 3.0]) * L / 4), (0.3, 0.4, 0.3),
                          cable_EA=1e7, cable_forces=(11678.0, 11678.0), elements_per_segment=n_per_seg,
                          deviator_joint=joint, rise_to_span=0.06)
    return p, ta.build_tied_arch(p)


def _count_checks(monkeypatch):
    """Count the runs of Model.__post_init__ (the checked constructor)."""
    calls = []
    orig = model_mod.Model.__post_init__

    def counted(self):
        calls.append(1)
        return orig(self)

    monkeypatch.setattr(model_mod.Model, "__post_init__", counted)
    return calls


# ---------------------------------------------------------------- vouched structures
@pytest.mark.parametrize("n_per_seg, joint, L", [(1, "pinned", 4.0), (2, "rigid", 4.0), (4, "pinned", 7.0),
                                                 (8, "rigid", 3.0)])
def test_vouched_tied_arch_passes_the_model_checks(n_per_seg, joint, L):
    """What build_tied_arch vouches for holds: the checked Model constructor accepts its structure, also in
    the sine start of the one-stage activation."""
    p, am = _arch(n_per_seg, joint, L)
    s = am.structure
    assert s._vouched()
    values = dict(positions=s.positions, frames=s.frames, groups=tuple(m.group for m in s.members),
                  fixed=s.fixed, prescribed_positions=s.support_positions, prescribed_frames=s.support_frames,
                  nodal_loads=s.loads)
    model_mod.Model(**values)          # raises if a check fails
    x0, F0 = ta._sine_start(am)
    model_mod.Model(**{**values, "positions": x0, "frames": F0})


def test_vouched_first_stage_skips_the_model_checks_only_while_its_keys_hold(monkeypatch):
    p, am = _arch()
    s = am.structure
    stages = ta.activation_stages(am)
    calls = _count_checks(monkeypatch)
    res = run_stages(s, stages)
    assert res.success and not calls                  # vouched: no checked constructor
    # every key: members, held DoFs, support frames, frames (a copy with one of them replaced is checked)
    cab = s.member("cables")
    variants = {
        "members": s._evolve(members=s.members[:2] + (Member("cables", "cable", cab.group),)),
        "fixed": s._evolve(fixed=s.fixed.copy()),
        "support_frames": s._evolve(support_frames=s.support_frames.copy()),
    }
    for name, v in variants.items():
        assert not v._vouched(frames_checked=True), name
        calls.clear()
        assert run_stages(v, stages).success
        assert calls, name
    # frames: only a stage's initial_state (checked by run_stages) stands for vouched frames
    f = s._evolve(frames=s.frames.copy())
    assert f._vouched(frames_checked=True) and not f._vouched()
    plain = [Stage("activation", jack=(Jack("cables", 5000.0),))]
    calls.clear()
    run_stages(s, plain)
    assert not calls
    calls.clear()
    run_stages(f, plain)
    assert calls
    # a first stage that changes members or supports is checked, vouched or not
    calls.clear()
    run_stages(s, [Stage("hold", supports=(Support(int(am.mid_node), "uy"),))])
    assert calls
    # a structure nobody vouched for (the builder's): checked
    rod, _ = _jacked_rod(6)
    calls.clear()
    run_stages(rod, [Stage("a", jack=(Jack("ties", 1e3),))])
    assert calls and not rod._vouched()


def test_unvouched_bad_frames_are_still_refused():
    _, am = _arch()
    s = am.structure
    bad = s.frames.copy()
    bad[:, :, 3] *= 2.0                                   # not a rotation
    with pytest.raises(DesignError, match="rotation"):
        run_stages(s._evolve(frames=bad), [Stage("a", jack=(Jack("cables", 5000.0),))])
    with pytest.raises(DesignError, match="rotation"):
        run_stages(s, [Stage("a", jack=(Jack("cables", 5000.0),), initial_state=(s.positions, bad))])


def test_vouched_and_checked_runs_give_the_same_bits(monkeypatch):
    p, am = _arch(3)
    cases = eurocode_cases(p.rod_length)
    s, stages, _ = ta.tied_arch_stages(p, cases)
    r1 = run_stages(s, stages)
    monkeypatch.setattr(type(s), "_vouched", lambda self, frames_checked=False: False)
    s2, stages2, _ = ta.tied_arch_stages(p, cases)
    r2 = run_stages(s2, stages2)
    assert r1.success and r2.success and len(r1.states) == len(r2.states)
    for a, b in zip(r1.states, r2.states):
        assert a.x.tobytes() == b.x.tobytes() and a.frames.tobytes() == b.frames.tobytes()
        assert a.reactions.tobytes() == b.reactions.tobytes() and a.iterations == b.iterations


# ---------------------------------------------------------------- held / free DoFs shared by Structure.model
def _long_way_held(model):
    h = model.fixed.copy()
    rotational = np.zeros(model.n_nodes, bool)
    for g in model.groups:
        if g.uses_rotations:
            rotational[np.asarray(g.nodes).ravel()] = True
    h[3:, ~rotational] = True
    return h


def test_held_dofs_shared_only_for_the_same_members_and_held_dofs():
    s, rod = _jacked_rod(8)
    m1 = s.model()
    h1, f1 = m1.held_dofs(), m1.free_dofs()
    np.testing.assert_array_equal(h1, _long_way_held(m1))
    np.testing.assert_array_equal(f1, ~h1)
    # the same members and held DoFs (another load case): the kept arrays
    m2 = s.with_loads(np.ones((6, s.n_nodes))).model(check=False)
    assert m2.held_dofs() is h1 and m2.free_dofs() is f1
    # other held DoFs (a support added): computed for them
    fixed = s.fixed.copy()
    fixed[0, rod[-1]] = True
    m3 = s._evolve(fixed=fixed).model(check=False)
    assert m3.held_dofs() is not h1 and m3.held_dofs()[0, rod[-1]] and not h1[0, rod[-1]]
    np.testing.assert_array_equal(m3.held_dofs(), _long_way_held(m3))
    # the held DoFs edited in place after a Model was made: the content is the key
    s4 = s._evolve(fixed=s.fixed.copy())
    m4 = s4.model(check=False)
    m4.held_dofs()
    s4.fixed[1, rod[4]] = True
    m5 = s4.model(check=False)
    assert m5.held_dofs()[1, rod[4]]
    np.testing.assert_array_equal(m5.held_dofs(), _long_way_held(m5))
    # other members (the post removed: its tip is attached to nothing, held): computed for them
    s6 = s.without_member("post").without_member("ties")
    m6 = s6.model(check=False)
    np.testing.assert_array_equal(m6.held_dofs(), _long_way_held(m6))
    assert m6.held_dofs()[:, -1].all()
    # extra groups: not shared (a joint with rotations at the tip changes the automatic holds)
    link = RigidLink.from_state(np.array([[rod[4]], [s.n_nodes - 1]]), s.positions, s.frames, np.array([1e9]),
                                np.array([1e9]), "j")
    m7 = s.model(extra_groups=(link,))
    np.testing.assert_array_equal(m7.held_dofs(), _long_way_held(m7))
    assert not m7.held_dofs()[3:, -1].all() and h1[3:, -1].all()
    # a member replaced by a rod on the post's nodes (rotations at the tip): computed for it
    post = s.member("post")
    beam = BeamGEM.stress_free(post.nodes, model_mod.BeamSection(EA=3e9, GA2=1e9, GA3=1e9, GJ=1e5, EI2=1e5,
                                                                 EI3=1e5), s.positions, s.frames, name="post")
    m8 = s.with_member(Member("post", "rod", beam)).model(check=False)
    np.testing.assert_array_equal(m8.held_dofs(), _long_way_held(m8))
    assert not m8.held_dofs()[5, -1]


# ---------------------------------------------------------------- loads at the stage start
def test_stage_start_loads_are_the_sum_with_zero_terms_bit_for_bit():
    s, rod = _jacked_rod(6)
    loads = np.zeros((6, s.n_nodes))
    loads[1, rod[2]] = -0.0
    loads[1, rod[3]] = -250.0
    loads[0, rod[1]] = 3.5
    s = s.with_loads(loads)
    for stage in (Stage("same"), Stage("new", loads=2.0 * loads), Stage("jack", jack=(Jack("ties", 10.0),))):
        s0, _, loads0, loads1, _ = _prepare(s, stage, 1)
        ref = loads - np.zeros_like(loads) + np.zeros_like(loads)      # the long way: +0 where -0 was
        assert loads0.tobytes() == ref.tobytes()
        assert loads0 is not s.loads and loads1 is not s.loads
        assert np.signbit(loads0[1, rod[2]]) == np.signbit(ref[1, rod[2]])
    # a removed member (ties pulling 100 N): its end forces enter, the long way's bits
    ties = s.member("ties")
    st = s.with_member(Member("ties", "cable", Cable.activated(ties.nodes, 5e6, 100.0, name="ties")))
    s0, _, loads0, _, _ = _prepare(st, Stage("cut", remove=("ties",)), 1)
    removed = _scatter_forces(st.member("ties").group, st.positions, st.frames, st.n_nodes)
    assert np.abs(removed).max() > 0
    assert loads0.tobytes() == (loads - removed + np.zeros_like(loads)).tobytes()
    # a released support: its reactions enter
    s0, _, loads0, _, _ = _prepare(s, Stage("free", supports=(Support(int(rod[-1]), "uy", release=True),)), 1)
    reac = s.model().reactions(s.positions, s.frames)
    assert loads0[1, rod[-1]] == loads[1, rod[-1]] + reac[1, rod[-1]]


# ---------------------------------------------------------------- the tied arch's end section forces
def _end_section_forces_per_block(Ra, Rb, fe):
    """The four einsums of the former _end_section_forces (the reference)."""
    n_sp = fe[6:9]
    Na, Nb = np.einsum("kin,kn->in", Ra, n_sp), np.einsum("kin,kn->in", Rb, n_sp)
    Ma, Mb = np.einsum("kin,kn->in", Ra, -fe[3:6]), np.einsum("kin,kn->in", Rb, fe[9:12])
    return np.vstack([Na[0], Nb[0]]), np.vstack([Na[1], Nb[1]]), np.vstack([Ma[2], Mb[2]])


@pytest.mark.parametrize("n", [1, 2, 7, 16, 33, 200])
def test_end_section_forces_one_einsum_is_the_per_block_einsums(n):
    rng = np.random.default_rng(n)
    for _ in range(10):
        Ra, Rb = rot.expm_so3(rng.normal(size=(3, n))), rot.expm_so3(rng.normal(size=(3, n)))
        fe = rng.normal(size=(12, n)) * 10.0 ** rng.uniform(-4, 6, size=(12, n))
        fe[rng.random(fe.shape) < 0.1] = 0.0
        fe[rng.random(fe.shape) < 0.1] = -0.0
        Ra[rng.random(Ra.shape) < 0.1] = 0.0
        one = ta._end_section_forces(None, None, None, Ra, Rb, fe)
        for a, b in zip(one, _end_section_forces_per_block(Ra, Rb, fe)):
            assert a.shape == b.shape == (2, n) and a.tobytes() == b.tobytes()


def test_arch_state_geometry_and_family_forces_the_long_way():
    p, am = _arch(2)
    r = ta.analyse_tied_arch(p, eurocode_cases(p.rod_length))
    assert r.success
    for st in [r.activation] + list(r.cases.values()):
        x = st.x
        n0, nN, nm = am.rod_nodes[0], am.rod_nodes[-1], am.mid_node
        assert st.span == float(x[0, nN] - x[0, n0])
        assert st.rise == float(x[1, nm] - 0.5 * (x[1, n0] + x[1, nN]))
        assert type(st.span) is float and type(st.rise) is float
    for forces in ((11678.0, 11678.0), (11000.0, 12000.0, 12500.0, 11500.0)):     # families; one per cable
        p2 = ta.TiedArchParams(4.0, 23.72e3, 3e7, 1e7, (1.0, 2.0, 3.0), (0.3, 0.4, 0.3), cable_EA=1e7,
                               cable_forces=forces, elements_per_segment=2, perpendicular=False)
        s, stages, am2 = ta.tied_arch_stages(p2)
        res = run_stages(s, stages)
        act = res.state("activation").structure
        T = act.member("cables").group.prescribed_force
        fam = np.array([T[np.flatnonzero(am2.cable_family == k)[0]] for k in range(am2.cable_family.max() + 1)])
        assert fam.size == len(forces)
        assert ta._family_forces(am2, act).tobytes() == fam.tobytes()
    # a cable failure case (the removed-cables path of state_of) still reports the removed cable slack with
    # zero force, and a case without removal the same state as before
    from dataclasses import replace as dc_replace
    base = eurocode_cases(p.rod_length)[0]
    rc = ta.analyse_tied_arch(p, [base, dc_replace(base, name="cut", removed_cables=(0,))])
    assert rc.success, rc.message
    cut = rc.cases["cut"]
    assert cut.cable_slack[0] and cut.cable_forces[0] == 0.0 and not cut.cable_slack[1:].any()
    assert rc.cases[base.name].x.tobytes() == r.cases[base.name].x.tobytes()


# ---------------------------------------------------------------- the builder's cables
@pytest.mark.parametrize("ea, fb", [(1e7, float("nan")), (1e7, 2e5),
                                    (np.array([1e7, 2e7, 2e7, 1e7]), (1e5, 2e5, 2e5, 1e5))])
def test_jacks_at_zero_are_what_the_checked_constructor_makes(ea, fb):
    nodes = np.array([[0, 5, 6, 7], [5, 6, 7, 4]])
    a = Cable._jacks_at_zero(nodes.copy(), ea, fb, name="cables")
    b = Cable.activated(nodes.copy(), ea, 0.0, breaking_force=fb, name="cables")
    assert list(vars(a)) == list(vars(b))
    for k, v in vars(b).items():
        w = getattr(a, k)
        if isinstance(v, np.ndarray):
            assert v.dtype == w.dtype and v.shape == w.shape and v.tobytes() == w.tobytes() and w.flags.writeable
            assert not np.shares_memory(w, np.asarray(ea)) and not np.shares_memory(w, np.asarray(fb))
        elif k.startswith("_"):
            assert v == w == [None]
        else:
            assert v == w
    x = np.random.default_rng(1).normal(size=(3, 8))
    xa, xb = x[:, nodes[0]], x[:, nodes[1]]
    assert a.end_forces(xa, xb).tobytes() == b.end_forces(xa, xb).tobytes()


def test_with_structure_is_dataclass_replace():
    from dataclasses import fields, replace

    p, am = _arch(2)
    r = ta.analyse_tied_arch(p, eurocode_cases(p.rod_length))
    s = r.arch.structure
    _ = am.model                                        # cached on am: not carried to the copy
    new = am.with_structure(s)
    ref = replace(am, structure=s, added_strut_index=None, added_cable_index=None)
    assert "model" not in vars(new) and new.structure is s
    for f in fields(ta.TiedArchModel):
        assert getattr(new, f.name) is getattr(ref, f.name) or getattr(new, f.name) == getattr(ref, f.name)
    assert new.model.positions is s.positions and am.model.positions is am.structure.positions


# ---------------------------------------------------------------- state_of's rows of the rod resultants
@pytest.mark.parametrize("n_el", [1, 6, 33])
@pytest.mark.parametrize("numpy_path", [False, True])
def test_rod_gauss_values_are_the_rows_of_the_resultants(n_el, numpy_path, monkeypatch):
    """The N, V, M rows and midpoints state_of keeps, from the lean pass, are the rows of
    _rod_resultants' arrays bit for bit (compiled loop, and the NumPy kernel's fallback), new arrays."""
    from bendact_cli.mechanics.elements import _rod_kernel

    beam, xa, xb, Ra, Rb = _deformed_rod(n_el)
    if numpy_path:
        monkeypatch.setattr(_rod_kernel, "kernel", lambda: None)
    N, V, M, mid, fe = ta._rod_gauss_values(beam, xa, xb, Ra, Rb)
    sr, ref_fe = ta._rod_resultants(beam, xa, xb, Ra, Rb)
    assert fe.tobytes() == ref_fe.tobytes()
    for got, ref in ((N, sr["force"][0]), (V, sr["force"][1]), (M, sr["moment"][2]), (mid, sr["midpoint"][:2])):
        assert got.shape == ref.shape and got.tobytes() == np.ascontiguousarray(ref).tobytes()
        assert got.flags.c_contiguous and got.flags.writeable and not np.shares_memory(got, sr["force"])
        assert not np.shares_memory(got, xa) and not np.shares_memory(got, sr["midpoint"])
