"""The per-solve set-up of the Newton path kept across solves (issue 14, goals 2 and 4): a kept value is
the value that would have been computed, and a changed model (new supports, targets, groups, state, a
parametric group updated) never reuses a stale one.

- Model.characteristic_length (compiled chord loop + pairwise sum over the count) = np.mean of the
  einsum chords, bit for bit, with and without the compiled kernels;
- Model.target_positions (the held targets kept per model) = the held translations set afresh;
- newton._translation_stiffness_max / roundoff_floor (kept per model and per set of frozen groups, a
  ParametricGroup counted as its current group) = the maximum of a fresh nodal stiffness, and follow
  new groups, new models and parametric updates;
- _Pattern.of (kept on the model): the same numbering as a new _Pattern, renewed for other supports and
  another DENSE_LIMIT;
- bordered._history (one conversion of the rows) = the column-by-column conversion;
- solve_newton on a model solved before (its kept pattern, Lc, floor, loads) = the first solve.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from bendact_cli.mechanics import _kinematics_kernel as kk
from bendact_cli.mechanics import model as mdl
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, arc_rod
from bendact_cli.mechanics.solvers import bordered as bo
from bendact_cli.mechanics.solvers import newton as nw
from bendact_cli.mechanics.solvers.newton import _Pattern, roundoff_floor, solve_newton

SEC = BeamSection.from_properties(E=25e9, G=10e9, A=3e-4, AQ2=2.5e-4, AQ3=2.5e-4, J=2e-9, I2=1e-9, I3=1e-9)


def _arch(n_el=8, span=4.0, EA=1e5, rise=1.0, tie=True):
    x, F = arc_rod((0.5 * span, -rise, 0.0), np.hypot(0.5 * span, rise), np.pi - np.arctan2(rise, 0.5 * span),
                   np.arctan2(rise, 0.5 * span), n_el)
    b = ModelBuilder()
    nodes = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([nodes[:-1], nodes[1:]]), SEC, x, F))
    if tie:
        b.add_group(Truss(np.array([[nodes[0]], [nodes[-1]]]), np.array([EA]), np.array([0.999 * span])))
    b.hold(int(nodes[0]), "translations")
    b.hold(int(nodes[-1]), ["uy", "uz"])
    b.add_load(int(nodes[n_el // 2]), force=(0.0, -50.0, 10.0))
    return b.build()


def _cantilever(n_el, length=2.0):
    """A clamped 3-D rod with an oblique tip load (large deflection)."""
    x = np.vstack([np.linspace(0.0, length, n_el + 1), np.zeros(n_el + 1), np.zeros(n_el + 1)])
    F = np.repeat(np.eye(3)[:, :, None], n_el + 1, axis=2)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.array([np.arange(n_el), np.arange(1, n_el + 1)]), SEC, x, F))
    b.hold(0, "all")
    b.add_load(n_el, force=(0.0, 2.0, 3.0))
    return b.build()


def _lc_reference(model):
    """np.mean of the einsum chords of all groups (the definition, computed afresh)."""
    nd = np.concatenate([np.asarray(g.nodes) for g in model.groups if np.asarray(g.nodes).shape[1]], axis=1)
    d = model.positions[:, nd[1]] - model.positions[:, nd[0]]
    lc = float(np.mean(np.sqrt(np.einsum("in,in->n", d, d))))
    return lc if lc > 0 else 1.0


def _kmax_reference(model):
    n = model.n_nodes
    total = np.zeros(6 * n)
    for g, idx in model._active():
        total += np.bincount(idx.ravel(), weights=np.asarray(g.nodal_stiffness(), float).ravel(), minlength=6 * n)
    return float(total.reshape(6, n)[:3].max(initial=0.0))


@pytest.mark.parametrize("n_el", [1, 3, 8, 17, 40])
@pytest.mark.parametrize("compiled", [True, False])
def test_characteristic_length_is_the_mean_chord_bit_for_bit(n_el, compiled, monkeypatch):
    if compiled and kk.kernels() is None:
        pytest.skip("numba not available")
    if not compiled:
        monkeypatch.setattr(mdl._kk, "kernels", lambda: None)
    for model in (_arch(n_el), _arch(n_el, tie=False), _arch(n_el, span=7.3, rise=0.2)):
        assert model.characteristic_length() == _lc_reference(model)
        # (kept: the same number again)
        assert model.characteristic_length() == _lc_reference(model)


def test_characteristic_length_of_a_changed_model_is_its_own():
    model = _arch(8)
    lc = model.characteristic_length()
    moved = model.with_state(2.0 * model.positions, model.frames)     # every chord doubled
    assert moved.characteristic_length() == _lc_reference(moved) == pytest.approx(2.0 * lc, rel=1e-14)
    fewer = model.with_groups(model.groups[:1])                        # the tie gone: another mean
    assert fewer.characteristic_length() == _lc_reference(fewer) != lc
    assert model.characteristic_length() == lc


def test_target_positions_follow_the_targets_of_each_model():
    model = _arch(6)
    x0 = model.positions + 0.01
    xt = model.target_positions(x0)
    np.testing.assert_array_equal(xt, x0)                  # no finite targets: the start as it is
    assert xt is not x0
    moved = model.with_prescribed(positions={0: (0.1, 0.2, 0.3), 6: (4.0, 0.5, np.nan)})
    xm = moved.target_positions(x0)
    # held translations with a finite target take it (node 6 holds uy, uz only: ux keeps its start,
    # uz has no finite target), everything else keeps the start
    expect = x0.copy()
    expect[:, 0] = (0.1, 0.2, 0.3)
    expect[1, 6] = 0.5
    np.testing.assert_array_equal(xm, expect)
    np.testing.assert_array_equal(moved.target_positions(x0), expect)   # kept: the same again
    np.testing.assert_array_equal(model.target_positions(x0), x0)      # the first model unchanged
    xm[:, 0] = 9.0                                                      # the caller's copy
    np.testing.assert_array_equal(moved.target_positions(x0), expect)


def test_stiffness_max_and_floor_follow_new_groups_and_models():
    model = _arch(8)
    k = nw._translation_stiffness_max(model)
    assert k == _kmax_reference(model)
    floor = roundoff_floor(model, model.positions)
    assert floor == 10.0 * nw._EPS * k * max(float(np.abs(model.positions).max()), model.characteristic_length())
    # another model of the same groups (a stage copy) shares the value
    again = model.with_loads(np.zeros((6, model.n_nodes)))
    assert nw._translation_stiffness_max(again) == k
    # a stiffer tie (a new group): a new maximum, on the new model and after returning to the first
    tie = model.groups[1]
    stiff = model.with_groups((model.groups[0], replace(tie, EA=1e4 * tie.EA)))
    k2 = nw._translation_stiffness_max(stiff)
    assert k2 == _kmax_reference(stiff) > k
    assert roundoff_floor(stiff, stiff.positions) > floor
    assert nw._translation_stiffness_max(model) == k
    # states far from the origin raise the floor (|x|max), the stiffness stays
    far = model.with_state(model.positions + 1e3, model.frames)
    assert nw._translation_stiffness_max(far) == k
    assert roundoff_floor(far, far.positions) == pytest.approx(floor * (np.abs(far.positions).max() /
                                                                        max(np.abs(model.positions).max(), model.characteristic_length())))


def test_stiffness_max_of_a_parametric_group_follows_its_updates():
    model0 = _arch(6)
    tie = model0.groups[1]
    cable = Cable.cut(np.asarray(tie.nodes), np.array([1e5]), np.array([3.9]), np.array([1e4]), "c")
    wrapper = bo.ParametricGroup(cable)
    model = model0.with_groups((model0.groups[0], wrapper))
    k1 = nw._translation_stiffness_max(model)
    assert k1 == _kmax_reference(model)
    assert nw._translation_stiffness_max(model) == k1            # kept while the current group is the same
    wrapper.update(replace(cable, EA=np.array([1e9])))           # set_parameters: a stiffer current group
    k2 = nw._translation_stiffness_max(model)
    assert k2 == _kmax_reference(model) > k1
    wrapper.update(cable)
    assert nw._translation_stiffness_max(model) == k1
    # the tangent wrapper of planar groups counts as its group too
    wrapped = model.with_groups((bo.ActiveDofTangent(model0.groups[0], np.arange(12)), wrapper))
    assert nw._translation_stiffness_max(wrapped) == _kmax_reference(wrapped) == k1


def test_stiffness_max_of_non_frozen_groups_is_evaluated_at_every_call():
    class Spring:   # a duck-typed group whose stiffness may change in place
        name = "spring"
        uses_rotations = False

        def __init__(self, k):
            self.nodes = np.array([[0], [1]])
            self.k = k

        def end_forces(self, xa, xb, Ra, Rb):
            d = xb - xa
            return np.vstack([-self.k * d, np.zeros_like(d), self.k * d, np.zeros_like(d)])

        def nodal_stiffness(self):
            return np.full((12, 1), self.k)

    s = Spring(10.0)
    b = ModelBuilder()
    b.add_nodes(np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0]]), np.repeat(np.eye(3)[:, :, None], 2, axis=2))
    b.add_group(s)
    b.hold(0, "all")
    model = b.build()
    assert nw._translation_stiffness_max(model) == 10.0
    s.k = 30.0
    assert nw._translation_stiffness_max(model) == 30.0


def test_pattern_kept_on_the_model_and_renewed_for_other_supports_and_limits(monkeypatch):
    model = _arch(8)
    free = model.free_dofs()
    p1 = _Pattern.of(model, free)
    assert _Pattern.of(model, free) is p1
    fresh = _Pattern(model, free)
    assert p1.nf == fresh.nf and p1.dense == fresh.dense
    np.testing.assert_array_equal(p1.idx6, fresh.idx6)
    # other supports: another model, another numbering
    fixed = model.fixed.copy()
    fixed[:3, 4] = True
    held = model.with_fixed(fixed)
    p2 = _Pattern.of(held, held.free_dofs())
    assert p2 is not p1 and p2.nf == p1.nf - 3
    np.testing.assert_array_equal(p2.idx6, _Pattern(held, held.free_dofs()).idx6)
    # a writable free-DoF array (the caller may change it) is not kept
    mine = np.array(free)
    assert _Pattern.of(model, mine) is not _Pattern.of(model, mine)
    # another DENSE_LIMIT: a pattern of the other assembly format
    monkeypatch.setattr(nw, "DENSE_LIMIT", 3)
    p3 = _Pattern.of(model, free)
    assert p3 is not p1 and not p3.dense and p1.dense


def _history_reference(rows, negative_marks, negative, extra):
    cols = list(zip(*rows)) if rows else [()] * len(bo._COLUMNS)
    out = {k: np.asarray(c if rows else []) for k, c in zip(bo._COLUMNS, cols)}
    if negative:
        neg = np.full(len(rows), np.nan) if rows else np.asarray([])
        for i, c in negative_marks:
            neg[i] = c
        out["negative_eigenvalues"] = neg
    for k, v in extra.items():
        out[k] = np.asarray(v)
    return out


@pytest.mark.parametrize("rows", [
    [],
    [(0, 0.5, 1e-3, 0.0, 0.0)],
    [(0, 0.25, np.inf, 0.0, 0.0), (1, 0.25, nw._AtFloor(1e-17), 2e-12, 0.5), (1, np.float64(0.5), np.nan, 0.0, 1.0),
     (3, 1.0, 1e-11, -0.0, 0.1)],
])
def test_history_columns_equal_the_column_conversion(rows):
    marks = [(len(rows) - 1, 2)] if rows else []
    extra = {"curve_length": [1.0] * len(rows)}
    for negative in (True, False):
        got = bo._history(rows, marks, negative, extra)
        ref = _history_reference(rows, marks, negative, extra)
        assert list(got) == list(ref)
        for k in ref:
            assert got[k].dtype == ref[k].dtype and got[k].shape == ref[k].shape, k
            assert got[k].tobytes() == ref[k].tobytes(), k


def test_a_model_solved_again_gives_the_same_result():
    """The second solve of a model reuses its pattern, Lc, floor, targets and zero loads: the same bits."""
    for kw in ({}, {"load_steps": (0.3, 0.7, 1.0)}, {"load_steps": 2, "stability": "off"}):
        model = _cantilever(10)
        loads = model.nodal_loads.copy()
        first = solve_newton(model, record_energy=False, **kw)
        second = solve_newton(model, record_energy=False, **kw)
        assert first.success and second.success
        assert first.iterations == second.iterations and first.message == second.message
        for a, b in ((first.x, second.x), (first.frames, second.frames), (first.reactions, second.reactions)):
            assert a.tobytes() == b.tobytes()
        assert list(first.history) == list(second.history)
        for k in first.history:
            assert np.asarray(first.history[k]).tobytes() == np.asarray(second.history[k]).tobytes(), k
        # the model's loads are not changed by the solves (the path reads them as its end loads)
        assert model.nodal_loads.tobytes() == loads.tobytes()


def test_floor_follows_the_state_it_is_taken_at():
    model = _cantilever(6)
    x = model.positions
    f1 = roundoff_floor(model, x)
    assert roundoff_floor(model, x) == f1
    x2 = x + 50.0    # farther from the origin: a larger |x|max, a larger floor
    f2 = roundoff_floor(model, x2)
    k = nw._translation_stiffness_max(model)
    assert f2 == 10.0 * nw._EPS * k * float(np.abs(x2).max()) > f1
    x3 = x.copy()
    x3[0, -1] = 7.0                     # one entry changed in a copy of equal shape
    assert roundoff_floor(model, x3) == 10.0 * nw._EPS * k * 7.0
    assert roundoff_floor(model, x) == f1


def _twisted_rod(n_el=8, twist=0.4):
    """A rod clamped at node 0 whose end node is driven to a twisted frame and a shorter chord."""
    from bendact_cli.mechanics import rotations as rot
    model = _cantilever(n_el)
    end = rot.rotation_about_axis((1.0, 0.0, 0.0), twist) @ rot.rotation_about_axis((0.0, 0.0, 1.0), 0.3)
    fixed = model.fixed.copy()
    fixed[:, n_el] = True
    return model.with_fixed(fixed).with_prescribed(positions={n_el: (1.8, 0.2, 0.0)}, frames={n_el: end})


def test_frame_travel_kept_per_start_frames():
    """A model solved from two starts (the prescribed frames' travel, kept for the first, is taken afresh
    for the second): each result equals that of a fresh copy of the model from the same start."""
    from bendact_cli.mechanics import rotations as rot
    model = _twisted_rod()
    F0 = model.frames
    F1 = np.einsum("ij,jkn->ikn", rot.rotation_about_axis((0.0, 0.0, 1.0), 0.05), F0)
    for start in (F0, F1, F0):
        got = solve_newton(model, model.positions, start, record_energy=False, load_steps=2)
        fresh = model.with_loads(model.nodal_loads)          # a new Model: nothing kept
        ref = solve_newton(fresh, fresh.positions, start, record_energy=False, load_steps=2)
        assert got.success and ref.success, (got.message, ref.message)
        assert got.iterations == ref.iterations and got.message == ref.message
        assert got.x.tobytes() == ref.x.tobytes() and got.frames.tobytes() == ref.frames.tobytes()
        assert got.reactions.tobytes() == ref.reactions.tobytes()
    # the two starts end at the same prescribed end frame, reached along different travels
    r0 = solve_newton(model, model.positions, F0, record_energy=False, load_steps=2)
    r1 = solve_newton(model, model.positions, F1, record_energy=False, load_steps=2)
    np.testing.assert_allclose(r0.frames[:, :, -1], r1.frames[:, :, -1], atol=1e-12)
