"""The fast path of plain Newton steps in bordered.solve_path (``plain_newton``) gives bitwise the iterates,
iteration counts, histories and reactions of the general loop (``PLAIN_NEWTON = False``), over a family
of models: the clamped elastica 4-80 elements (dense and band LU; 80: sparse, the general loop), the Bathe-Bolourchi bend 4/8/16
elements multi-step, unwatched and watched (the trust-region guard), with and without numba."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_assembly_kernel import SECTION, cantilever3d, mixed  # noqa: E402
from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # noqa: E402
from bendact_cli.mechanics.model import ModelBuilder, straight_rod  # noqa: E402

from bendact_cli.mechanics.solvers import bordered  # noqa: E402
from bendact_cli.mechanics.solvers import newton as newton_mod  # noqa: E402
from bendact_cli.mechanics.solvers.newton import solve_newton  # noqa: E402

BB = (0.5, 0.75, 1.0)


def _model(m):
    return m[0] if isinstance(m, tuple) else m


def _solve(monkeypatch, model, plain, **kw):
    monkeypatch.setattr(bordered, "PLAIN_NEWTON", plain)
    calls = []
    bound = bordered._asm.bound_passes

    def counted(*a, **k):   # (only the fast path binds the passes: once per Newton step)
        calls.append(1)
        return bound(*a, **k)

    monkeypatch.setattr(bordered._asm, "bound_passes", counted)
    return solve_newton(model, record_energy=False, **kw), len(calls)


def _same(a, b):
    assert a.iterations == b.iterations and a.status == b.status
    assert np.array_equal(a.x, b.x) and np.array_equal(a.frames, b.frames)
    assert np.array_equal(a.reactions, b.reactions)
    assert a.history.keys() == b.history.keys()
    for k in a.history:
        assert np.array_equal(a.history[k], b.history[k], equal_nan=True), k


CASES = ([(f"elastica{n}", lambda n=n: clamped_arc_model(n, L_ELASTICA), {}, n < 80) for n in (4, 10, 16, 40, 80)]
         + [(f"elastica{n}-lu", lambda n=n: clamped_arc_model(n, L_ELASTICA), {"lu": True}, True) for n in (40,)]
         + [(f"bathe{n}-off", lambda n=n: bathe_model(n), {"load_steps": BB, "stability": "off"}, True)
            for n in (4, 8, 16)]
         + [(f"bathe{n}-watched", lambda n=n: bathe_model(n), {"load_steps": BB}, True) for n in (4, 8, 16)])


@pytest.mark.parametrize("numba", [True, False])
@pytest.mark.parametrize("name, make, kw, covered", CASES, ids=[c[0] for c in CASES])
def test_plain_newton_bitwise(monkeypatch, name, make, kw, covered, numba):
    if not numba:
        monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    kw = dict(kw)
    if kw.pop("lu", False):
        monkeypatch.setattr(newton_mod, "LINEAR_SOLVER", "lu")
    model = _model(make())
    general, used_general = _solve(monkeypatch, model, False, **kw)
    fast, used_fast = _solve(monkeypatch, model, True, **kw)
    assert general.status == 0
    assert used_general == 0
    # the fast path runs where it applies (numba on, dense assembly), and only there
    assert (used_fast > 0) == (covered and numba), used_fast
    _same(general, fast)


def _mechanism():
    x, F = straight_rod((0, 0, 0), (4, 0, 0), 4)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, 4, SECTION, 1.0))
    b.hold(0, "translations")            # a pin: the rod can still spin about it
    b.add_load(4, force=(0.0, 1.0, 0.0))
    return b.build()


class _SubRod(BeamGEM):
    """A subclass of the rod (no compiled pass registered for it: the general loop)."""


def _subclassed(n):
    m = cantilever3d(n)
    g = m.groups[0]
    return m.with_groups([_SubRod(**{f.name: getattr(g, f.name) for f in dataclasses.fields(g) if f.init})])


# (name, model, solve_newton options, whether the fast path runs with numba)
MORE = [("cantilever3d-6", lambda: cantilever3d(6), {"load_steps": 2}, True),
        ("cantilever3d-12-off", lambda: cantilever3d(12), {"load_steps": 3, "stability": "off"}, True),
        ("bathe8-capped", lambda: bathe_model(8), {"load_steps": BB, "max_iterations": 4}, True),  # cuts, line search
        ("mechanism", _mechanism, {}, True),                                   # singular start: status 2
        ("rod-struts-cables", lambda: mixed(12), {}, True),
        ("parametric-groups", lambda: mixed(12, wrap=True), {}, False),        # ParametricGroup: general loop
        ("subclassed-group", lambda: _subclassed(6), {"load_steps": 2}, False)]                     # no compiled pass: general loop


@pytest.mark.parametrize("numba", [True, False])
@pytest.mark.parametrize("name, make, kw, covered", MORE, ids=[c[0] for c in MORE])
def test_plain_newton_bitwise_more(monkeypatch, name, make, kw, covered, numba):
    if not numba and not covered:
        pytest.skip("the general loop on both sides (a slow FD tangent without numba)")
    if not numba:
        monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    model = _model(make())
    general, _ = _solve(monkeypatch, model, False, **kw)
    fast, used_fast = _solve(monkeypatch, model, True, **kw)
    assert (used_fast > 0) == (covered and numba), used_fast
    assert general.message == fast.message
    _same(general, fast)
