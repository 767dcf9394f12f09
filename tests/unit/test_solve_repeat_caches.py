"""Per-model / per-pattern set-up kept across solves by solve_path (issue 14, goal 2): a kept value is the
one that would have been computed, and a changed input never reuses a stale one.

- the plain Newton fast path's kernel tuple (kept on the tangent pattern, keyed by the identities of the
  kernels, the solver choice, the assembly plan and maps, the held DoFs): another LINEAR_SOLVER or a new
  model builds its own;
- the internal forces of a path's first state (kept in the model's cache, keyed by the state's bytes; only
  for groups that are frozen dataclasses and paths without parameters): another start state, a model with
  a non-frozen group are measured afresh;
- the prescribed frames at t (kept with the frames' travel) and the iterates handed over as blocks
  (``record.states``: the history's curve lengths).
Each case compares the repeated solve with the solve of a fresh copy of the model (nothing kept), bit for bit.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics.solvers import bordered as bo  # noqa: E402
from bendact_cli.mechanics.solvers import newton as nw  # noqa: E402
from bendact_cli.mechanics.solvers.newton import solve_newton  # noqa: E402


def _fresh(model):
    return model.with_loads(model.nodal_loads)   # a new Model of the same data: nothing kept


def _same(a, b):
    assert a.iterations == b.iterations and a.status == b.status and a.message == b.message
    assert a.x.tobytes() == b.x.tobytes() and a.frames.tobytes() == b.frames.tobytes()
    assert a.reactions.tobytes() == b.reactions.tobytes()
    assert a.history.keys() == b.history.keys()
    for k in a.history:
        assert np.asarray(a.history[k]).tobytes() == np.asarray(b.history[k]).tobytes(), k


CASES = [("elastica6", lambda: clamped_arc_model(6, L_ELASTICA), {}),
         ("elastica40", lambda: clamped_arc_model(40, L_ELASTICA), {}),
         ("bathe8", lambda: bathe_model(8), {"load_steps": (0.5, 0.75, 1.0)}),
         ("bathe4-3", lambda: bathe_model(4), {"load_steps": 3, "stability": "off"})]


def _m(m):
    return m[0] if isinstance(m, tuple) else m


@pytest.mark.parametrize("name, make, kw", CASES)
def test_repeated_solves_equal_fresh_ones(name, make, kw):
    model = _m(make())
    first = solve_newton(model, record_energy=False, **kw)
    again = solve_newton(model, record_energy=False, **kw)
    ref = solve_newton(_fresh(model), record_energy=False, **kw)
    _same(first, ref)
    _same(again, ref)
    # the energies' record (a record without ``states``: one call per iterate) gives the same curve lengths
    with_energy = solve_newton(model, **kw)
    assert np.array_equal(with_energy.history["curve_length"], ref.history["curve_length"])


def test_start_forces_follow_the_start_state():
    """A model solved from its positions, then from moved positions, then again: each equals the fresh
    model's solve from that start (the kept forces of the first start are not those of the second)."""
    model = clamped_arc_model(10, L_ELASTICA)
    x0, F0 = model.positions, model.frames
    x1 = x0.copy()
    x1[1, 1:-1] += 0.01 * np.sin(np.linspace(0.0, np.pi, x0.shape[1]))[1:-1]
    for x in (x0, x1, x0, x1):
        got = solve_newton(model, x, F0, record_energy=False)
        ref = solve_newton(_fresh(model), x, F0, record_energy=False)
        _same(got, ref)
    key, out = model._cache["start_forces"]
    assert key[0] != x0.tobytes()   # (the latest start kept: the moved one, imposed)


def test_start_forces_not_kept_for_non_frozen_groups(monkeypatch):
    """A group that is no frozen dataclass (its data may change in place) is measured afresh each solve."""
    # (bitwise the general loop's numbers: the compiled loop on the pattern's LU, not its own band choice)
    monkeypatch.setattr(bo.banded, "COMPILED_CHOICE", False)
    model = clamped_arc_model(10, L_ELASTICA)
    wrapped = model.with_groups([bo.ParametricGroup(g) for g in model.groups])
    a = solve_newton(wrapped, record_energy=False)
    assert "start_forces" not in wrapped._cache
    _same(a, solve_newton(model, record_energy=False))
    calls = []
    orig = type(wrapped).internal_forces

    def counted(self, *args, **kw):
        calls.append(1)
        return orig(self, *args, **kw)

    mp = pytest.MonkeyPatch()
    mp.setattr(type(wrapped), "internal_forces", counted)
    try:
        counts = []
        for m in (wrapped, wrapped, model, _fresh(model)):
            calls.clear()
            solve_newton(m, record_energy=False)
            counts.append(len(calls))
    finally:
        mp.undo()
    # the wrapped model measures its start afresh each time (the same count twice, the general loop's);
    # the plain model's repeated solve takes its kept start forces (one call fewer than a fresh copy's:
    # none with the compiled loop, whose iterates do not call Model.internal_forces)
    assert counts[0] == counts[1] >= 1 and "start_forces" not in wrapped._cache
    assert counts[2] == counts[3] - 1


@pytest.mark.parametrize("solver", ["lu", "banded"])
def test_plain_kernels_follow_the_solver(monkeypatch, solver):
    """The fast path's kernel tuple kept on the pattern is rebuilt when the solver choice changes."""
    model = clamped_arc_model(12, L_ELASTICA)
    solve_newton(model, record_energy=False)
    monkeypatch.setattr(nw, "LINEAR_SOLVER", solver)
    got = solve_newton(model, record_energy=False)
    ref = solve_newton(_fresh(model), record_energy=False)
    _same(got, ref)
    pat = nw._Pattern.of(model, model.free_dofs())
    kept = pat.__dict__.get("_plain_lean")
    if kept is not None and kept[1] is not None:
        assert kept[0][4] == nw._method(pat)
        assert (kept[1][7] is None) == (nw._method(pat) == "dense")


def test_curve_lengths_of_blocks():
    """_curve_lengths over states and blocks of states = over the states one by one."""
    model = clamped_arc_model(8, L_ELASTICA)
    rng = np.random.default_rng(3)
    states = [model.positions + 0.01 * rng.standard_normal(model.positions.shape) for _ in range(7)]
    ref = nw._curve_lengths(model, states)
    mixed = [states[0], np.array(states[1:4]), states[4], np.array(states[5:])]
    assert nw._curve_lengths(model, mixed).tobytes() == ref.tobytes()
    # (and the definition, state by state: its own order of summation, to round-off)
    np.testing.assert_allclose(ref, [model.curve_length(x) for x in states], rtol=1e-14)


def test_group_data_kept_for_frozen_rods_only():
    """_plain_kernel.group_data: a plan of frozen rod groups returns its build again without comparing; a
    plan with an axial group (its pass's arrays derived per call) still compares them, and rebuilds when
    they are other objects."""
    from bendact_cli.mechanics import _assembly_kernel as asm
    from bendact_cli.mechanics.solvers import _plain_kernel as pk
    from bendact_cli.mechanics.elements.truss import Truss

    if asm.kernels() is None or pk.kernels() is None:
        pytest.skip("numba off: no compiled loop")
    rods = clamped_arc_model(10, L_ELASTICA)
    solve_newton(rods, record_energy=False)
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_solve_setup_caches import _arch

    tied = _arch(8)
    solve_newton(tied, record_energy=False)
    for model, frozen in ((rods, True), (tied, False)):
        plan = model._assembly_plan()
        maps = nw._Pattern.of(model, model.free_dofs())._assembly_maps[1][0]
        d1 = pk.group_data(plan, maps, asm._KINDS, asm.ROD)
        assert pk.group_data(plan, maps, asm._KINDS, asm.ROD) is d1
        assert plan._plain_data[3] is frozen
        if not frozen:   # (other reference arrays of the bar: a new build)
            kinds = dict(asm._KINDS)
            kind, args = kinds[Truss]
            kinds[Truss] = (kind, lambda g: tuple(a.copy() if isinstance(a, np.ndarray) else a for a in args(g)))
            d2 = pk.group_data(plan, maps, kinds, asm.ROD)
            assert d2 is not d1 and all(np.array_equal(u, v) for u, v in zip(d2[0], d1[0]))


def _curve_lengths_fancy(model, X):
    """_curve_lengths' definition: fancy-indexed chords of every rod group, einsum, sqrt, add.reduce."""
    total = None
    for g in model.groups:
        if g.uses_rotations:
            nodes = np.asarray(g.nodes)
            d = X[:, :, nodes[1]] - X[:, :, nodes[0]]
            s = np.add.reduce(np.sqrt(np.einsum("kin,kin->kn", d, d)), axis=1)
            total = s if total is None else total + s
    return total


@pytest.mark.parametrize("n_el", [1, 2, 5, 10, 17, 40, 80])
@pytest.mark.parametrize("k", [1, 2, 3, 14, 40])
def test_curve_lengths_chain_slices_bitwise(n_el, k):
    """The chain's slices into an (m, k, 3)-ordered difference give the fancy-indexed chords' bits (rods
    that are a chain, and a model whose rod is numbered out of order)."""
    model = clamped_arc_model(n_el, L_ELASTICA)
    rng = np.random.default_rng(n_el + 100 * k)
    X = model.positions[None] + 0.3 * rng.standard_normal((k,) + model.positions.shape)
    assert nw._rod_chord_nodes(model)[0][2] == 0
    assert nw._curve_lengths(model, list(X)).tobytes() == _curve_lengths_fancy(model, X).tobytes()
    # elements numbered out of order, and a second rod group (not a chain from its first node): fancy
    # indexing, the same bits as the definition
    from types import SimpleNamespace
    n = model.n_nodes
    perm = rng.permutation(n - 1)
    other = SimpleNamespace(groups=[SimpleNamespace(uses_rotations=True, nodes=np.array([perm, perm + 1])),
                                    SimpleNamespace(uses_rotations=False, nodes=np.array([[0], [n - 1]])),
                                    SimpleNamespace(uses_rotations=True, nodes=np.array([[n - 1, 0], [0, n - 1]]))],
                            _cache={})
    assert [c[2] for c in nw._rod_chord_nodes(other)] == [0 if np.array_equal(perm, np.arange(n - 1)) else None, None]
    assert nw._curve_lengths(other, list(X)).tobytes() == _curve_lengths_fancy(other, X).tobytes()


def test_load_maxima_follow_the_loads():
    """The load maxima kept in the model's cache (keyed by the loads' bytes) follow other load steps and
    other load factors of the same model: each solve equals the fresh model's."""
    model = _m(bathe_model(4))
    for steps in ((0.5, 0.75, 1.0), (0.3, 1.0), 2, (0.5, 0.75, 1.0), (0.25, 0.5)):
        got = solve_newton(model, record_energy=False, load_steps=steps)
        _same(got, solve_newton(_fresh(model), record_energy=False, load_steps=steps))
    key, maxima = model._cache["load_maxima"]
    assert maxima == nw.load_maxima(np.frombuffer(key).reshape(model.nodal_loads.shape))
