"""The stability watch's shortcuts give the watch's numbers (issue 14): certify's branch-jump test without
the log of the frames when no load increment acts on a spin (bordered.SKIP_IDLE_SPINS) returns the same
ratios, bit for bit, and the solves the same states, histories and messages, on stable watched paths and
through the bisection to a limit point; a path with moment loads takes the rotations either way."""

import numpy as np
import pytest

from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers import bordered
from bendact_cli.mechanics.solvers import stability as stab
from bendact_cli.mechanics.solvers.newton import solve_newton
from tests.verification import test_ch3_formfinding as ch3
from tests.verification import test_limit_points as lp


def _twisted_cantilever(n, moment):
    """A 3-D cantilever under a tip force and (``moment``) a tip moment about its own axis (conservative:
    one free rotation axis is not the case here, so the watch runs with stability="stop")."""
    sec = BeamSection(EA=1e6, GA2=1e6, GA3=1e6, GJ=0.8, EI2=1.0, EI3=1.5)
    x, F = straight_rod((0, 0, 0), (1.0, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, sec, 1.0 / n))
    b.hold(0, "all")
    b.add_load(n, force=(0.0, 3.0, 1.0), moment=(moment, 0.0, 0.0))
    return b.build()


CASES = {
    "Bathe-Bolourchi 8 el.": lambda: solve_newton(ch3.bathe_model(8), load_steps=(0.5, 0.75, 1.0), record_energy=False),
    "Bathe-Bolourchi 4 el.": lambda: solve_newton(ch3.bathe_model(4), load_steps=(0.5, 0.75, 1.0), record_energy=False),
    "clamped arch past its limit point": lambda: solve_newton(
        lp.shallow_arch(16, 10, "clamped", P=1.5 * 209.55)[0], load_steps=8),
    "pinned arch to its bifurcation": lambda: solve_newton(
        lp.shallow_arch(12, 15, "pinned", P=2.0 * 209.55)[0], load_steps=5),
    "cantilever with a tip moment": lambda: solve_newton(_twisted_cantilever(10, 0.5), load_steps=3, stability="stop"),
    "cantilever without": lambda: solve_newton(_twisted_cantilever(10, 0.0), load_steps=3),
}


def _run(case, skip, monkeypatch):
    ratios = []
    real = stab.jump_ratio

    def spy(*args):
        r = real(*args)
        ratios.append(r)
        return r

    monkeypatch.setattr(bordered, "SKIP_IDLE_SPINS", skip)
    monkeypatch.setattr(stab, "jump_ratio", spy)
    res = CASES[case]()
    monkeypatch.undo()
    return res, ratios


@pytest.mark.parametrize("case", list(CASES))
def test_jump_ratio_without_the_frames_log_is_the_same(case, monkeypatch):
    a, ra = _run(case, True, monkeypatch)
    b, rb = _run(case, False, monkeypatch)
    assert len(ra) == len(rb) > 0
    assert np.array_equal(np.abs(ra), np.abs(rb))   # (an exact zero may change its sign: the same test)
    assert np.array_equal(a.x, b.x) and np.array_equal(a.frames, b.frames)
    assert a.message == b.message and a.iterations == b.iterations
    for k in b.history:
        assert np.array_equal(a.history[k], b.history[k], equal_nan=True), k
    if "past" in case or "bifurcation" in case:   # (the bisection ran: its trial steps were certified too)
        assert ("limit point" in a.message or "bifurcation" in a.message) and not a.success
