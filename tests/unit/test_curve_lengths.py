"""solve_newton's curve-length column (``newton._curve_lengths``): the compiled pass over chains of rod
elements (``_plain_kernel.chord_kernels``: einsum's squares, np.add.reduce's pairwise sum) gives the bits
of the NumPy code (einsum's order of the squares, the sum over the elements), over chains of 1-300 elements,
several chains, chains not starting at node 0, states of any scale; and the chain runs are kept per model."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
from test_ch3_formfinding import L_ELASTICA, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics.solvers import _plain_kernel as pk  # noqa: E402
from bendact_cli.mechanics.solvers import newton as nw  # noqa: E402


class _Group:
    uses_rotations = True

    def __init__(self, first, m):
        self.nodes = np.vstack([np.arange(first, first + m), np.arange(first + 1, first + m + 1)])


class _Model:
    def __init__(self, runs, n):
        self.groups = [_Group(f, m) for f, m in runs]
        self.n_nodes = n
        self._cache = {}


def _numpy(model, X, monkeypatch):
    with monkeypatch.context() as mp:
        mp.setenv("BENDACT_NO_NUMBA", "1")
        model._cache.clear()
        out = nw._curve_lengths(model, [X])
        model._cache.clear()
        return out


@pytest.mark.parametrize("runs, n", [([(0, 1)], 2), ([(0, 7)], 8), ([(0, 8)], 9), ([(0, 10)], 11),
                                      ([(0, 17)], 18), ([(0, 128)], 129), ([(0, 129)], 130), ([(3, 300)], 310), ([(0, 5000)], 5001),
                                      ([(0, 12), (13, 40), (60, 5)], 70)])
def test_compiled_chord_sums_are_the_numpy_bits(monkeypatch, runs, n):
    if pk.chord_kernels() is None:
        pytest.skip("numba off or missing: only the NumPy code runs")
    rng = np.random.default_rng(n)
    model = _Model(runs, n)
    for scale, k in ((1e-3, 6), (1.0, 1), (1.0, 2), (1e4, 14)):
        X = rng.standard_normal((k, 3, n)) * scale * 10.0 ** rng.uniform(-2, 2, (k, 3, n))
        fast = nw._curve_lengths(model, [X])
        assert (model._cache.get("curve_chain_runs") is not None) == (k >= 2)   # (one state: the NumPy code)
        ref = _numpy(model, X, monkeypatch)
        assert fast.tobytes() == ref.tobytes()


def test_states_and_blocks_and_models(monkeypatch):
    """Single states, blocks and a mix give the same column; a model whose rod is no chain takes the NumPy
    code (no runs); the elastica's iterates the numbers of model.curve_length."""
    m = clamped_arc_model(10, L_ELASTICA)
    rng = np.random.default_rng(2)
    X = m.positions[None] + 1e-2 * rng.standard_normal((5, 3, m.n_nodes))
    a = nw._curve_lengths(m, [X])
    b = nw._curve_lengths(m, list(X))
    c = nw._curve_lengths(m, [X[0], X[1:3], X[3], X[4:]])
    assert a.tobytes() == b.tobytes() == c.tobytes()
    assert np.allclose(a, [m.curve_length(x) for x in X], rtol=1e-14, atol=0)
    ref = _numpy(m, X, monkeypatch)
    assert a.tobytes() == ref.tobytes()
    other = _Model([(0, 4)], 5)
    other.groups[0].nodes = other.groups[0].nodes[:, ::-1].copy()   # (not a chain of increasing nodes)
    Y = rng.standard_normal((3, 3, 5))
    assert nw._chain_runs(other, nw._rod_chord_nodes(other)) is None
    d = np.linalg.norm(Y[:, :, other.groups[0].nodes[1]] - Y[:, :, other.groups[0].nodes[0]], axis=1).sum(axis=1)
    assert np.allclose(nw._curve_lengths(other, [Y]), d, rtol=1e-14)
