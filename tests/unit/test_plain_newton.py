"""The fast path of plain Newton steps in bordered.solve_path (``plain_newton``) gives bitwise the iterates,
iteration counts, histories and reactions of the general loop (``PLAIN_NEWTON = False``), over a family
of models: the clamped elastica 4-80 elements (dense and band LU; 80: sparse, the general loop), the Bathe-Bolourchi bend 4/8/16
elements multi-step, unwatched and watched (the trust-region guard), with and without numba."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from test_assembly_kernel import SECTION, cantilever3d, mixed  # noqa: E402
from test_ch3_formfinding import L_ELASTICA, bathe_model, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics._compiled import numba_disabled  # noqa: E402
from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # noqa: E402
from bendact_cli.mechanics.model import ModelBuilder, straight_rod  # noqa: E402

from bendact_cli.mechanics.solvers import bordered  # noqa: E402
from bendact_cli.mechanics.solvers import newton as newton_mod  # noqa: E402
from bendact_cli.mechanics.solvers.newton import solve_newton  # noqa: E402

BB = (0.5, 0.75, 1.0)

# the compiled kernels can run in this session: numba installed and BENDACT_NO_NUMBA not set for the
# whole run (the "numba" cases set it themselves where they test the fallback)
COMPILED = importlib.util.find_spec("numba") is not None and not numba_disabled()
needs_compiled = pytest.mark.skipif(not COMPILED, reason="the compiled kernels are off for this run "
                                    "(BENDACT_NO_NUMBA=1 or numba missing): the fast path cannot run")


@pytest.fixture(autouse=True)
def _pattern_factorisation(monkeypatch):
    """Bitwise the general loop's numbers: the compiled loop on the pattern's factorisation (its own dense /
    band choice, banded.choose_compiled, a round-off change, is tested in test_plain_lu_choice.py)."""
    monkeypatch.setattr(bordered.banded, "COMPILED_CHOICE", False)


def _skip_without_compiled(numba):
    if numba and not COMPILED:
        pytest.skip("the compiled kernels are off for this run (BENDACT_NO_NUMBA=1 or numba missing)")


def _model(m):
    return m[0] if isinstance(m, tuple) else m


def _counting(monkeypatch):
    """Counters of the fast path's entries: ``bound`` (the per-iteration passes bound, once per step
    that runs an iteration in Python), ``loop`` (calls of the compiled whole loop, _plain_kernel)."""
    calls = {"bound": 0, "loop": 0}
    bound, loop = bordered._asm.bound_passes, bordered._pk.loop

    def counted_bound(*a, **k):
        calls["bound"] += 1
        return bound(*a, **k)

    def counted_loop(*a, **k):
        calls["loop"] += 1
        return loop(*a, **k)

    monkeypatch.setattr(bordered._asm, "bound_passes", counted_bound)
    monkeypatch.setattr(bordered._pk, "loop", counted_loop)
    return calls


def _solve(monkeypatch, model, plain, **kw):
    monkeypatch.setattr(bordered, "PLAIN_NEWTON", plain)
    calls = _counting(monkeypatch)
    res = solve_newton(model, record_energy=False, **kw)
    _solve.loops = calls["loop"]
    return res, calls["bound"] + calls["loop"]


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
    _skip_without_compiled(numba)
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
    # the fast path runs where it applies (numba on, dense assembly), and only there, and its
    # iterations run in the compiled whole loop
    assert (used_fast > 0) == (covered and numba), used_fast
    assert (_solve.loops > 0) == (covered and numba), _solve.loops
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
        ("mechanism-off", _mechanism, {"stability": "off"}, True),             # ... in the compiled loop
        ("bathe8-capped-off", lambda: bathe_model(8), {"load_steps": BB, "max_iterations": 4, "stability": "off"},
         True),
        ("rod-struts-cables", lambda: mixed(12), {}, True),
        ("parametric-groups", lambda: mixed(12, wrap=True), {}, False),        # ParametricGroup: general loop
        ("subclassed-group", lambda: _subclassed(6), {"load_steps": 2}, False)]                     # no compiled pass: general loop


#: cases whose fast-path iterations all stay in Python (a watched singular start: its first iteration)
NO_LOOP = {"mechanism"}


@pytest.mark.parametrize("numba", [True, False])
@pytest.mark.parametrize("name, make, kw, covered", MORE, ids=[c[0] for c in MORE])
def test_plain_newton_bitwise_more(monkeypatch, name, make, kw, covered, numba):
    if not numba and not covered:
        pytest.skip("the general loop on both sides (a slow FD tangent without numba)")
    _skip_without_compiled(numba)
    if not numba:
        monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    model = _model(make())
    general, _ = _solve(monkeypatch, model, False, **kw)
    fast, used_fast = _solve(monkeypatch, model, True, **kw)
    assert (used_fast > 0) == (covered and numba), used_fast
    assert (_solve.loops > 0) == (covered and numba and name not in NO_LOOP), (name, _solve.loops)
    assert general.message == fast.message
    _same(general, fast)


# ---- staged analyses: activation (bordered, general loop) then watched load cases (plain Newton steps of
# tied arches: rods, struts and cables, band LU on a non-natural numbering)
def _staged(monkeypatch, plain, make):
    from bendact_cli.design.tied_arch import tied_arch_stages
    from bendact_cli.mechanics.stages import run_stages

    monkeypatch.setattr(bordered, "PLAIN_NEWTON", plain)
    calls = _counting(monkeypatch)
    p, cases = make()
    s, stages, _ = tied_arch_stages(p, cases)
    return run_stages(s, stages), calls["loop"]


def _same_staged(a, b):
    assert a.status == b.status and a.message == b.message and len(a.states) == len(b.states)
    for sa, sb in zip(a.states, b.states):
        assert sa.name == sb.name and sa.iterations == sb.iterations and sa.steps == sb.steps
        assert sa.message == sb.message and sa.residual == sb.residual
        for u, v in ((sa.structure.positions, sb.structure.positions), (sa.structure.frames, sb.structure.frames),
                     (sa.reactions, sb.reactions), (sa.unknowns, sb.unknowns)):
            assert np.array_equal(u, v)
        assert np.array_equal(sa.negative_eigenvalues, sb.negative_eigenvalues)
        assert (sa.history or {}).keys() == (sb.history or {}).keys()
        for k in sa.history or {}:
            assert np.array_equal(sa.history[k], sb.history[k], equal_nan=True), (sa.name, k)


def _arch_case(key):
    import test_staged_vs_tied_arch as T

    make_p, make_cases = T.CASES[key]
    return lambda: (make_p(), make_cases())


def _ch6_genome(i):
    def make():
        import importlib.util

        root = Path(__file__).resolve().parents[2]
        spec = importlib.util.spec_from_file_location("bench_engine_ch6_", root / "benchmarks" / "bench_engine_ch6.py")
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        pr = mod.ch6_problems(3)[i]
        return pr.params, pr.load_cases
    return make


STAGED = [("table24", _arch_case("table24")), ("L5_n4_added_removed", _arch_case("L5_n4_added_removed")),
          ("ch6-genome0", _ch6_genome(0)), ("ch6-genome2", _ch6_genome(2))]


@needs_compiled
@pytest.mark.parametrize("name, make", STAGED, ids=[c[0] for c in STAGED])
def test_plain_newton_staged_bitwise(monkeypatch, name, make):
    general, loops_general = _staged(monkeypatch, False, make)
    fast, loops_fast = _staged(monkeypatch, True, make)
    assert general.success, general.message
    assert loops_general == 0 and loops_fast > 0, (loops_general, loops_fast)
    _same_staged(general, fast)


def test_plain_newton_staged_numpy(monkeypatch):
    """Without numba the staged load cases run the general loop (no compiled loop call)."""
    monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    res, loops = _staged(monkeypatch, True, _arch_case("table24"))
    assert res.success and loops == 0


# ---- the compiled loop's hand-over to the Python loop (the divergence test's merit, which the loop
# does not compute): forced at every iteration it would run, the iterates stay the same bits
@pytest.mark.parametrize("name, make, kw", [("elastica10", lambda: clamped_arc_model(10, L_ELASTICA), {}),
                                            ("elastica40-band", lambda: clamped_arc_model(40, L_ELASTICA), {}),
                                            ("bathe8-watched", lambda: bathe_model(8), {"load_steps": BB})])
@needs_compiled
def test_plain_newton_handoff(monkeypatch, name, make, kw):
    from bendact_cli.mechanics.solvers import _plain_kernel as pk

    model = _model(make())
    general, _ = _solve(monkeypatch, model, False, **kw)
    kinds = []
    loop = pk.loop

    def no_bound(ns, *args):   # (no max-norm bound: the loop hands over at its first iteration past 0)
        args = list(args)
        ia = args[pk.LOOP_ARGS.index("ia") - 1].copy()
        ia[pk.LOOP_INTS.index("has_lb0")] = 0
        args[pk.LOOP_ARGS.index("ia") - 1] = ia
        out = loop(ns, *args)
        kinds.append(int(out[0][pk.OUT_INTS.index("kind")]))
        return out

    monkeypatch.setattr(bordered, "PLAIN_NEWTON", True)
    monkeypatch.setattr(pk, "loop", no_bound)
    fast = solve_newton(model, record_energy=False, **kw)
    assert pk.HANDOFF in kinds, kinds
    _same(general, fast)


def test_dependency_stamp_follows_the_callees(tmp_path):
    """The closure value keying numba's cache of the whole loop changes when any file it calls into
    changes (its contents; not its modification time: a checkout of the same text keeps the cache), so a
    stale machine code is never loaded."""
    import os
    import shutil

    from bendact_cli.mechanics.solvers import _plain_kernel as pk

    src = Path(pk.__file__).resolve().parents[1]
    for rel in pk._DEPENDENCIES:
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(src / rel, tmp_path / rel)
    s0 = pk.dependency_stamp(tmp_path)
    assert s0 == pk.dependency_stamp(tmp_path) and s0 == pk.dependency_stamp(src)
    st = os.stat(tmp_path / pk._DEPENDENCIES[0])
    os.utime(tmp_path / pk._DEPENDENCIES[0], ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    assert pk.dependency_stamp(tmp_path) == s0
    for rel in pk._DEPENDENCIES:
        with open(tmp_path / rel, "a") as fh:
            fh.write("\n# an edit\n")
        s1 = pk.dependency_stamp(tmp_path)
        assert s1 != s0, rel
        s0 = s1


def test_loop_argument_names():
    import inspect

    from bendact_cli.mechanics.solvers import _plain_kernel as pk

    assert tuple(inspect.signature(pk._make_loop(0)).parameters) == pk.LOOP_ARGS[1:]
