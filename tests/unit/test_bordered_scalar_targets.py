"""The bordered solver's targets in scalars (issue 14): rise-to-span and perpendicularity values and
gradients, and the bordered G over the free DoFs, are the numbers of the 3-vector NumPy expressions
they replaced (written out here as the reference), bit for bit, on random states (large rotations,
targets sharing nodes, held DoFs dropped)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.solvers import bordered as bo
from bendact_cli.mechanics.solvers.bordered import Combination, Distance, Perpendicular, RiseToSpan


def _rise_ref(tg, x):
    e, u = np.asarray(tg.span_axis, float), np.asarray(tg.up, float)
    span = float((x[:, tg.b] - x[:, tg.a]) @ e)
    rise = float((x[:, tg.crown] - 0.5 * (x[:, tg.a] + x[:, tg.b])) @ u)
    return rise / span, span, e, u


def _rise_gradient_ref(tg, x):
    c, span, e, u = _rise_ref(tg, x)
    g = np.zeros((6, x.shape[1]))
    g[:3, tg.crown] += u / span
    g[:3, tg.a] += -0.5 * u / span + c * e / span
    g[:3, tg.b] += -0.5 * u / span - c * e / span
    return g


def _perp_ref(tg, x, F):
    d = x[:, tg.tip] - x[:, tg.rod_node]
    return float(d @ F[:, tg.director, tg.rod_node] / math.sqrt(d @ d))


def _perp_add_ref(tg, g, x, F, w=1.0):
    d = x[:, tg.tip] - x[:, tg.rod_node]
    ell = math.sqrt(d @ d)
    e = d / ell
    a = F[:, tg.director, tg.rod_node]
    gt = w * ((a - e * (e @ a)) / ell)
    g[:3, tg.tip] += gt
    g[:3, tg.rod_node] -= gt
    g[3, tg.rod_node] += w * (a[1] * e[2] - a[2] * e[1])
    g[4, tg.rod_node] += w * (a[2] * e[0] - a[0] * e[2])
    g[5, tg.rod_node] += w * (a[0] * e[1] - a[1] * e[0])


class _Pat:
    """The pattern's free-DoF numbering (newton._Pattern's idx6 and reduce) for a given held set."""

    def __init__(self, free6):
        n = free6.shape[1]
        self.n = n
        free_idx = np.flatnonzero(free6.T.ravel())      # node-major
        self.nf = free_idx.size
        self.idx6 = (free_idx % 6) * n + free_idx // 6

    def reduce(self, v6n):
        return np.take(v6n, self.idx6)

    def reduce_columns(self, v6nm):
        return v6nm.reshape(6 * self.n, -1)[self.idx6]


@pytest.mark.parametrize("seed", range(6))
def test_scalar_targets_are_the_vector_expressions(seed):
    rng = np.random.default_rng(seed)
    n = 12
    x = rng.normal(size=(3, n)) * 10.0 ** rng.uniform(-2, 2)
    F = rot.expm_so3(rng.normal(size=(3, n)) * 2.0)
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    rises = [RiseToSpan(0, 11, 5), RiseToSpan(2, 9, 4, span_axis=tuple(axis), up=(0.0, 0.0, 1.0)),
             RiseToSpan(1, 7, 7)]                         # (crown on an end: entries summed at one node)
    perps = [Perpendicular(3, 8), Perpendicular(5, 10, director=1), Perpendicular(8, 3, director=2)]
    for tg in rises:
        assert tg.value(x, F) == _rise_ref(tg, x)[0]
        np.testing.assert_array_equal(tg.gradient(x, F), _rise_gradient_ref(tg, x))
    for tg in perps:
        assert tg.value(x, F) == _perp_ref(tg, x, F)
        g = np.zeros((6, n))
        _perp_add_ref(tg, g, x, F)
        np.testing.assert_array_equal(tg.gradient(x, F), g)
    # the bordered G (m, nf) against the (6, n, m) route with its gather, held DoFs dropped
    targets = rises + perps + [Combination(((perps[0], 0.5), (perps[2], -0.5))),   # (shared nodes 3, 8)
                               Combination(((perps[1], 0.25), (rises[0], 1.5))), Distance(0, 6)]
    free6 = rng.random((6, n)) > 0.3
    pat = _Pat(free6)
    G6 = np.zeros((6, n, len(targets)))
    for k, tg in enumerate(targets):
        if isinstance(tg, Perpendicular):
            _perp_add_ref(tg, G6[:, :, k], x, F)
        elif isinstance(tg, RiseToSpan):
            G6[:, :, k] = _rise_gradient_ref(tg, x)
        elif isinstance(tg, Combination):
            for t, w in tg.terms:
                if isinstance(t, Perpendicular):
                    _perp_add_ref(t, G6[:, :, k], x, F, w)
                else:
                    G6[:, :, k] += w * _rise_gradient_ref(t, x)
        else:
            G6[:, :, k] = tg.gradient(x, F)
    ref = pat.reduce_columns(G6).T
    G = bo._target_gradients(tuple(targets), x, F, pat, 1.0)
    assert G.shape == ref.shape
    np.testing.assert_array_equal(G, ref)


@pytest.mark.parametrize("mutate", ["none", "x", "frames"])
def test_reactions_of_a_hooked_path_follow_a_hook_that_changes_the_state(mutate):
    """The reactions at the end come from the memo of the last iterate's internal forces only when the
    step hook left the state as it saw it; a hook that moves a node or turns a frame in place gets the
    reactions of the state returned (evaluated afresh)."""
    from bendact_cli.mechanics.elements.beam_gem import BeamGEM
    from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
    from bendact_cli.mechanics.solvers.bordered import BorderedPath, solve_path

    sec = BeamSection.from_properties(E=25e9, G=10e9, A=3e-4, AQ2=2.5e-4, AQ3=2.5e-4, J=2e-9, I2=1e-9, I3=1e-9)
    x, F = straight_rod((0, 0, 0), (2.0, 0, 0), 8)
    b = ModelBuilder()
    nodes = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([nodes[:-1], nodes[1:]]), sec, x, F))
    b.hold(0, "all")
    b.hold(nodes, ["uz", "wx", "wy"])
    model = b.build()
    loads = np.zeros((6, model.n_nodes))
    loads[1, -1] = -20.0
    path = BorderedPath(model=model, loads_start=np.zeros_like(loads), loads_end=loads)

    def hook(info):
        if mutate == "x":
            info.x[1, 1] += 1e-3          # (node 1: its move changes the support's element)
        elif mutate == "frames":
            info.frames[:, :, 1] = rot.expm_so3(np.array([0.0, 0.0, 1e-3])) @ info.frames[:, :, 1]

    res = solve_path(path, model.positions, model.frames, on_step=hook)
    assert res.success, res.message
    fresh = model.internal_forces(res.x, res.frames) - loads * res.load_factor
    fresh[~model.held_dofs()] = 0.0
    np.testing.assert_array_equal(res.reactions, fresh)
    if mutate != "none":   # (the change reaches the support's reaction: the test can tell them apart)
        plain = solve_path(path, model.positions, model.frames)
        assert not np.array_equal(plain.reactions, res.reactions)


def test_cached_axes_follow_the_fields():
    """RiseToSpan keeps its axes as float tuples (and Combination whether all its terms are
    perpendicularity targets) from construction: array axes, dataclasses.replace, pickling and a copy
    give the values of the fields; equality and hashing stay the fields'."""
    import copy
    import dataclasses
    import pickle

    rng = np.random.default_rng(5)
    x = rng.standard_normal((3, 6))
    x[0, 1] += 4.0
    F = rot.expm_so3(rng.standard_normal((3, 6)))
    a = RiseToSpan(0, 1, 2, np.array([1.0, 0.1, 0.0]) / np.hypot(1.0, 0.1), np.array([0.0, 0.0, 1.0]))
    b = dataclasses.replace(a, up=(0.0, 1.0, 0.0))
    for tg in (a, b, pickle.loads(pickle.dumps(b)), copy.deepcopy(a)):
        assert tg.value(x, F) == _rise_ref(tg, x)[0]
        assert np.array_equal(tg.gradient(x, F), _rise_gradient_ref(tg, x))
    assert RiseToSpan(0, 1, 2) == RiseToSpan(0, 1, 2) and hash(RiseToSpan(0, 1, 2)) == hash(RiseToSpan(0, 1, 2))
    p = Perpendicular(1, 3)
    c = Combination(((p, 0.5), (Perpendicular(2, 4), -0.5)))
    assert c._all_perpendicular and not Combination(((p, 1.0), (Distance(0, 5), 1.0)))._all_perpendicular
    assert pickle.loads(pickle.dumps(c))._all_perpendicular
    assert c.value(x, F) == float(0.5 * _perp_ref(p, x, F) + -0.5 * _perp_ref(Perpendicular(2, 4), x, F))
