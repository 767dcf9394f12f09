"""Linear buckling (mechanics/buckling.py, stress-linearised at the loaded state) against closed forms (issue #15).

* Euler columns: pinned-pinned P_cr = π² EI / L², clamped-free P_cr = π² EI / (4 L²) (and their
  second modes 4 P_cr, 9 P_cr), errors O(h²) over 8 ... 64 elements;
* a pinned circular arch of radius R and half-angle α under uniform radial *follower* (hydrostatic)
  pressure: q_cr = EI (π²/α² - 1) / R³ (Timoshenko & Gere, Theory of Elastic Stability, 2nd ed.,
  §7.5), over 16 ... 64 elements, with the load stiffness of the pressure; a dead (fixed-direction)
  pressure buckles later (measured +2.8 % for α = 30°, +9.3 % for 60°), as the load-behaviour
  literature says, and the test checks that ordering.
"""

import numpy as np
import pytest

from bendact_cli.errors import DesignError

from bendact_cli.mechanics.buckling import SECOND_ORDER_LIMIT, follower_pressure_stiffness, linear_buckling
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, arc_rod, straight_rod
from bendact_cli.mechanics.solvers.newton import solve_newton

EI, EA = 23.72e3, 1e9
#: the reference load P1 is this fraction of the closed form (any small value: the column's ΔK is linear)
PROBE = 0.01
#: 64 elements: column error (measured 4.0e-4 pinned, 1.0e-4 clamped-free)
COLUMN_TOL_64 = 6e-4
#: arch, 64 elements (measured 1.7e-3 at 30° and 60°, R = 5 m)
ARCH_TOL_64 = 2.5e-3


def column(n, support, P, L=4.0):
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]), BeamSection(EA, EA, EA, EI, EI, EI), x, F))
    if support == "pinned":
        b.hold(idx[0], ["ux", "uy"])
        b.hold(idx[-1], ["uy"])
    else:
        b.hold(idx[0], "all")
    b.add_load(idx[-1], force=(-P, 0, 0))
    return b.build().planar(), x, F


@pytest.mark.parametrize("support, c, second", [("pinned", 1.0, 4.0), ("clamped-free", 0.25, 9.0)])
@pytest.mark.parametrize("L", [4.0, 9.0])
def test_euler_columns(support, c, second, L):
    Pcr = c * np.pi**2 * EI / L**2
    errors = []
    for n in (8, 16, 32, 64):
        m, x, F = column(n, support, PROBE * Pcr, L)
        s = solve_newton(m, x, F)
        assert s.success
        r = linear_buckling(m, (x, F), (s.x, s.frames), n_modes=2)
        P = r.alpha * PROBE * Pcr
        errors.append(P[0] / Pcr - 1.0)
        assert P[1] / Pcr == pytest.approx(second, rel=0.12)     # the second mode, coarse meshes included
        assert r.second_order_needed == (r.alpha_cr < SECOND_ORDER_LIMIT)
    errors = np.array(errors)
    assert np.all(errors > 0) and errors[-1] < COLUMN_TOL_64, errors
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios > 3.8) & (ratios < 4.2)), ratios
    # the buckling mode of the pinned column: a half sine (peak at midspan)
    if support == "pinned":
        uy = r.shapes[1, :, 0]
        assert np.argmax(np.abs(uy)) == 32 and np.abs(uy).max() == pytest.approx(1.0)


def test_sparse_buckling_matches_dense():
    m, x, F = column(64, "pinned", 1.0)
    s = solve_newton(m, x, F)
    d = linear_buckling(m, (x, F), (s.x, s.frames), n_modes=3, dense=True)
    a = linear_buckling(m, (x, F), (s.x, s.frames), n_modes=3, dense=False)
    assert d.method == "dense" and a.method == "arpack"
    np.testing.assert_allclose(a.alpha, d.alpha, rtol=1e-8)


def arch(n, R, half_angle, q):
    """Pinned circular arch in the x-y plane under the inward radial pressure q [N/m] as dead nodal loads
    (tributary), returning the model, the unloaded state and the segment node pairs."""
    x, F = arc_rod((0, 0, 0), R, np.pi / 2 + half_angle, np.pi / 2 - half_angle, n)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    seg = np.vstack([idx[:-1], idx[1:]])
    b.add_group(BeamGEM.stress_free(seg, BeamSection(EA, EA, EA, EI, EI, EI), x, F))
    b.hold(idx[0], ["ux", "uy"])
    b.hold(idx[-1], ["ux", "uy"])
    d = x[:, seg[1]] - x[:, seg[0]]
    f = 0.5 * q * np.cross(d.T, [0.0, 0.0, 1.0]).T          # d × e_z: inward for nodes running clockwise
    loads = np.zeros((3, x.shape[1]))
    np.add.at(loads.T, seg[0], f.T)
    np.add.at(loads.T, seg[1], f.T)
    for k in idx:
        b.add_load(int(k), force=loads[:, k])
    return b.build().planar(), x, F, seg


@pytest.mark.parametrize("half_angle", [np.pi / 6, np.pi / 4, np.pi / 3])
@pytest.mark.parametrize("R", [5.0, 12.0])
def test_pinned_arch_under_radial_pressure(half_angle, R):
    qcr = EI * (np.pi**2 / half_angle**2 - 1.0) / R**3
    q1 = PROBE * qcr
    errors = []
    for n in (16, 32, 64):
        m, x, F, seg = arch(n, R, half_angle, q1)
        s = solve_newton(m, x, F)
        assert s.success
        follower = linear_buckling(m, (x, F), (s.x, s.frames), load_stiffness=follower_pressure_stiffness(m, seg, q1))
        dead = linear_buckling(m, (x, F), (s.x, s.frames))
        errors.append(follower.alpha_cr * q1 / qcr - 1.0)
        assert dead.alpha_cr > follower.alpha_cr
        # antisymmetric mode: the crown moves sideways, the radial shape is odd about the crown
        ux = follower.shapes[0, :, 0]
        uy = follower.shapes[1, :, 0]
        np.testing.assert_allclose(uy, -uy[::-1], atol=1e-6)
        np.testing.assert_allclose(ux, ux[::-1], atol=1e-6)
    errors = np.array(errors)
    assert np.all(errors > 0) and errors[-1] < ARCH_TOL_64, errors
    assert np.all(errors[1:] < errors[:-1] / 3.5), errors


def test_unstable_reference_is_refused():
    """The straight column beyond P_cr is an equilibrium, but not a stable reference state."""
    Pcr = np.pi**2 * EI / 16.0
    m, x, F = column(16, "pinned", 1.2 * Pcr)
    s = solve_newton(m, x, F, stability="off")
    assert s.success
    with pytest.raises(DesignError) as e:
        linear_buckling(m, (s.x, s.frames), (s.x, s.frames), dense=True)
    assert e.value.key == "buckling"
