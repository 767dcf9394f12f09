"""The per-path / per-stage reuse of the staged engine (issue 14): what is kept must be what would have
been recomputed.

- Model.nodal_stiffness keeps the element estimates of frozen groups across Models (by identity,
  through a weak reference) but not of groups that change (ParametricGroup wrappers), and a new group
  (``dataclasses.replace``) is a miss;
- characteristic_length (one gather over all groups) = the mean of the per-group chords;
- Perpendicular / Combination ``add_gradient`` = ``gradient`` (the bordered G is filled in place);
- solve_path's internal-force memo and the watch's start tangent: reactions equal those evaluated
  afresh at the returned state, on watched and unwatched paths, planar and 3-D, with and without
  prescribed motion.
"""

from __future__ import annotations

import gc
from dataclasses import replace

import numpy as np
import pytest

from bendact_cli.mechanics import model as mdl
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, arc_rod, straight_rod
from bendact_cli.mechanics.solvers.bordered import (BorderedPath, Combination, ParametricGroup, Perpendicular,
                                                    RiseToSpan, solve_path)

SEC = BeamSection.from_properties(E=25e9, G=10e9, A=3e-4, AQ2=2.5e-4, AQ3=2.5e-4, J=2e-9, I2=1e-9, I3=1e-9)


def _fresh_nodal_stiffness(model):
    n = model.n_nodes
    total = np.zeros(6 * n)
    for g, idx in model._active():
        total += np.bincount(idx.ravel(), weights=np.asarray(g.nodal_stiffness(), float).ravel(), minlength=6 * n)
    return total.reshape(6, n)


def _arch_with_tie(n_el=8, span=4.0, EA=1e5, tie_stretch=0.999):
    x, F = arc_rod((0.5 * span, -1.0, 0.0), np.hypot(0.5 * span, 1.0), np.pi - np.arctan2(1.0, 0.5 * span),
                   np.arctan2(1.0, 0.5 * span), n_el)
    b = ModelBuilder()
    nodes = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([nodes[:-1], nodes[1:]]), SEC, x, F))
    b.add_group(Truss(np.array([[nodes[0]], [nodes[-1]]]), np.array([EA]), np.array([span * tie_stretch])))
    b.hold(int(nodes[0]), "translations")
    b.hold(int(nodes[-1]), ["uy", "uz"])
    return b.build()


def test_nodal_stiffness_cache_matches_fresh_and_follows_new_groups():
    model = _arch_with_tie()
    np.testing.assert_array_equal(model.nodal_stiffness(), _fresh_nodal_stiffness(model))
    # another Model of the same groups (a stage copy): the kept estimates, the same numbers
    again = model.with_loads(np.ones((6, model.n_nodes)))
    np.testing.assert_array_equal(again.nodal_stiffness(), _fresh_nodal_stiffness(model))
    # a new tie (replace: a new object) with another EA is not served from the cache
    tie = model.groups[1]
    stiffer = replace(tie, EA=10.0 * tie.EA)
    m2 = model.with_groups((model.groups[0], stiffer))
    np.testing.assert_array_equal(m2.nodal_stiffness(), _fresh_nodal_stiffness(m2))
    assert m2.nodal_stiffness()[0, 0] > model.nodal_stiffness()[0, 0]      # the tie's end node


def test_nodal_stiffness_of_a_parametric_group_follows_its_updates():
    nodes = np.array([[0], [1]])
    cable = Cable.cut(nodes, np.array([1e5]), np.array([1.0]), np.array([1e4]), "c")
    wrapper = ParametricGroup(cable)
    x = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]])
    F = np.repeat(np.eye(3)[:, :, None], 2, axis=2)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(wrapper)
    b.hold(0, "all")
    b.hold(1, ["uy", "uz", "wx", "wy", "wz"])
    model = b.build()
    k1 = model.nodal_stiffness()[0, 1]
    wrapper.update(replace(cable, rest_length=np.array([0.5])))     # set_parameters: shorter, stiffer
    assert model.nodal_stiffness()[0, 1] == pytest.approx(2.0 * k1)


def test_nodal_stiffness_cache_entry_dropped_with_its_group():
    g = Truss(np.array([[0], [1]]), np.array([3e5]), np.array([2.0]))
    mdl._group_nodal_stiffness(g)
    key = id(g)
    assert key in mdl._NODAL_K
    del g
    gc.collect()
    assert key not in mdl._NODAL_K or mdl._NODAL_K[key][0]() is not None


@pytest.mark.parametrize("n_el", [1, 5, 12])
def test_characteristic_length_is_the_mean_chord_of_all_groups(n_el):
    model = _arch_with_tie(n_el)
    chords = []
    for g in model.groups:
        nd = np.asarray(g.nodes)
        chords.append(np.linalg.norm(model.positions[:, nd[1]] - model.positions[:, nd[0]], axis=0))
    assert model.characteristic_length() == pytest.approx(float(np.mean(np.concatenate(chords))), rel=1e-15)


def test_add_gradient_equals_gradient():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(3, 10))
    F = rot.expm_so3(rng.normal(size=(3, 10)))
    p1, p2 = Perpendicular(1, 5), Perpendicular(3, 7, director=1)
    for tg in (p1, p2, Combination(((p1, 0.5), (p2, -0.5))),
               Combination(((p1, 0.25), (RiseToSpan(0, 9, 4), 1.5), (p2, -2.0)))):
        g = np.zeros((6, 10))
        tg.add_gradient(g, x, F)
        np.testing.assert_array_equal(g, tg.gradient(x, F))


def _reactions_afresh(path, res):
    model = path.model
    r = model.internal_forces(res.x, res.frames) - (path.loads_start + res.load_factor * (path.loads_end - path.loads_start))
    r[~model.held_dofs()] = 0.0
    return r


@pytest.mark.parametrize("case", ["cantilever_watched", "arch_watched", "arch_prescribed", "arch_3d_watched"])
def test_reactions_and_watch_start_match_a_fresh_evaluation(case):
    if case == "cantilever_watched":
        x, F = straight_rod((0, 0, 0), (2.0, 0, 0), 8)
        b = ModelBuilder()
        nodes = b.add_nodes(x, F)
        b.add_group(BeamGEM.stress_free(np.vstack([nodes[:-1], nodes[1:]]), SEC, x, F))
        b.hold(0, "all")
        b.hold(nodes, ["uz", "wx", "wy"])
        model = b.build()
        loads = np.zeros((6, model.n_nodes))
        loads[1, -1] = -20.0
    else:
        model = _arch_with_tie(10)
        if case == "arch_3d_watched":
            fixed = model.fixed.copy()
            fixed[3:, 0] = True                      # (the spin about the chord: no mechanism in 3-D)
            model = model.with_fixed(fixed)
        else:
            model = model.planar()
        loads = np.zeros((6, model.n_nodes))
        loads[1, 3:8] = -15.0
    if case == "arch_prescribed":
        end = model.n_nodes - 1
        fixed = model.fixed.copy()
        fixed[0, end] = True                     # the free end driven inwards by 2 cm along the path
        model = model.with_fixed(fixed).with_prescribed(
            positions={end: model.positions[:, end] + np.array([-0.02, 0.0, 0.0])})
    path = BorderedPath(model=model, loads_start=np.zeros_like(loads), loads_end=loads)
    res = solve_path(path, model.positions, model.frames)
    assert res.success, res.message
    np.testing.assert_array_equal(res.reactions, _reactions_afresh(path, res))
    # with a step hook (which sees the states: reactions evaluated afresh) the same numbers
    hooked = solve_path(path, model.positions, model.frames, on_step=lambda info: None)
    np.testing.assert_array_equal(hooked.reactions, res.reactions)
    # the same path with the watch off (no start tangent kept; the first correction from a one-column
    # solve, so equal to rounding): the same iterations and state
    off = solve_path(path, model.positions, model.frames, stability="off")
    assert off.iterations == res.iterations
    np.testing.assert_allclose(off.x, res.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(off.reactions, res.reactions, rtol=1e-9, atol=1e-9 * np.abs(res.reactions).max())


def test_watched_paths_from_one_start_reuse_its_tangent_with_the_same_numbers():
    """Load cases from one state (a staged analysis's load cases from "erected"): the second path takes
    the start's forces, tangent, inertia and LU of the first; the same numbers as with nothing kept."""
    from bendact_cli.mechanics.solvers import bordered as bo

    model = _arch_with_tie(10, tie_stretch=1.0).planar()   # stress free: the start is on every path
    cases = []
    for nodes, q in ((slice(3, 8), -3.0), (slice(1, 5), -5.0), (slice(2, 9), 2.0)):
        loads = np.zeros((6, model.n_nodes))
        loads[1, nodes] = q
        cases.append(BorderedPath(model=model.with_loads(loads), loads_start=np.zeros_like(loads), loads_end=loads))
    bo._WATCH_START[0] = None
    kept = [solve_path(p, model.positions, model.frames) for p in cases]
    assert bo._WATCH_START[0] is not None
    for path, res in zip(cases, kept):
        bo._WATCH_START[0] = None           # nothing kept: everything evaluated afresh
        fresh = solve_path(path, model.positions, model.frames)
        assert res.success and fresh.success
        assert res.iterations == fresh.iterations
        np.testing.assert_array_equal(res.x, fresh.x)
        np.testing.assert_array_equal(res.frames, fresh.frames)
        np.testing.assert_array_equal(res.reactions, fresh.reactions)
        np.testing.assert_array_equal(res.negative_eigenvalues, fresh.negative_eigenvalues)


def test_watch_start_not_kept_for_groups_that_can_change():
    from bendact_cli.mechanics.solvers import bordered as bo

    model = _arch_with_tie(6).planar()
    assert bo._watch_start_key(model, ~model.held_dofs(), model.positions, model.frames) is not None
    wrapped = model.with_groups((model.groups[0], ParametricGroup(model.groups[1])))
    assert bo._watch_start_key(wrapped, ~wrapped.held_dofs(), wrapped.positions, wrapped.frames) is None
    # another start state or another group object: another key
    k1 = bo._watch_start_key(model, ~model.held_dofs(), model.positions, model.frames)
    k2 = bo._watch_start_key(model, ~model.held_dofs(), model.positions + 1e-9, model.frames)
    other = model.with_groups((model.groups[0], replace(model.groups[1])))
    k3 = bo._watch_start_key(other, ~other.held_dofs(), other.positions, other.frames)
    assert not bo._same_key(k1, k2) and not bo._same_key(k1, k3) and bo._same_key(k1, k1)
