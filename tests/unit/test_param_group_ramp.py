"""The parametric groups of a stage along its path (issue 14, helper bordfast2).

``_ParamState.group_at`` keeps the ramped arrays of the latest path parameter t and writes only the
unknowns' entries at each iterate; it must give the arrays of the full evaluation
(``_group_at_full``: ramp, writes, ``np.where`` of the force modes) bit for bit — also for unknowns whose
elements are partly in the other mode, repeated t, a new t, NaN / -0.0 entries and struts — and the kept
ramp must be dropped when the modes change. ``_solve_bordered`` keeps its band-or-dense choice per path in
``work``: the same solution as without the memo, and a new plan or m is estimated afresh.
"""

from __future__ import annotations

import numpy as np
import pytest

from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.elements.truss import Truss
from bendact_cli.mechanics.stages import _ParamState
from bendact_cli.mechanics.structure import Member


def _same(a, b):
    if a is None or b is None:
        return a is b
    return a.shape == b.shape and a.tobytes() == b.tobytes()


def _cable_state(rng, n_el=7):
    nodes = np.array([np.arange(n_el), np.arange(1, n_el + 1)])
    x = np.vstack([np.arange(n_el + 1.0), 0.1 * rng.standard_normal(n_el + 1), np.zeros(n_el + 1)])
    force = np.where(np.arange(n_el) % 3 == 0, 1e3 * (1 + np.arange(n_el)), np.nan)
    force[3] = -0.0                                   # a jack at -0.0 (its sign must survive)
    rest = np.where(np.isfinite(force), np.nan, 0.97 * np.ones(n_el))
    g = Cable(nodes, 4e6 * (1 + 0.1 * np.arange(n_el)), force, rest)
    return _ParamState(Member("c", "cable", g), x), x


def _check(ps, ts, mus):
    for t in ts:
        for mu in mus:
            a, b = ps.group_at(t, np.asarray(mu, float)), ps._group_at_full(t, np.asarray(mu, float))
            assert type(a) is type(b)
            assert _same(a.rest_length, b.rest_length)
            if isinstance(a, Cable):
                assert _same(a.prescribed_force, b.prescribed_force)
                np.testing.assert_array_equal(a.force_mode, b.force_mode)
            assert a is not b and a.rest_length is not ps.group_at(t, np.asarray(mu, float)).rest_length


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_cable_group_at_is_the_full_evaluation(seed):
    rng = np.random.default_rng(seed)
    ps, x = _cable_state(rng)
    ps.to_force_mode(np.array([1, 2]), x)            # jacks at their tension
    ps.to_length_mode(np.array([6]), x)              # a jack locked
    ps.f1[[0, 1]] = [5e3, 6e3]                       # ramped jack forces
    ps.L01[[4, 5]] = [0.9, 0.95]                     # ramped rest lengths
    ps.unknowns.append((0, np.array([0, 2]), np.array([1.0, 0.5]), "force"))
    ps.unknowns.append((1, np.array([4, 5, 0]), np.array([1.0, 2.0, 3.0]), "length"))   # 0: a jack (dropped)
    ps.unknowns.append((2, np.array([2, 2, 1]), np.array([2.0, 1.0, 1.0]), "force"))    # repeated element
    mus = [rng.standard_normal(3) * [1e3, 0.1, 1e3] + [4e3, 1.0, 2e3], [0.0, -0.0, np.nan], [1.0, 2.0, 3.0]]
    _check(ps, [0.0, 0.25, 0.25, 1.0, 0.5, 0.5, 1.0], mus)


def test_strut_group_at_is_the_full_evaluation():
    nodes = np.array([[0, 1, 2], [1, 2, 3]])
    x = np.vstack([np.arange(4.0), np.zeros(4), np.zeros(4)])
    g = Truss(nodes, 1e7, np.array([1.0, 0.99, 1.01]))
    ps = _ParamState(Member("s", "strut", g), x)
    ps.L01[:] = [0.9, 0.95, 1.0]
    ps.unknowns.append((0, np.array([1, 2]), np.array([1.0, 1.0]), "length"))
    _check(ps, [0.0, 0.3, 0.3, 1.0], [[0.98], [1.02]])


def test_mode_change_drops_the_kept_ramp():
    ps, x = _cable_state(np.random.default_rng(5))
    ps.unknowns.append((0, np.array([1, 4]), np.array([1.0, 1.0]), "force"))
    mu = np.array([2.5e3])
    g0 = ps.group_at(0.5, mu)                       # (elements 1, 4 in length mode: the write dropped)
    assert not np.isfinite(g0.prescribed_force[[1, 4]]).any()
    ps.to_force_mode(np.array([1, 4]), x)            # now jacks: the same t must see the new modes
    g1 = ps.group_at(0.5, mu)
    assert _same(g1.prescribed_force, ps._group_at_full(0.5, mu).prescribed_force)
    assert g1.prescribed_force[1] == 2.5e3 and g1.prescribed_force[4] == 2.5e3
    ps.to_length_mode(np.array([4]), x)
    _check(ps, [0.5], [mu])
    ps.unknowns.append((1, np.array([5]), np.array([1.0]), "length"))   # another unknown
    _check(ps, [0.5], [np.array([2.5e3, 0.93])])
    ps.f1 = ps.f1.copy()                             # a new end-force array
    ps.f1[0] = 7e3
    _check(ps, [0.5], [np.array([2.5e3, 0.93])])


@pytest.mark.parametrize("n", [8, 12, 16])
def test_block_elimination_choice_is_kept_per_path(monkeypatch, n):
    """The memo in ``work`` gives the solution of a fresh call (same bits) and one estimate per (plan,
    m): another m, or another plan, is estimated again (cantilevers of 12-120 elements: a dense K
    where the band LU or the whole dense LU wins)."""
    import sys
    from pathlib import Path

    from bendact_cli.mechanics.solvers import bordered as bo
    from bendact_cli.mechanics.solvers.newton import _Pattern

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from test_banded import cantilever

    calls = []
    orig = bo.block_elimination_pays

    def counted(plan, m):
        calls.append((plan, m))
        return orig(plan, m)

    monkeypatch.setattr(bo, "block_elimination_pays", counted)
    model = cantilever(n)
    pat = _Pattern(model, model.free_dofs())
    if pat.solver != "banded" or not pat.dense:
        pytest.skip("not a dense K solved by the band LU")
    other = _Pattern(cantilever(n), model.free_dofs())
    rng = np.random.default_rng(n)
    nf = pat.nf
    K = np.diag(np.linspace(1.0, 2.0, nf)) * 1e6 + 1e3 * rng.standard_normal((nf, nf)) * (
        np.abs(np.subtract.outer(np.arange(nf), np.arange(nf))) <= 6)
    K = np.where(np.abs(np.subtract.outer(np.arange(nf), np.arange(nf))) <= pat.band_plan.kl, K, 0.0)
    work = {}
    seq = [(pat, 1), (pat, 1), (pat, 2), (pat, 2), (other, 2), (pat, 1)]
    for p, m in seq:
        S, G = rng.standard_normal((nf, m)), 1e-2 * rng.standard_normal((m, nf))
        r, c = rng.standard_normal(nf), 1e-3 * rng.standard_normal(m)
        a = bo._solve_bordered(K, S, G, r, c, p, work)
        b = bo._solve_bordered(K, S, G, r, c, p, None)
        assert a.tobytes() == b.tobytes()
    # (with the memo: an estimate where the plan or m changed; without it: one every call)
    changes = sum(1 for k, (p, m) in enumerate(seq)
                  if k == 0 or p.band_plan is not seq[k - 1][0].band_plan or m != seq[k - 1][1])
    assert changes >= 3 and len(calls) == changes + len(seq)


# ---------------------------------------------------------------- targets' values and gradients compiled
def _random_state(rng, n):
    from bendact_cli.mechanics import rotations as rot

    x = rng.standard_normal((3, n)) * [[3.0], [1.0], [0.5]]
    x[0] += np.linspace(0.0, 8.0, n)
    F = rot.expm_so3(rng.standard_normal((3, n)) * 1.5)
    return x, F


def _targets(rng, n):
    from bendact_cli.mechanics.solvers.bordered import Combination, Perpendicular, RiseToSpan

    nodes = rng.permutation(n)
    p1 = Perpendicular(int(nodes[0]), int(nodes[1]))
    p2 = Perpendicular(int(nodes[2]), int(nodes[3]), director=int(rng.integers(3)))
    p3 = Perpendicular(int(nodes[1]), int(nodes[0]), director=2)          # sharing p1's nodes
    up = rng.standard_normal(3)
    return (RiseToSpan(0, n - 1, n // 2),
            RiseToSpan(int(nodes[4]), int(nodes[5]), int(nodes[4]), (0.0, 0.0, 1.0), tuple(up / np.linalg.norm(up))),
            p1, p2, Combination(((p1, 0.5), (p2, -0.5))), Combination(((p1, 1), (p3, 0.25), (p1, -0.75))))


@pytest.mark.parametrize("seed", range(6))
def test_compiled_target_pass_is_bitwise_the_python_one(seed):
    """_bordered_kernel.targets gives the targets' ``value`` and _target_gradients' G bit for bit (random
    states with large rotations, targets sharing nodes, held DoFs dropped, m = 1-6)."""
    from bendact_cli.mechanics.solvers import _bordered_kernel as bk
    from bendact_cli.mechanics.solvers import bordered as bo

    if bk.kernels() is None:
        pytest.skip("numba not installed (or BENDACT_NO_NUMBA=1)")
    rng = np.random.default_rng(seed)
    n = 9

    class Pat:   # (the pattern's three fields _target_gradients reads)
        pass

    pat = Pat()
    pat.n = n
    pat.idx6 = np.sort(rng.choice(6 * n, size=4 * n, replace=False))
    pat.nf = pat.idx6.size
    pat.reduce = lambda v6n: np.take(v6n, pat.idx6)
    free_pos = bo._free_positions(pat)
    tg_all = _targets(rng, n)
    for m in (1, 2, 3, len(tg_all)):
        targets = tuple(tg_all[k] for k in rng.choice(len(tg_all), size=m, replace=False))
        prog = bo._target_program(targets, n)
        assert prog is not None
        for _ in range(3):
            x, F = _random_state(rng, n)
            v, Gt = bk.kernels().targets(x, F, *prog, free_pos, pat.nf)
            ref_v = np.array([tg.value(x, F) for tg in targets])
            ref_G = bo._target_gradients(targets, x, F, pat, 1.0, free_pos)
            assert v.tobytes() == ref_v.tobytes()
            assert np.ascontiguousarray(Gt.T).tobytes() == np.ascontiguousarray(ref_G).tobytes()


def test_target_program_refuses_what_it_cannot_compile():
    from bendact_cli.mechanics.solvers import _bordered_kernel as bk
    from bendact_cli.mechanics.solvers import bordered as bo
    from bendact_cli.mechanics.solvers.bordered import Combination, Distance, Perpendicular, RiseToSpan

    if bk.kernels() is None:
        assert bo._target_program((RiseToSpan(0, 2, 1),), 3) is None
        return
    assert bo._target_program((RiseToSpan(0, 2, 1), Perpendicular(1, 2)), 3) is not None
    assert bo._target_program((), 3) is None
    assert bo._target_program((Distance(0, 1),), 3) is None                       # another kind
    assert bo._target_program((Combination(((Distance(0, 1), 1.0),)),), 3) is None
    assert bo._target_program((RiseToSpan(0, 5, 1),), 3) is None                 # a node out of range
    assert bo._target_program((Perpendicular(-1, 2),), 3) is None
    assert bo._target_program((Perpendicular(0, 2, director=3),), 3) is None

    class MyRise(RiseToSpan):   # (a subclass may have other numbers)
        pass

    assert bo._target_program((MyRise(0, 2, 1),), 3) is None
