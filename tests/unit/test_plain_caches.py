"""The fast path's set-up kept across the Models of a staged analysis (bordered.solve_path's
``plain_kernels``: the compiled loop's tuple, kept on the model's assembly plan, which the stage Models of
the same groups share through model._share_group_data): a stage Model solved after another of the same
groups reuses it (no rebuild), with bitwise the numbers of a fresh Model; and every input of it is a key —
another group, other supports (another held DoF set), changed reference arrays, DENSE_LIMIT, the solver
choice (LINEAR_SOLVER, the loop's own band choice) — so nothing stale is ever served."""

from __future__ import annotations

import dataclasses
import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "verification"))
from test_ch3_formfinding import L_ELASTICA, clamped_arc_model  # noqa: E402

from bendact_cli.mechanics import model as mdl  # noqa: E402
from bendact_cli.mechanics._compiled import numba_disabled  # noqa: E402
from bendact_cli.mechanics.elements.beam_gem import BeamGEM  # noqa: E402
from bendact_cli.mechanics.elements.truss import Truss  # noqa: E402
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, arc_rod  # noqa: E402
from bendact_cli.mechanics.solvers import _plain_kernel as pk  # noqa: E402
from bendact_cli.mechanics.solvers import banded  # noqa: E402
from bendact_cli.mechanics.solvers import newton as nw  # noqa: E402
from bendact_cli.mechanics.solvers.newton import solve_newton  # noqa: E402

pytestmark = pytest.mark.skipif(importlib.util.find_spec("numba") is None or numba_disabled(),
                                reason="the compiled kernels are off for this run: no fast path")

SEC = BeamSection.from_properties(E=25e9, G=10e9, A=3e-4, AQ2=2.5e-4, AQ3=2.5e-4, J=2e-9, I2=1e-9, I3=1e-9)


def _tied_arch(n_el=10, span=4.0, rise=1.0):
    """A spatial arch with a tie strut (a rod and an axial group: two kinds in the group data)."""
    x, F = arc_rod((0.5 * span, -rise, 0.0), np.hypot(0.5 * span, rise), np.pi - np.arctan2(rise, 0.5 * span),
                   np.arctan2(rise, 0.5 * span), n_el)
    b = ModelBuilder()
    nodes = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([nodes[:-1], nodes[1:]]), SEC, x, F))
    b.add_group(Truss(np.array([[nodes[0]], [nodes[-1]]]), np.array([1e5]), np.array([0.999 * span])))
    b.hold(int(nodes[0]), "all")
    b.hold(int(nodes[-1]), ["uy", "uz"])
    b.add_load(int(nodes[n_el // 2]), force=(0.0, -50.0, 10.0))
    return b.build()


MODELS = [("elastica10", lambda: clamped_arc_model(10, L_ELASTICA)), ("tied-arch", _tied_arch)]


def _fresh(model):
    """The same model with copies of its groups (the same arrays): its own plan, nothing kept."""
    return model.with_groups([dataclasses.replace(g) for g in model.groups])


def _kept(model):
    return model._assembly_plan().__dict__.get("_plain_lean")


def _same(a, b):
    assert a.status == b.status and a.iterations == b.iterations and a.message == b.message
    assert np.array_equal(a.x, b.x) and np.array_equal(a.frames, b.frames)
    assert np.array_equal(a.reactions, b.reactions)
    for k in a.history:
        assert np.array_equal(a.history[k], b.history[k], equal_nan=True), k


@pytest.fixture
def loops(monkeypatch):
    """The band flags of the compiled loop's calls."""
    flags = []
    loop = pk.loop

    def spy(ns, *args):
        flags.append(int(args[pk.LOOP_ARGS.index("ia") - 1][pk.LOOP_INTS.index("band")]))
        return loop(ns, *args)

    monkeypatch.setattr(pk, "loop", spy)
    return flags


def _stage(model, **change):
    """A stage Model of ``model``'s groups (model._share_group_data, as Structure.model does)."""
    m = model
    if "loads" in change:
        m = m.with_loads(change["loads"])
    if "fixed" in change:
        m = m.with_fixed(change["fixed"])
    if "groups" in change:
        m = m.with_groups(change["groups"])
    return mdl._share_group_data(m)


@pytest.mark.parametrize("name, make", MODELS, ids=[c[0] for c in MODELS])
def test_stages_of_the_same_groups_reuse_the_set_up(loops, name, make):
    base = mdl._share_group_data(make())
    r0 = solve_newton(base, record_energy=False)
    kept = _kept(base)
    assert r0.status == 0 and kept is not None and kept[4] is not None and loops
    for scale in (0.5, 1.5):   # (load cases of the same members: new Models, the same plan)
        stage = _stage(base, loads=scale * base.nodal_loads)
        assert stage._assembly_plan() is base._assembly_plan()
        del loops[:]
        res = solve_newton(stage, record_energy=False)
        assert loops and _kept(stage) is kept, "the stage rebuilt the kept set-up"
        _same(res, solve_newton(_fresh(stage), record_energy=False))


@pytest.mark.parametrize("name, make", MODELS, ids=[c[0] for c in MODELS])
def test_other_supports_are_a_new_key(loops, name, make):
    base = mdl._share_group_data(make())
    solve_newton(base, record_energy=False)
    kept = _kept(base)
    fixed = base.fixed.copy()
    fixed[:, 1] = True   # (the second node held too: another held DoF set, other free DoFs)
    stage = _stage(base, fixed=fixed)
    assert stage._assembly_plan() is base._assembly_plan()
    res = solve_newton(stage, record_energy=False)
    assert _kept(stage) is not kept
    _same(res, solve_newton(_fresh(stage), record_energy=False))
    # and back to the first supports: a new key again, the first numbers
    back = _stage(base, fixed=base.fixed.copy())
    _same(solve_newton(back, record_energy=False), solve_newton(_fresh(back), record_energy=False))


def test_held_dofs_by_value(loops):
    """A held array with the same identity but other values is never taken as the kept one (writeable
    arrays are kept as copies and compared by value)."""
    base = mdl._share_group_data(clamped_arc_model(10, L_ELASTICA))
    solve_newton(base, record_energy=False)
    kept = _kept(base)
    assert kept[2] is base.held_dofs() and not kept[2].flags.writeable


@pytest.mark.parametrize("name, make", MODELS, ids=[c[0] for c in MODELS])
def test_another_group_or_reference_arrays_are_a_new_plan(loops, name, make):
    base = mdl._share_group_data(make())
    solve_newton(base, record_energy=False)
    kept = _kept(base)
    g0 = base.groups[0]
    for groups in ([dataclasses.replace(g0, rest_length=np.asarray(g0.rest_length) * 1.002)] + list(base.groups[1:]),   # other arrays
                   [dataclasses.replace(g) for g in base.groups]):                                  # other objects
        stage = _stage(base, groups=groups)
        assert stage._assembly_plan() is not base._assembly_plan()
        res = solve_newton(stage, record_energy=False)
        assert _kept(stage) is not kept
        _same(res, solve_newton(_fresh(stage), record_energy=False))


@pytest.mark.parametrize("name, make", MODELS, ids=[c[0] for c in MODELS])
def test_dense_limit_and_solver_choice_are_keys(monkeypatch, loops, name, make):
    base = mdl._share_group_data(make())
    solve_newton(base, record_energy=False)
    nf = int(base.free_dofs().sum())
    settings = [("DENSE_LIMIT", nf - 1, None),          # CSC assembly: no fast path, the general loop
                ("LINEAR_SOLVER", "lu", 0), ("LINEAR_SOLVER", "banded", 1), ("COMPILED_CHOICE", False, None)]
    for attr, value, band in settings:
        with monkeypatch.context() as mp:
            mp.setattr(banded if attr == "COMPILED_CHOICE" else nw, attr, value)
            stage = _stage(base, loads=1.0 * base.nodal_loads)
            del loops[:]
            res = solve_newton(stage, record_energy=False)
            if attr == "DENSE_LIMIT":
                assert loops == []
            elif band is not None:
                assert loops and set(loops) == {band}, (attr, value, loops)
            else:   # (the pattern's choice: dense through the wrappers at these sizes)
                assert loops and set(loops) == {0}
            flags = loops[:]
            del loops[:]
            _same(res, solve_newton(_fresh(stage), record_energy=False))
            assert loops == flags
    # the defaults again: the loop's own choice, the first numbers
    stage = _stage(base, loads=1.0 * base.nodal_loads)
    _same(solve_newton(stage, record_energy=False), solve_newton(_fresh(stage), record_energy=False))
