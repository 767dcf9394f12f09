"""Arc-length continuation through limit points (mechanics/continuation.py, issue #15).

* von Mises two-bar truss: every state on the path is an exact equilibrium of the closed-form load-deflection
  curve P(w) = -2 EA (L - L0)/L0 (h - w)/L; the path passes the upper limit point (closed form of
  tests/verification/test_limit_points.py), snaps through (one negative eigenvalue between the limits)
  and reaches the inverted stable branch beyond w = 2h; the limit load converges with the arc length;
* clamped shallow arch under a crown load: the arc-length limit load equals the maximum of the
  displacement-controlled path (an independent path-following: prescribed crown drop).
"""

import numpy as np
import pytest

from bendact_cli.mechanics.continuation import arc_length
from tests.verification.test_limit_points import crown_load_maximum, mises_limit_load, mises_truss, shallow_arch


@pytest.mark.parametrize("a, h, EA", [(1.0, 0.1, 1e6), (2.0, 0.3, 5e7)])
def test_mises_truss_path_through_the_snap(a, h, EA):
    m = mises_truss(a, h, EA, 1.0)
    Pmax, _ = mises_limit_load(a, h, EA)
    errors = []
    for arc in (0.02 * h, 0.01 * h):
        r = arc_length(m, m.positions, m.frames, m.nodal_loads, arc=arc, max_steps=2000,
                       stop_after_limits=2, lam_min=-10 * Pmax)
        assert r.success, r.message
        w = -r.displacement(1, 1)
        L0 = np.hypot(a, h)
        L = np.sqrt(a * a + (h - w) ** 2)
        P = -2 * EA * (L - L0) / L0 * (h - w) / L
        np.testing.assert_allclose(r.lam, P, atol=1e-9 * Pmax)            # equilibria of the exact curve
        (l1, _), (l2, _) = r.limit_points
        errors.append(abs(l1 / Pmax - 1.0))
        assert l2 == pytest.approx(-Pmax, rel=5e-3)                        # the lower limit (symmetric)
        neg = np.array([p.negative for p in r.points])
        lam = r.lam
        i1, i2 = int(np.argmax(lam)), int(np.argmin(lam))
        assert np.all(neg[:i1] == 0) and np.all(neg[i1 + 1:i2] == 1)      # unstable between the limits
    assert errors[-1] < 2e-4 and errors[-1] <= errors[0]
    # carried on: the inverted branch (w > 2h) at positive load again
    r = arc_length(m, m.positions, m.frames, m.nodal_loads, arc=0.05 * h, max_steps=400, lam_max=1.2 * Pmax)
    w = -r.displacement(1, 1)
    assert w[-1] > 2 * h and r.lam[-1] > 0 and r.points[-1].negative == 0


def test_clamped_shallow_arch_limit_matches_displacement_control():
    n, angle = 16, 10
    P_max = crown_load_maximum(n, angle, "clamped")
    m, c, rise = shallow_arch(n, angle, "clamped", P=P_max)
    r = arc_length(m, m.positions, m.frames, m.nodal_loads, arc=0.01 * rise, max_arc=0.02 * rise,
                   max_steps=600, stop_after_limits=1)
    assert r.success and r.limit_points, r.message
    assert r.limit_points[0][0] == pytest.approx(1.0, rel=3e-3)
    k = int(np.argmax(r.lam))
    assert r.points[k + 1].negative >= 1                                  # beyond it: unstable (snap-through)


@pytest.mark.slow
def test_slender_tied_arch_half_span_path_has_no_limit_point(tmp_path):
    """The slender tied arch of test_limit_points (EI = 2 kN m², Table 24 layout, T0 scaled with EI) under
    the half-span SLS pattern of q_k = 5 kN/m²: the arc-length path rises monotonically (no limit point, the
    tangent positive definite throughout) with a knee near λ ≈ 6.1, where the path stiffness drops to ~9 % of
    the initial before the arch stiffens again as a hanging structure; the engine's load control reaches
    the same state at λ = 30 (quarter-point deflection within 1 mm). (Issue #15 quotes a limit load factor
    of about 6.3 from an independent model: in this model it is a knee, not a limit.)"""
    from bendact_cli.cli.verify import problem_from_spec
    from bendact_cli.design.loads import eurocode_cases, nodal_loads
    from bendact_cli.design.tied_arch import analyse_tied_arch
    from bendact_cli.spec.loading import load_spec
    from bendact_cli.spec.verify import VerifySpec
    from tests.conftest import config_with_changes

    spec = config_with_changes(tmp_path, "verify_table24.yaml",
                               **{"rod.section.EI": "2 kN m^2", "activation.T0": "0.98466 kN"})
    p = problem_from_spec(load_spec(spec, VerifySpec), spec).params
    r = analyse_tied_arch(p, ())
    am, act = r.arch, r.activation
    case = eurocode_cases(4.0, q_k=5e3, sls_patterns=("half_span",), uls_patterns=())[0]
    loads = nodal_loads(case, am.rod_nodes, am.rod_s, am.model.n_nodes, 0.0)
    # (max_steps with room: the path takes ~155 steps to λ = 31; a path cut short would make np.interp
    # below clamp to its last point instead of reading λ = 30)
    path = arc_length(am.model, act.x, act.frames, loads, arc=0.02, max_arc=0.08, max_steps=400, lam_max=31.0)
    assert path.success and not path.limit_points
    lam = path.lam
    assert lam[-1] >= 30.0
    assert np.all(np.diff(lam) > 0) and all(pt.negative == 0 for pt in path.points)
    s = np.array([pt.s for pt in path.points])
    slope = np.gradient(lam, s)
    k = int(np.argmin(slope[5:-5])) + 5
    assert 5.5 < lam[k] < 6.8 and slope[k] < 0.15 * slope[1]
    q = int(am.quarter_nodes[0])
    r30 = analyse_tied_arch(p, eurocode_cases(4.0, q_k=150e3, sls_patterns=("half_span",), uls_patterns=()))
    assert r30.success
    dq = r30.cases["sls_half_span"].x[1, q] - act.x[1, q]
    assert dq == pytest.approx(np.interp(30.0, lam, path.displacement(q, 1)), abs=1e-3)
