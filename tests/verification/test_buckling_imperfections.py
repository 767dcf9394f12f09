"""Geometric imperfections in the shape of a buckling mode (mechanics/buckling.imperfect_model, issue #15).

* pinned Euler column built with a half-sine imperfection w0 (its first buckling mode, scaled to w0 at
  midspan): under an axial load P the added midspan deflection is w0 (P/P_cr)/(1 - P/P_cr) (the classical
  amplification, Timoshenko & Gere §1.12), for several w0 and load levels;
* the prestressed Table 24 tied arch with its ULS buckling mode as imperfection (L/1000, L/300, the FRP
  practice): the bifurcation of the perfect arch (14.35 x ULS, the engine's stability watch) becomes a
  limit point below it, lower for the larger imperfection, and tends to the bifurcation as w0 -> 0.
"""

import numpy as np
import pytest

from bendact_cli.mechanics.buckling import imperfect_model, linear_buckling
from bendact_cli.mechanics.solvers.newton import solve_newton
from tests.verification.test_buckling_closed_forms import EI, column

#: 64 elements: the amplification within this (measured 0.06 % at P/Pcr = 0.3, 0.5 % at 0.9)
AMPLIFICATION_TOL = 6e-3


@pytest.mark.parametrize("w0_ratio", [1e-3, 1 / 300])
def test_imperfect_column_amplification(w0_ratio):
    L, n = 4.0, 64
    Pcr = np.pi**2 * EI / L**2
    m, x, F = column(n, "pinned", 0.01 * Pcr, L)
    s = solve_newton(m, x, F)
    b = linear_buckling(m, (x, F), (s.x, s.frames))
    w0 = w0_ratio * L
    mi, xi, Fi = imperfect_model(m.with_loads(0 * m.nodal_loads), x, F, b.shapes[:, :, 0], w0)
    assert np.abs(mi.residual(xi, Fi, 0.0)).max() == 0.0               # built imperfect: stress free there
    assert abs(xi[1, n // 2] - x[1, n // 2]) == pytest.approx(w0)
    for r in (0.3, 0.6, 0.9):
        sol = solve_newton(mi.with_loads(m.nodal_loads * (r / 0.01)), xi, Fi, load_steps=10)
        assert sol.success
        w = abs(sol.x[1, n // 2] - xi[1, n // 2])
        # nonlinear terms grow with w0/L and P/Pcr: the tolerance holds for w0 <= L/300
        assert w == pytest.approx(w0 * r / (1 - r), rel=AMPLIFICATION_TOL * (1 + 10 * r**4))


@pytest.mark.slow
def test_imperfect_tied_arch_turns_the_bifurcation_into_a_lower_limit_point():
    from pathlib import Path

    from bendact_cli.cli.verify import problem_from_spec
    from bendact_cli.design.loads import eurocode_cases, nodal_loads
    from bendact_cli.design.tied_arch import analyse_tied_arch
    from bendact_cli.spec.loading import load_spec
    from bendact_cli.spec.verify import VerifySpec

    spec = Path(__file__).resolve().parents[2] / "configs" / "verify_table24.yaml"
    p = problem_from_spec(load_spec(spec, VerifySpec), spec).params
    case = eurocode_cases(4.0, sls_patterns=(), uls_patterns=("symmetric",))[0]
    r = analyse_tied_arch(p, [case])
    am, act, st = r.arch, r.activation, r.cases["uls_symmetric"]
    mode = linear_buckling(am.model, (act.x, act.frames), (st.x, st.frames)).shapes[:, :, 0]
    loads = nodal_loads(case, am.rod_nodes, am.rod_s, am.model.n_nodes, 0.0)
    big = 20.0
    perfect = solve_newton(am.model.with_loads(big * loads), act.x, act.frames, load_steps=40)
    assert perfect.status == 2 and "bifurcation" in perfect.message
    totals = {}
    for ratio in (1e-5, 1e-3, 1 / 300):
        mi, xi, Fi = imperfect_model(am.model.with_loads(0 * loads), act.x, act.frames, mode, ratio * 4.0)
        eq = solve_newton(mi, xi, Fi)
        assert eq.success
        sol = solve_newton(mi.with_loads(big * loads), eq.x, eq.frames, load_steps=40)
        assert sol.status == 2 and ("limit point" in sol.message or ratio == 1e-5), sol.message
        totals[ratio] = big * sol.load_factor
    bif = big * perfect.load_factor                      # 14.35 x ULS
    assert totals[1e-5] == pytest.approx(bif, rel=1e-2)
    assert totals[1 / 300] < totals[1e-3] < bif          # measured 13.07 < 13.72 < 14.35
