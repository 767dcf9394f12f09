"""The compiled plain Newton loop's own dense / band LU choice (``banded.choose_compiled``, made in
``bordered.solve_path``'s ``plain_kernels``): the choice itself against the loop's measured costs, where it
is taken (only the compiled loop: not the Python path, not BENDACT_NO_NUMBA=1, not an explicit
LINEAR_SOLVER), and that the results move by round-off only against the dense LU (same iteration
counts, statuses and messages' kind, states to ~1e-12 of the span) over a family of models; the loop's
band LU gives bitwise the band LU of the general loop."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_assembly_kernel import cantilever3d, mixed  # noqa: E402
from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics._compiled import numba_disabled  # noqa: E402
from bendact_cli.mechanics.solvers import _plain_kernel as pk  # noqa: E402
from bendact_cli.mechanics.solvers import banded, bordered  # noqa: E402
from bendact_cli.mechanics.solvers import newton as newton_mod  # noqa: E402
from bendact_cli.mechanics.solvers.newton import _Pattern, solve_newton  # noqa: E402

COMPILED = importlib.util.find_spec("numba") is not None and not numba_disabled()
needs_compiled = pytest.mark.skipif(not COMPILED, reason="the compiled kernels are off for this run")
BB = (0.5, 0.75, 1.0)


def _band_plan(nf, b):
    i, j = np.nonzero(np.abs(np.subtract.outer(np.arange(nf), np.arange(nf))) <= b)
    return banded.BandPlan(nf, i, j)


# the loop's measured costs (benchmarks/bench_plain_lu.py, CPU µs, dense / band) and the choice: the band LU
# where it measured >= 20 % faster (banded.LOOP_BAND_MARGIN), the dense LU where it measured faster
@pytest.mark.parametrize("nf, b, dense_us, band_us, choice", [
    (27, 5, 5.68, 3.08, "banded"), (54, 11, 18.18, 10.12, "banded"), (150, 26, 140.03, 60.06, "banded"),
    (80, 17, 35.16, 18.34, "banded"), (36, 2, 8.34, 2.97, "banded"),
    (27, 26, 5.60, 6.44, "dense"), (12, 11, 1.40, 1.74, "dense"), (18, 17, 2.63, 3.25, "dense"),
    (36, 26, 8.39, 10.58, "dense"),
    (27, 11, 5.62, 4.63, "dense")])   # (band 18 % faster: inside the margin)
def test_choice_follows_the_measured_loop_costs(nf, b, dense_us, band_us, choice):
    plan = _band_plan(nf, b)
    assert (plan.kl, plan.ku) == (b, b)
    assert banded.choose_compiled(plan) == choice
    # the model within ~35 % of the measured figures
    assert banded.estimated_cost("loop_dense", nf, plan.nnz) == pytest.approx(dense_us, rel=0.35)
    assert banded.estimated_cost("loop_banded", nf, plan.nnz, b, b, 1) == pytest.approx(band_us, rel=0.35)


def test_the_wrappers_choice_is_unchanged():
    """The Python path's choice (banded.choose) keeps the dense LU where the loop takes the band LU."""
    for nf, b in ((27, 5), (40, 11), (54, 17)):
        plan = _band_plan(nf, b)
        assert banded.choose(plan, True) == "dense"
        assert banded.choose_compiled(plan) == "banded"
    assert banded.choose_compiled(banded.BandPlan(0, np.zeros(0, int), np.zeros(0, int))) == "dense"


def _loop_bands(monkeypatch):
    """The band flag (LOOP_INTS 'band') of every call of the compiled loop."""
    flags = []
    loop = pk.loop

    def spy(ns, *args):
        flags.append(int(args[pk.LOOP_ARGS.index("ia") - 1][pk.LOOP_INTS.index("band")]))
        return loop(ns, *args)

    monkeypatch.setattr(pk, "loop", spy)
    return flags


@needs_compiled
def test_the_loop_takes_its_choice_only_where_it_runs(monkeypatch):
    model = clamped_arc_model(10, L_ELASTICA)
    pat = _Pattern.of(model, model.free_dofs())
    assert pat.solver == "dense" and banded.choose_compiled(pat.band_plan) == "banded"
    flags = _loop_bands(monkeypatch)
    solve_newton(model, record_energy=False)
    assert flags and set(flags) == {1}
    # switched off, or an explicit LINEAR_SOLVER: the pattern's dense LU
    for attr, value in (("COMPILED_CHOICE", False), ("LINEAR_SOLVER", "lu")):
        with monkeypatch.context() as mp:
            mp.setattr(banded if attr == "COMPILED_CHOICE" else newton_mod, attr, value)
            del flags[:]
            solve_newton(model, record_energy=False)
            assert flags and set(flags) == {0}, attr
    # a pattern whose loop costs favour the dense LU keeps it: a 2-element spatial cantilever (12 DoFs, b 11)
    # and the 4-element Bathe bend (24 DoFs, b 11: inside the margin)
    assert banded.choose_compiled(_Pattern.of(_m(bathe_model(4)), _m(bathe_model(4)).free_dofs()).band_plan) == "dense"
    small = cantilever3d(2)
    assert banded.choose_compiled(_Pattern.of(small, small.free_dofs()).band_plan) == "dense"
    del flags[:]
    solve_newton(small, record_energy=False)
    assert flags and set(flags) == {0}


@needs_compiled
def test_without_numba_no_loop(monkeypatch):
    monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    flags = _loop_bands(monkeypatch)
    res = solve_newton(clamped_arc_model(10, L_ELASTICA), record_energy=False)
    assert res.status == 0 and flags == []


FAMILY = ([(f"elastica{n}", lambda n=n: clamped_arc_model(n, L_ELASTICA), {}) for n in (4, 10, 16, 40)]
          + [(f"bathe{n}-off", lambda n=n: bathe_model(n), {"load_steps": BB, "stability": "off"}) for n in (4, 8, 16)]
          + [(f"bathe{n}-watched", lambda n=n: bathe_model(n), {"load_steps": BB}) for n in (4, 8, 16)]
          + [("cantilever3d-6", lambda: cantilever3d(6), {"load_steps": 2}),
             ("cantilever3d-12", lambda: cantilever3d(12), {"load_steps": 3}),
             ("rod-struts-cables", lambda: mixed(12), {})])


def _m(m):
    return m[0] if isinstance(m, tuple) else m


#: a first attempt that wanders at a relative residual ~1 (slack cables) until the step is cut: its length
#: follows any round-off change (the general loop's band LU gives the same count as the compiled loop's)
CHAOTIC = {"rod-struts-cables"}


@needs_compiled
@pytest.mark.parametrize("name, make, kw", FAMILY, ids=[c[0] for c in FAMILY])
def test_roundoff_against_the_dense_lu(monkeypatch, name, make, kw):
    model = _m(make())
    with monkeypatch.context() as mp:
        mp.setattr(banded, "COMPILED_CHOICE", False)
        dense = solve_newton(model, record_energy=False, **kw)
    flags = _loop_bands(monkeypatch)
    own = solve_newton(model, record_energy=False, **kw)
    assert flags
    assert own.status == dense.status == 0
    if name in CHAOTIC:
        with monkeypatch.context() as mp:
            mp.setattr(newton_mod, "LINEAR_SOLVER", "banded")
            mp.setattr(bordered, "PLAIN_NEWTON", False)
            general_band = solve_newton(model, record_energy=False, **kw)
        assert set(flags) == {1} and own.iterations == general_band.iterations != dense.iterations
    else:
        assert own.iterations == dense.iterations
        assert len(own.history["residual_norm"]) == len(dense.history["residual_norm"])
    span = float(np.ptp(dense.x, axis=1).max())
    assert np.abs(own.x - dense.x).max() <= 1e-11 * span
    assert np.abs(own.frames - dense.frames).max() <= 1e-11
    if set(flags) == {0}:   # (the loop kept the dense LU: the same bits)
        assert np.array_equal(own.x, dense.x)


@needs_compiled
@pytest.mark.parametrize("n", [10, 16, 24])
def test_the_loops_band_lu_is_the_general_loops(monkeypatch, n):
    """Unwatched plain steps: the compiled loop's band LU gives bitwise the general loop's band LU
    (LINEAR_SOLVER = "banded", PLAIN_NEWTON off)."""
    model = clamped_arc_model(n, L_ELASTICA)
    flags = _loop_bands(monkeypatch)
    own = solve_newton(model, record_energy=False, stability="off")
    assert flags and set(flags) == {1}
    monkeypatch.setattr(newton_mod, "LINEAR_SOLVER", "banded")
    monkeypatch.setattr(bordered, "PLAIN_NEWTON", False)
    general = solve_newton(model, record_energy=False, stability="off")
    assert own.iterations == general.iterations
    assert np.array_equal(own.x, general.x) and np.array_equal(own.frames, general.frames)
    assert np.array_equal(own.history["residual_norm"], general.history["residual_norm"])
