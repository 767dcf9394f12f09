"""The fast path of plain Newton steps in bordered.solve_path (``plain_newton``) gives bitwise the iterates,
iteration counts, histories and reactions of the general loop (``PLAIN_NEWTON = False``), over a family
of models: the clamped elastica 4-80 elements (dense and band LU; 80: sparse, the general loop), the Bathe-Bolourchi bend 4/8/16
elements multi-step, unwatched (fast path) and watched (general loop), with and without numba."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model  # noqa: E402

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
         + [(f"bathe{n}-watched", lambda n=n: bathe_model(n), {"load_steps": BB}, False) for n in (4, 8)])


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
    # the fast path runs where it applies (numba on, no watch), and only there
    assert (used_fast > 0) == (covered and numba), used_fast
    _same(general, fast)
