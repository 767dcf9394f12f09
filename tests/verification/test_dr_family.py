"""The default dynamic relaxation (coupled mass) over a family of bent rods (issue 9, "solvers
that do not stall").

The family: a 12 m-class GFRP tube (CHS 60 x 5, E = 30 GPa, E/G = 2.6, 1900 kg/m^3) over a
10 m chord, started from the circular arc of its length (``arc: {start, end, length, turn: cw}``),
pinned (rotation about the plane normal z free, ``rotation: [wx, wy]`` held) or clamped at both
ends; length / chord 1.02-1.6; 10-200 elements; unloaded, a 500 N point load down at midspan,
self-weight in the plane, or a 100 N point load out of the plane (a 3D equilibrium). The reported
case (pinned, L = 12 m, 20 or 24 elements) stalled in a period-3 cycle and ran 200 000 steps.

References, both independent of DR:
* Newton on the same mesh (the same discrete equations), to a relative residual of 1e-11;
* the closed-form inflexional elastica (``design.formfind.elastica_reference``, inflexions at
  the ends: the pinned-pinned rod, and the rod clamped at the elastica's end angle), of length
  L - P c / EA: the thrust P = EI / lambda^2 shortens the rod by P c / EA (the axial force
  P cos(theta) integrated over the arc length gives P times the chord). With that the discrete
  midspan height converges as 0.41-0.45 % x (10 / n)^2 (pinned; clamped 0.57-0.70 %) over the
  family (measured), and
  without it the shallow rods stop at -0.09 % (L/c = 1.02).

The default suite runs a sample (the reported case among them); the full grid is ``slow``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from bendact_cli.design import formfind as ff
from bendact_cli.mechanics.rotations import tangent_angle_frame

CHORD = 10.0                                   # m
SECTION = ff.section_properties("chs", 30e9, 30e9 / 2.6, 1900.0, De=0.06, t=0.005)
POINT_LOAD = 500.0                             # N, down (-y) at midspan
LATERAL_LOAD = 100.0                           # N, +z at midspan (out of the plane)
GRAVITY = (0.0, -9.81, 0.0)                    # m/s^2

#: DR stops at a relative residual of 1e-6: its nodes agree with Newton's to ~1e-9 L (measured
#: <= 7.2e-9 L over the grid); the bound keeps a wide margin and still fails a wrong equilibrium
DR_NEWTON_AGREEMENT = 1e-6                     # x rod length
#: the worst step count over the grid is 103 (pinned, L/c = 1.3, 20 elements, point load; measured);
#: the stalled reported case needed the 200 000-step limit
FAMILY_MAX_STEPS = 150
#: discrete midspan height vs the closed form: O(h^2) with the measured constants 0.41-0.45 %
#: (pinned) and 0.57-0.70 % (clamped at the elastica's end angle) at 10 elements, plus a floor
#: for the shear and the variation of the axial strain along the rod
HEIGHT_H2_PCT = {"pinned": 0.6, "clamped": 0.9}   # % at 10 elements, scaled by (10 / n)^2
HEIGHT_FLOOR_PCT = 0.003                       # %
END_ANGLE_H2_DEG = 1.5                         # deg at 10 elements, scaled by (10 / n)^2
END_ANGLE_FLOOR_DEG = 0.01                     # deg (measured 0.005 at 200 elements, L/c = 1.1)

SUPPORTS = ("pinned", "clamped")
RATIOS = (1.02, 1.05, 1.1, 1.2, 1.3, 1.45, 1.6)
MESHES = (10, 16, 20, 24, 40, 100, 200)
LOADS = ("none", "point", "gravity", "lateral")


def problem(support: str, ratio: float, n: int, load: str, solver: ff.SolverInput, end_angle=None):
    """The family member as a FormfindProblem (``end_angle`` [rad]: clamp the ends at +-that
    tangent angle to the chord instead of at the initial arc's tangents)."""
    L = ratio * CHORD
    half_sweep = brentq(lambda p: math.sin(p) / p - CHORD / L, 1e-9, math.pi - 1e-12)
    x0, F0 = ff.arc_geometry((0.0, 0.0, 0.0), -2.0 * half_sweep, n, normal=(0, 0, 1), end=(CHORD, 0.0, 0.0))
    rod = ff.rod_input("rod", x0, F0, SECTION, length=L, a2_direction=(0, 0, 1))
    rotation = (True, True, True) if support == "clamped" else (True, True, False)
    frames = (None, None)
    if end_angle is not None:
        frames = tuple(ff.FrameTarget("matrix", matrix=tangent_angle_frame(a)) for a in (end_angle, -end_angle))
    supports = tuple(ff.SupportInput("rod", node, (True, True, True) + rotation, frame=fr)
                     for node, fr in ((0, frames[0]), (n, frames[1])))
    loads, gravity = (), None
    if load == "point":
        loads = (ff.LoadInput("rod", n // 2, np.array([0.0, -POINT_LOAD, 0.0]), np.zeros(3)),)
    elif load == "lateral":
        loads = (ff.LoadInput("rod", n // 2, np.array([0.0, 0.0, LATERAL_LOAD]), np.zeros(3)),)
    elif load == "gravity":
        gravity = np.array(GRAVITY)
    return ff.FormfindProblem(rods=(rod,), supports=supports, stages=(), solver=solver, loads=loads,
                              gravity=gravity)


DEFAULT_DR = ff.SolverInput("dr", {})          # what a spec without a solver block runs
NEWTON = ff.SolverInput("newton", {"tol": 1e-11, "load_steps": 4})


def check_against_newton(support, ratio, n, load):
    dr = ff.run_formfind(problem(support, ratio, n, load, DEFAULT_DR))
    ref = ff.run_formfind(problem(support, ratio, n, load, NEWTON))
    steps = dr.summary["steps"][0]
    assert dr.success and steps <= FAMILY_MAX_STEPS, steps
    L = ratio * CHORD
    err = float(np.abs(dr.x - ref.x).max())
    assert err <= DR_NEWTON_AGREEMENT * L, err / L
    # the same branch (an arch above the chord) and frames of the same state
    assert np.sign(dr.x[1, n // 2]) == np.sign(ref.x[1, n // 2]) == 1.0
    assert np.abs(dr.frames - ref.frames).max() <= 1e3 * DR_NEWTON_AGREEMENT


#: the reported case (pinned, L = 12 m: 20 and 24 elements, with and without loads) and a
#: spread over supports, ratios, meshes and loads
FAST = [
    ("pinned", 1.2, 20, "none"), ("pinned", 1.2, 24, "point"), ("pinned", 1.2, 24, "gravity"),
    ("pinned", 1.2, 20, "lateral"), ("pinned", 1.02, 16, "point"), ("pinned", 1.6, 40, "none"),
    ("pinned", 1.45, 200, "gravity"), ("pinned", 1.05, 100, "lateral"),
    ("clamped", 1.2, 24, "none"), ("clamped", 1.6, 20, "lateral"), ("clamped", 1.02, 40, "gravity"),
    ("clamped", 1.3, 10, "point"),
]
FULL = [c for c in itertools.product(SUPPORTS, RATIOS, MESHES, LOADS) if c not in FAST]


@pytest.mark.parametrize("support, ratio, n, load", FAST)
def test_default_dr_reaches_the_newton_equilibrium(support, ratio, n, load):
    check_against_newton(support, ratio, n, load)


@pytest.mark.slow
@pytest.mark.parametrize("support, ratio, n, load", FULL)
def test_default_dr_reaches_the_newton_equilibrium_full_grid(support, ratio, n, load):
    check_against_newton(support, ratio, n, load)


def elastica(ratio):
    """Closed-form inflexional elastica over the chord, of the length shortened by the thrust."""
    L = ratio * CHORD
    EI, EA = SECTION.E * SECTION.I2, SECTION.E * SECTION.A
    thrust = EI / ff.elastica_reference(CHORD, L)["lam"] ** 2
    return ff.elastica_reference(CHORD, L - thrust * CHORD / EA)


def check_against_elastica(support, ratio, n):
    ref = elastica(ratio)
    end_angle = ref["end_angle"] if support == "clamped" else None
    res = ff.run_formfind(problem(support, ratio, n, "none", DEFAULT_DR, end_angle=end_angle))
    assert res.success
    h = float(res.x[1, n // 2])
    err_pct = 100.0 * (h - ref["height"]) / ref["height"]
    assert abs(err_pct) <= HEIGHT_H2_PCT[support] * (10.0 / n) ** 2 + HEIGHT_FLOOR_PCT, err_pct
    if support == "pinned":    # the end tangent is free: its angle is a result
        t = res.frames[:, 0, 0]
        angle = math.degrees(math.atan2(t[1], t[0]))
        bound = END_ANGLE_H2_DEG * (10.0 / n) ** 2 + END_ANGLE_FLOOR_DEG
        assert abs(angle - math.degrees(ref["end_angle"])) <= bound, angle
    if n >= 40:                # and the shape converges towards the closed form, not elsewhere
        assert abs(err_pct) < 0.1


ELASTICA_FAST = [("pinned", 1.2, 24), ("pinned", 1.02, 100), ("pinned", 1.6, 10), ("clamped", 1.2, 20),
                 ("clamped", 1.6, 40)]
ELASTICA_FULL = [c for c in itertools.product(SUPPORTS, RATIOS, MESHES) if c not in ELASTICA_FAST]


@pytest.mark.parametrize("support, ratio, n", ELASTICA_FAST)
def test_default_dr_converges_to_the_closed_form_elastica(support, ratio, n):
    check_against_elastica(support, ratio, n)


@pytest.mark.slow
@pytest.mark.parametrize("support, ratio, n", ELASTICA_FULL)
def test_default_dr_converges_to_the_closed_form_elastica_full_grid(support, ratio, n):
    check_against_elastica(support, ratio, n)
