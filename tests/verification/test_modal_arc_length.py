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
