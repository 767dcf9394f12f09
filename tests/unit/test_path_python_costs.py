"""solve_path's own Python (issue 14 goal 4, session 8): the shortcuts taken outside the compiled kernels give
the numbers of the lines they replace.

- a path whose start is already converged returns through the general loop's first iterate (no set-up of
  the plain fast path: no compiled loop call, no pattern entry built) with the fast path's row, record,
  state, reactions and message — compared with PLAIN_NEWTON off, over unwatched / watched / recorded paths;
- ``_abs_max`` (the targets' error max in scalars) = float(np.abs(c).max()), NaN / inf / -0.0 included;
- ``_held_motion`` (the watch's prescribed-motion test on the held translations' travel) =
  stability.prescribed_motion on a family of supports, motions and frame turns;
- ``_held_indices`` = np.flatnonzero of the masks; ``_Pattern.reduce`` = np.take for arrays and lists.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model  # noqa: E402

import importlib.util  # noqa: E402

from bendact_cli.mechanics._compiled import numba_disabled  # noqa: E402
from bendact_cli.mechanics.solvers import bordered  # noqa: E402
from bendact_cli.mechanics.solvers import stability as stab  # noqa: E402
from bendact_cli.mechanics.solvers.newton import _Pattern, solve_newton  # noqa: E402

# the fast path (and so its set-up, counted below) runs only with the compiled kernels
COMPILED = importlib.util.find_spec("numba") is not None and not numba_disabled()


def _same_result(a, b):
    assert a.message == b.message and a.iterations == b.iterations and a.status == b.status
    for u, v in ((a.x, b.x), (a.frames, b.frames), (a.reactions, b.reactions)):
        assert u.tobytes() == v.tobytes()
    assert list(a.history) == list(b.history)
    for k in a.history:
        u, v = np.asarray(a.history[k]), np.asarray(b.history[k])
        assert u.dtype == v.dtype and u.tobytes() == v.tobytes(), k


@pytest.mark.parametrize("case", ["elastica 10", "elastica 24", "bathe 8 watched", "bathe 8 off"])
@pytest.mark.parametrize("record_energy", [False, True])
def test_a_converged_start_skips_the_fast_path_set_up(monkeypatch, case, record_energy):
    kind, n = case.split()[0], int(case.split()[1])
    model = clamped_arc_model(n, L_ELASTICA) if kind == "elastica" else bathe_model(n)
    kw = {"stability": "off"} if case.endswith("off") else {}
    first = solve_newton(model, record_energy=False, **kw)
    assert first.success and first.iterations > 0
    # from the converged state: converged at the first iterate, on a fresh copy of the model (no cache)
    calls = {"loop": 0, "lean": 0}
    loop = bordered._pk.loop

    def counted(*a, **k):
        calls["loop"] += 1
        return loop(*a, **k)

    monkeypatch.setattr(bordered._pk, "loop", counted)
    again = model.with_groups(list(model.groups))
    fast = solve_newton(again, first.x, first.frames, record_energy=record_energy, **kw)
    assert fast.success and fast.iterations == 0 and len(fast.history["step"]) == 1
    assert calls["loop"] == 0   # (the compiled whole loop is not entered for a converged start)
    pat = _Pattern.of(again, again.free_dofs())
    assert "_plain_lean" not in pat.__dict__   # (nor the fast path's kernels built for it)
    # (the same numbers as the general loop: with the compiled kernels or without them)
    monkeypatch.setattr(bordered, "PLAIN_NEWTON", False)
    general = solve_newton(model.with_groups(list(model.groups)), first.x, first.frames,
                           record_energy=record_energy, **kw)
    _same_result(fast, general)
    # a start off equilibrium still takes the fast path (the shortcut is only for converged starts)
    monkeypatch.setattr(bordered, "PLAIN_NEWTON", True)
    solve_newton(model.with_groups(list(model.groups)), record_energy=False, **kw)
    assert (calls["loop"] > 0) == COMPILED


@pytest.mark.parametrize("c", [[1e-3], [1e-3, -2e-4], [-0.0, 0.0], [-0.0], [3.0, -np.inf, 1.0], [np.nan, 1.0],
                               [1.0, np.nan], [-np.nan], [1e-300, -1e308, 5.0, 2.0, -7.0]])
def test_abs_max_equals_numpy(c):
    c = np.array(c, float)
    got, ref = bordered._abs_max(c), float(np.abs(c).max())
    assert type(got) is float
    assert np.float64(got).tobytes() == np.float64(ref).tobytes() or (math.isnan(got) and math.isnan(ref))


def test_held_motion_equals_prescribed_motion():
    rng = np.random.default_rng(5)
    n = 9
    for trial in range(200):
        held6 = rng.random((6, n)) < rng.choice([0.0, 0.2, 1.0])
        x_start = rng.normal(size=(3, n))
        x_target = x_start.copy()
        kind = trial % 5
        if kind == 1:   # a held translation moves
            x_target += rng.normal(size=(3, n)) * 10.0 ** rng.uniform(-16, 0)
        elif kind == 2:  # a free translation moves (no prescribed motion)
            x_target[~held6[:3]] += 1.0
        elif kind == 3:  # NaN at a held translation (NumPy's comparison: False)
            x_target[0, 0] = np.nan
            held6[0, 0] = True
        Lc = float(10.0 ** rng.uniform(-3, 3)) if trial % 7 else 0.0
        frames = rng.normal(size=(3, rng.integers(0, 3))) * (10.0 ** rng.uniform(-14, -10) if kind == 4 else 0.0)
        idx, _, _ = bordered._held_indices(object(), held6, np.zeros(n, bool))
        travel = x_target.take(idx) - x_start.take(idx)
        assert bordered._held_motion(travel, frames, Lc) == stab.prescribed_motion(x_start, x_target, held6, frames, Lc)


def test_held_indices_and_reduce_equal_numpy():
    rng = np.random.default_rng(2)
    for n in (1, 2, 11):
        held6 = rng.random((6, n)) < 0.4
        fh = rng.random(n) < 0.5
        idx, moves, fidx = bordered._held_indices(object(), held6, fh)
        assert idx.dtype == np.flatnonzero(held6[:3]).dtype
        assert np.array_equal(idx, np.flatnonzero(held6[:3])) and moves == bool(held6[:3].any())
        assert np.array_equal(fidx, np.flatnonzero(fh))
    model = clamped_arc_model(6, L_ELASTICA)
    pat = _Pattern.of(model, model.free_dofs())
    v = rng.normal(size=(6, model.n_nodes))
    for arg in (v, v.tolist(), np.asfortranarray(v), v.astype(np.float32)):
        got, ref = pat.reduce(arg), np.take(arg, pat.idx6)
        assert got.dtype == ref.dtype and got.tobytes() == ref.tobytes()
