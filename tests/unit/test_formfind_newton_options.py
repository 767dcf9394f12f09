"""formfind's Newton settings (the spec's ``solver.newton`` block, solve_newton's names) mapped onto the
engine's solve_path options (design/formfind.py ``_newton_options``): the step control and the caps
of a formfind stage are those solve_newton itself hands to solve_path for the same settings."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from bendact_cli.design import formfind as ff
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers import bordered
from bendact_cli.mechanics.solvers.newton import solve_newton

#: solve_path options both routes set from the same user settings (levels / extrapolate / record /
#: growth / easy_iterations / branch_guard / singular_start are the routes' own: one path through
#: the levels against fixed steps of engine stages)
SHARED = ("tol", "max_iterations", "line_search", "max_rotation", "max_translation", "stability",
          "critical_rtol", "initial_step")


def solve_newtons_options(monkeypatch, **settings):
    """The keyword options solve_newton passes to solve_path for ``settings`` (a small cantilever)."""
    seen = {}
    orig = bordered.solve_path

    @functools.wraps(orig)
    def spy(path, x0, F0, **kw):
        seen.update(kw)
        return orig(path, x0, F0, **kw)

    monkeypatch.setattr(bordered, "solve_path", spy)
    x, F = straight_rod((0, 0, 0), (1.0, 0, 0), 4)
    b = ModelBuilder()
    b.add_nodes(x, F)
    sec = BeamSection(EA=1e6, GA2=4e5, GA3=4e5, GJ=10.0, EI2=10.0, EI3=10.0)
    b.add_group(BeamGEM.stress_free(np.array([np.arange(4), np.arange(1, 5)]), sec, x, F))
    b.hold(0, "all")
    b.add_load(4, force=(0.0, 0.0, 1.0))
    res = solve_newton(b.build(), **settings)
    assert res.success
    return seen


@pytest.mark.parametrize("settings", [
    {},
    {"load_steps": 4, "tol": 1e-10, "max_iterations": 30},
    {"load_steps": 2, "line_search": False, "adaptive": False, "max_rotation": 0.5},
    {"load_steps": 3, "max_cuts": 5, "stability": "report", "critical_rtol": 1e-2},
])
def test_newton_stage_options_are_solve_newtons(monkeypatch, settings):
    """Equal load steps: every shared option (tolerances, caps, first / smallest step, watch) equal;
    formfind steps at the nominal step (max_step = 1/N) where solve_newton lands on its levels.
    The translation cap in particular is none in both (solve_newton caps only the spin): the engine's
    default of 5 mean element lengths made the Bathe-Bolourchi bend take 114 iterations for 29."""
    ref = solve_newtons_options(monkeypatch, **settings)
    opts, factors = ff._newton_options(settings, None)
    assert factors is None
    for key in SHARED:
        assert opts[key] == ref[key], (key, opts[key], ref[key])
    # the smallest step tried (no halving at all: the nominal step; solve_newton says inf)
    assert opts["min_step"] == min(ref["min_step"], ref["initial_step"])
    assert opts["max_translation"] == np.inf
    assert opts["max_step"] == opts["initial_step"]


def test_unequal_load_factors_keep_the_uncapped_translation():
    """Unequal factors (one engine stage per factor): the same tolerances and caps."""
    opts, factors = ff._newton_options({"load_steps": (0.5, 0.75, 1.0), "tol": 1e-10}, None)
    assert np.allclose(factors, (0.5, 0.75, 1.0))
    assert opts["max_translation"] == np.inf and opts["max_rotation"] == np.inf and opts["tol"] == 1e-10
