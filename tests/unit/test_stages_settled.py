"""The settled-start shortcut of run_stages (stages._settled_start): a Newton stage whose start is already
in equilibrium (the tied arch's "erected" stage: jacks locked at their lengths) gets solve_path's result
without the path. Every output must be bitwise that of solve_path (stages.SETTLED_START = False), on
staged structures and tied arches of several meshes and layouts; stages that are not settled go to
solve_path."""

import dataclasses

import numpy as np
import pytest

from bendact_cli.design.loads import eurocode_cases
from bendact_cli.design.tied_arch import AddedMember, TiedArchParams, analyse_tied_arch
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics import sections as sec
from bendact_cli.mechanics import stages as stages_mod
from bendact_cli.mechanics.model import BeamSection, straight_rod
from bendact_cli.mechanics.stages import Jack, Stage, run_stages
from bendact_cli.mechanics.structure import StructureBuilder

SEC = BeamSection(EA=1e8, GA2=4e7, GA3=4e7, GJ=8e3, EI2=1e4, EI3=1.5e4)
OFF = {"stability": "off"}


def differences(a, b, path="", skip=("wall_time", "timings")):
    """Paths where a and b differ: arrays by dtype, shape and bits, floats by bits, dataclasses / dicts /
    sequences / the engine's objects recursively (``skip``: timing fields)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        if a.dtype != b.dtype or a.shape != b.shape:
            return [f"{path}: {a.dtype}{a.shape} vs {b.dtype}{b.shape}"]
        if a.dtype == object:
            return sum((differences(x, y, f"{path}[{i}]") for i, (x, y) in enumerate(zip(a.ravel(), b.ravel()))), [])
        same = a.tobytes() == b.tobytes() if a.dtype.kind in "fc" else np.array_equal(a, b)
        return [] if same else [f"{path}: arrays differ"]
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        if type(a) is not type(b):
            return [f"{path}: {type(a).__name__} vs {type(b).__name__}"]
        return sum((differences(getattr(a, f.name), getattr(b, f.name), f"{path}.{f.name}")
                    for f in dataclasses.fields(a) if f.name not in skip), [])
    if isinstance(a, dict):
        if set(a) != set(b):
            return [f"{path}: keys {sorted(a)} vs {sorted(b)}"]
        return sum((differences(a[k], b[k], f"{path}[{k!r}]") for k in a if k not in skip), [])
    if isinstance(a, (list, tuple)):
        if len(a) != len(b):
            return [f"{path}: length {len(a)} vs {len(b)}"]
        return sum((differences(x, y, f"{path}[{i}]") for i, (x, y) in enumerate(zip(a, b))), [])
    if isinstance(a, float) and isinstance(b, float):
        return [] if np.float64(a).tobytes() == np.float64(b).tobytes() else [f"{path}: {a!r} vs {b!r}"]
    if type(a).__module__.startswith("bendact") and hasattr(a, "__dict__"):
        return differences(vars(a), vars(b), path)
    if callable(a):
        return []
    return [] if a == b else [f"{path}: {a!r} vs {b!r}"]


@pytest.fixture
def count_shortcuts(monkeypatch):
    """Counts the stages the shortcut settled."""
    taken = [0]
    orig = stages_mod._settled_start

    def counted(*a, **k):
        out = orig(*a, **k)
        taken[0] += out is not None
        return out

    monkeypatch.setattr(stages_mod, "_settled_start", counted)
    return taken


def both_ways(monkeypatch, fn):
    """(fn() through solve_path only, fn() with the shortcut)."""
    monkeypatch.setattr(stages_mod, "SETTLED_START", False)
    plain = fn()
    monkeypatch.setattr(stages_mod, "SETTLED_START", True)
    return plain, fn()


def frame():
    """A clamped 2 m rod along x with a jacked tip cable to an anchor and a strut to the ground."""
    b = StructureBuilder()
    x, F = straight_rod((0, 0, 0), (2, 0, 0), 8)
    rod = b.add_nodes(x, F)
    A = b.add_nodes(np.array([2.0, 0.0, -1.0]))[0]
    B = b.add_nodes(np.array([1.0, -0.8, -0.6]))[0]
    b.rod("rod", np.vstack([rod[:-1], rod[1:]]), SEC)
    b.cables("tie", [[rod[-1]], [A]], 2e6, force=200.0)
    b.struts("strut", [[rod[4]], [B]], 5e7)
    b.hold(rod[0], "all")
    b.hold([A, B], "translations")
    s = b.build()
    P = np.zeros((6, s.n_nodes))
    P[:3, rod[-1]] = (0.0, 50.0, -100.0)
    return s, P


@pytest.mark.parametrize("lock_options", [OFF, {**OFF, "initial_step": 1.0, "max_iterations": 7, "tol": 1e-8}])
def test_settled_stages_equal_solve_path_bitwise(monkeypatch, count_shortcuts, lock_options):
    s, P = frame()
    stages = [Stage("jack", jack=(Jack("tie", 300.0),)), Stage("lock", lock=("tie",), options=lock_options),
              Stage("load", loads=P), Stage("again", options=OFF), Stage("watched")]
    seen = []
    plain, fast = both_ways(monkeypatch, lambda: run_stages(s, stages, on_step=lambda n, i: seen.append((n, i.t))))
    assert fast.success and plain.success
    assert count_shortcuts[0] == 2            # "lock" and "again" (not "watched": its watch records counts)
    assert differences(plain.states, fast.states) == []
    assert fast.state("lock").iterations == 0 and fast.state("lock").steps == 1
    # the hook saw the settled stages at t = 1, as it sees a converged path's step
    half = len(seen) // 2
    assert seen[:half] == seen[half:] and ("lock", 1.0) in seen and ("again", 1.0) in seen


def test_hook_that_stops_a_settled_stage_stops_it_as_solve_path(monkeypatch, count_shortcuts):
    s, P = frame()
    stages = [Stage("jack", jack=(Jack("tie", 300.0),)), Stage("lock", lock=("tie",), options=OFF)]
    plain, fast = both_ways(monkeypatch, lambda: run_stages(
        s, stages, on_step=lambda n, i: "stopped here" if n == "lock" else None))
    assert count_shortcuts[0] == 1
    assert fast.status == plain.status == 2 and fast.message == plain.message
    assert differences(plain.states, fast.states) == []
    assert differences(plain.failed, fast.failed) == []


def test_stages_not_settled_go_to_solve_path(monkeypatch, count_shortcuts):
    """A start off equilibrium (a perturbed initial state), loads that change, a step below 1, levels:
    solve_path runs, with the same results either way."""
    s, P = frame()
    jacked = run_stages(s, [Stage("jack", jack=(Jack("tie", 300.0),))]).final
    x = jacked.x.copy()
    x[2, 5] += 1e-4   # off equilibrium
    F = rot.rotate_frames(np.zeros((3, s.n_nodes)), jacked.structure.frames)
    stages = [Stage("lock", lock=("tie",), options=OFF, initial_state=(x, F)),
              Stage("small", options={**OFF, "initial_step": 0.5}),
              Stage("levels", options={**OFF, "levels": (0.5, 1.0)}),
              Stage("load", loads=P, options=OFF)]
    plain, fast = both_ways(monkeypatch, lambda: run_stages(jacked.structure, stages))
    assert fast.success and count_shortcuts[0] == 0
    assert fast.state("lock").iterations > 0
    assert differences(plain.states, fast.states) == []


def arch(mesh, **kw):
    E = 30e9
    I = 23.72e3 / E  # noqa: E741
    R = (I / (np.pi / 4 * (1 - 0.9**4))) ** 0.25
    s = sec.chs(2 * R, t=0.1 * R)
    rope = sec.WireRope(d=0.010)
    base = dict(cable_EA=rope.EA, cable_breaking_force=rope.breaking_force, cable_forces=(11678.0, 11678.0),
                elements_per_segment=mesh)
    base.update(kw)
    return TiedArchParams(4.0, E * s.I, E * s.A, E / 2.6 * s.A_shear, (1.0, 2.0, 3.0), (0.3, 0.4, 0.3), **base)


@pytest.mark.parametrize("mesh, kw", [
    (2, {}), (5, {}), (8, {}),
    (4, {"deviator_joint": "rigid"}),
    (4, {"cable_forces": (11678.0,) * 4, "perpendicular": False}),
    (4, {"rise_to_span": 0.1}),
    (4, {"supports": (("pin", 0.0), ("pin", None))}),
    (4, {"added_members": (AddedMember("tip:0", "tip:2", 1e7, kind="cable", breaking_force=1e5),
                           AddedMember(1.5, 2.5, 1e8))}),
])
def test_tied_arch_erected_stage_settled_bitwise(monkeypatch, count_shortcuts, mesh, kw):
    captured = []
    orig = stages_mod.run_stages

    def keep(*a, **k):
        captured.append(orig(*a, **k))
        return captured[-1]

    monkeypatch.setattr("bendact_cli.design.tied_arch.run_stages", keep)
    p, cases = arch(mesh, **kw), eurocode_cases(4.0)
    plain, fast = both_ways(monkeypatch, lambda: analyse_tied_arch(p, cases))
    assert fast.success, fast.message
    # the erected stage, when its start passes solve_path's test (at 2 elements per segment the locked
    # start is off by more than tol: one Newton iteration, solve_path's)
    settled = captured[0].state("erected").iterations == 0
    assert count_shortcuts[0] == int(settled) and settled == (mesh > 2)
    assert differences(plain, fast) == []
    assert differences(captured[0].states, captured[1].states) == []


def test_the_comparison_sees_one_ulp():
    a = np.array([1.0, 2.0])
    assert differences(a, np.nextafter(a, 3.0)) != []
    assert differences({"r": 0.0}, {"r": -0.0}) != []
