"""Unit tests of the Newton solver: tangent accuracy, quadratic convergence, stepping, supports."""

import numpy as np
import pytest

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers import newton
from bendact_cli.mechanics.solvers.newton import assemble_tangent, find_mechanism, solve_newton

SECTION = BeamSection(EA=1.0e6, GA2=4.0e5, GA3=4.0e5, GJ=80.0, EI2=100.0, EI3=150.0)
TOL = 1e-10


def cantilever(n=8, force=(0.0, 3.0, 2.0), moment=(0.0, 0.0, 0.0), length=4.0):
    x, F = straight_rod((0, 0, 0), (length, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, SECTION, length / n))
    b.hold(0, "all")
    b.add_load(n, force=force, moment=moment)
    return b.build()


def test_fd_tangent_agrees_with_richardson_extrapolation():
    """The 24-call central-difference tangent (h = 6e-6) against the Richardson extrapolation of
    steps 1e-4 and 5e-5 (error O(h^4)): agreement to ~1e-7 of the largest entry."""
    m = cantilever()
    res = solve_newton(m, load_steps=2)
    g = m.groups[0]
    st = m.element_states(res.x, res.frames, g)
    K = newton.element_tangent_fd(g, *st)
    K1 = newton.element_tangent_fd(g, *st, step=1e-4)
    K2 = newton.element_tangent_fd(g, *st, step=5e-5)
    ref = (4 * K2 - K1) / 3
    assert np.abs(K - ref).max() < 1e-7 * np.abs(ref).max()


def test_newton_converges_quadratically():
    """Residual ratios r_{k+1} / r_k^2 stay bounded once in the basin (quadratic convergence)."""
    m = cantilever(force=(0.0, 4.0, 2.0))     # P L^2 / EI ~ 0.7: large rotations, one load step
    # (unwatched: the stability watch would refine this large single step, see test_monitor_*)
    res = solve_newton(m, tol=1e-13, stability="report")
    assert res.success and np.all(res.history["load_factor"] == 1.0)
    r = res.history["residual_norm"]
    r = r[(r > 1e-12) & (r < 1.0)]
    assert len(r) >= 3
    orders = np.log(r[1:]) / np.log(r[:-1])
    assert orders.max() > 1.8          # the last steps square the error
    assert np.all(r[-3:][1:] < r[-3:][:-1])


def test_cantilever_end_moment_rolls_into_a_circle():
    """M = 2 pi EI / L: the tip returns to the root with a full turn, K = 2 pi / L exactly
    (8 load steps of 45 deg of tip rotation)."""
    L, n = 4.0, 8
    m = cantilever(n=n, force=(0, 0, 0), moment=(0, 0, 2 * np.pi * SECTION.EI2 / L), length=L)  # a2 = ez
    res = solve_newton(m, tol=1e-11, load_steps=8)
    assert res.success and res.iterations < 150
    assert np.allclose(res.x[:, -1], 0.0, atol=1e-9)
    assert np.allclose(res.frames[:, :, -1], m.frames[:, :, -1], atol=1e-9)
    g = m.groups[0]
    kappa = g.section_resultants(*m.element_states(res.x, res.frames, g))["curvature"]
    assert np.allclose(kappa[1], 2 * np.pi / L, rtol=1e-9)


def test_dense_and_sparse_paths_agree(monkeypatch):
    m = cantilever(force=(0.0, 4.0, 2.0))
    a = solve_newton(m, tol=TOL)
    monkeypatch.setattr(newton, "DENSE_LIMIT", 0)
    b = solve_newton(m, tol=TOL)
    assert a.success and b.success
    assert np.allclose(a.x, b.x, atol=1e-10)
    K = assemble_tangent(m, a.x, a.frames)
    assert hasattr(K, "tocsc")


def test_reactions_balance_loads():
    m = cantilever(force=(1.0, 20.0, -10.0), moment=(3.0, 0.0, 1.0))
    res = solve_newton(m, tol=TOL)
    R = res.reactions   # forces the supports exert on the structure: loads + reactions = 0
    assert np.allclose(R[:3].sum(axis=1) + m.nodal_loads[:3].sum(axis=1), 0.0, atol=1e-7)
    mom = (np.cross(res.x, m.nodal_loads[:3] + R[:3], axis=0) + m.nodal_loads[3:] + R[3:]).sum(axis=1)
    assert np.allclose(mom, 0.0, atol=1e-6)


def test_prescribed_motion_stepping_and_frames_orthonormal():
    """Both ends clamped, one end moved sideways and rotated 45 deg in 4 steps."""
    n = 10
    x, F = straight_rod((0, 0, 0), (4, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n, SECTION, 0.4))
    b.hold(0, "all")
    target = rot.rotation_about_axis((0, 0, 1), np.pi / 4) @ F[:, :, -1]
    b.hold(n, "all", position=(3.8, 0.8, 0.3), frame=target)
    res = solve_newton(b.build(), load_steps=4, tol=TOL)
    assert res.success
    assert np.allclose(res.x[:, -1], [3.8, 0.8, 0.3]) and np.allclose(res.frames[:, :, -1], target)
    assert rot.is_rotation(res.frames, tol=1e-12)
    assert len(res.snapshots) == 4
    assert set(res.history) >= {"step", "residual_norm", "load_factor", "curve_length", "strain_energy"}
    assert len({len(v) for v in res.history.values()}) == 1


def test_mechanism_is_reported():
    x, F = straight_rod((0, 0, 0), (4, 0, 0), 4)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, 4, SECTION, 1.0))
    b.hold(0, "translations")            # a pin: the rod can still spin about it
    b.add_load(4, force=(0.0, 1.0, 0.0))
    m = b.build()
    res = solve_newton(m)
    assert res.status == 2 and not res.success and "mechanism" in res.message
    with pytest.raises(DesignError, match="mechanism"):
        find_mechanism(m)
    b.hold(4, ["uy", "uz"])
    b.hold(0, ["wx"])
    find_mechanism(b.build())             # pinned-pinned with torsion held: no mechanism


def test_non_convergence_is_a_status_not_an_exception():
    m = cantilever(force=(0.0, 200.0, 100.0))
    res = solve_newton(m, max_iterations=1, adaptive=False)
    assert not res.success and res.status in (1, 3)
    res = solve_newton(m, max_iterations=2, max_cuts=1)
    assert not res.success and res.status == 3 and "load factor" in res.message


def test_unknown_option_and_bad_steps():
    m = cantilever()
    with pytest.raises(TypeError, match="bogus"):
        solve_newton(m, bogus=1)
    with pytest.raises(DesignError):
        solve_newton(m, load_steps=(0.5, 0.2))


def test_rigidly_rotated_problem_gives_rotated_solution():
    Q = rot.expm_so3(np.array([0.4, -0.7, 1.1]))
    m = cantilever(force=(0.0, 4.0, 2.0))
    a = solve_newton(m, tol=TOL)
    x, F = straight_rod((0, 0, 0), (4, 0, 0), 8)
    b = ModelBuilder()
    b.add_nodes(Q @ x, np.einsum("ij,jkn->ikn", Q, F))
    b.add_group(BeamGEM.chain(0, 8, SECTION, 0.5))
    b.hold(0, "all")
    b.add_load(8, force=Q @ np.array([0.0, 4.0, 2.0]))
    r = solve_newton(b.build(), tol=TOL)
    assert np.allclose(r.x, Q @ a.x, atol=1e-9)
    assert np.allclose(r.frames, np.einsum("ij,jkn->ikn", Q, a.frames), atol=1e-9)


class Bar:
    """A generic translational element group (no tangent, no batch tiling): exercises the
    24-call finite-difference path and the automatic rotation holds of its nodes."""

    name = "bar"
    uses_rotations = False

    def __init__(self, nodes, EA, L0):
        self.nodes = np.asarray(nodes, int).reshape(2, -1)
        self.EA, self.L0 = EA, np.asarray(L0, float)

    def end_forces(self, xa, xb, Ra, Rb):
        d = xb - xa
        L = np.linalg.norm(d, axis=0)
        N = self.EA * (L - self.L0) / self.L0
        f = np.zeros((12, d.shape[1]))
        f[0:3], f[6:9] = -N * d / L, N * d / L
        return f

    def nodal_stiffness(self):
        s = np.zeros((12, self.nodes.shape[1]))
        s[[0, 1, 2, 6, 7, 8]] = self.EA / self.L0
        return s

    def energy(self, xa, xb, Ra, Rb):
        L = np.linalg.norm(xb - xa, axis=0)
        return 0.5 * self.EA * (L - self.L0) ** 2 / self.L0


def test_rod_with_a_cable_like_bar_group():
    """A cantilever propped by a bar to a fixed point: mixed groups, a node without rotational
    stiffness (rotations held automatically), the generic FD tangent; equilibrium and reactions."""
    n = 6
    x, F = straight_rod((0, 0, 0), (3, 0, 0), n)
    b = ModelBuilder()
    b.add_nodes(x, F)
    anchor = b.add_nodes(np.array([[3.0], [2.0], [0.0]]))
    b.add_group(BeamGEM.chain(0, n, SECTION, 0.5))
    b.add_group(Bar([[n], [anchor[0]]], EA=1e5, L0=[1.9]))
    b.hold(0, "all")
    b.hold(anchor, "translations")
    b.add_load(n // 2, force=(0.0, -5.0, 1.0))
    m = b.build()
    assert m.held_dofs()[3:, anchor[0]].all()
    res = solve_newton(m, tol=TOL)
    assert res.success, res.message
    assert np.abs(m.residual(res.x, res.frames)).max() < 1e-7
    assert np.allclose(res.reactions[:3].sum(axis=1) + m.nodal_loads[:3].sum(axis=1), 0.0, atol=1e-7)


def test_two_rods_in_one_model_share_a_node():
    """An L-frame of two rods (two BeamGEM groups) rigidly joined at the corner node."""
    b = ModelBuilder()
    x1, F1 = straight_rod((0, 0, 0), (2, 0, 0), 4)
    i1 = b.add_nodes(x1, F1)
    x2, F2 = straight_rod((2, 0, 0), (2, 2, 0), 4)
    i2 = b.add_nodes(x2[:, 1:], F2[:, :, 1:])
    b.add_group(BeamGEM(nodes=np.array([i1[:-1], i1[1:]]), section=SECTION, rest_length=0.5, name="rod1"))
    nodes2 = np.concatenate([[i1[-1]], i2])
    b.add_group(BeamGEM.stress_free(np.array([nodes2[:-1], nodes2[1:]]), SECTION,
                                    np.concatenate([x1, x2[:, 1:]], axis=1), _frames_with_corner(F1, F2),
                                    name="rod2"))
    b.hold(i1[0], "all")
    b.add_load(i2[-1], force=(0.0, 0.0, 1.0))
    m = b.build()
    res = solve_newton(m, tol=TOL)
    assert res.success
    # small load: tip deflection close to the linear frame result w = P L^3/(3 EI3')... both legs bend
    # out of plane and the first leg twists: w = P a^3/(3 EI) + P a^3/(3 EI) + P a^2 a/GJ (a = 2)
    a, P = 2.0, 1.0
    w = P * a ** 3 / (3 * SECTION.EI3) + P * a ** 3 / (3 * SECTION.EI3) + P * a * a * a / SECTION.GJ
    assert abs(res.x[2, -1] - w) / w < 0.02


def _frames_with_corner(F1, F2):
    """Frames of the 9 nodes seen by rod2's stress-free reference: the corner keeps rod1's frame."""
    F = np.concatenate([F1, F2[:, :, 1:]], axis=2)
    return F


# ---------------------------------------------------------------- stability monitor (issue 9)
def _mises(P, h=0.4, a=1.0, EA=1e6):
    from tests.verification.test_limit_points import mises_truss

    return mises_truss(a, h, EA, P)


def test_monitor_leaves_stable_paths_unchanged():
    """A stable load path gives the same state watched or not. Small steps cost the same iterations;
    a large step whose iterates pass indefinite tangents or whose first correction leaves the trust
    region (0.2 rad, 5 % of the size) is halved, which costs some iterations, never the answer."""
    m = cantilever(force=(0.0, 1.0, 0.5))
    a = solve_newton(m, load_steps=4, tol=TOL)
    b = solve_newton(m, load_steps=4, tol=TOL, stability="off")
    assert a.success and b.success and a.iterations == b.iterations
    m = cantilever(force=(0.0, 4.0, 2.0))
    a = solve_newton(m, load_steps=3, tol=TOL)
    b = solve_newton(m, load_steps=3, tol=TOL, stability="off")
    assert a.success and b.success and b.iterations <= a.iterations <= 2 * b.iterations
    assert np.allclose(a.x, b.x, rtol=0, atol=1e-10)   # (two right-hand sides: rounding only)
    assert "negative_eigenvalues" in a.history and "negative_eigenvalues" not in b.history
    assert np.nanmax(a.history["negative_eigenvalues"]) == 0


def test_monitor_modes_on_a_snap_through():
    """The von Mises truss loaded past its limit point: 'auto' stops (status 2, limit point named, the
    state on the near branch), 'report' and 'off' keep the old behaviour (the far branch, converged);
    a bad mode is a one-line DesignError naming the option."""
    P = 2.0 * 1e6 * 0.4 ** 3 / 3.0 ** 1.5 * 1.6        # ~1.6 x the shallow-truss limit load estimate
    auto = solve_newton(_mises(P), load_steps=4)
    assert auto.status == 2 and "limit point at load factor" in auto.message and auto.x[1, 1] > 0.0
    for mode in ("report", "off"):
        r = solve_newton(_mises(P), load_steps=4, stability=mode)
        assert r.success and r.x[1, 1] < 0.0           # snapped through: what 'auto' refuses to return
    with pytest.raises(DesignError) as exc:
        solve_newton(_mises(P), stability="sometimes")
    assert exc.value.key == "stability"


def test_fixed_axis_moments_on_a_3d_rod_are_reported_not_watched():
    """Spatially fixed end moments on a node free to turn about three axes are not conservative: the
    inertia of the symmetric tangent is no stability criterion there, so the rod rolled into a circle is
    solved as before (the counts are only recorded)."""
    L, n = 4.0, 8
    m = cantilever(n=n, force=(0, 0, 0), moment=(0, 0, 2 * np.pi * SECTION.EI2 / L), length=L)
    res = solve_newton(m, tol=1e-11, load_steps=8)
    assert res.success and np.allclose(res.x[:, -1], 0.0, atol=1e-9)
    assert np.isfinite(res.history["negative_eigenvalues"]).any()


def test_det_sign_from_the_lu_of_the_solve_dense_and_sparse(monkeypatch):
    """The watch of the iterates reads sign(det K) off the solve's factorisation: LAPACK pivots and U
    (dense), SuperLU's permutations (parity by pointer doubling) and U (sparse) — against numpy's det."""
    import scipy.sparse as sp

    rng = np.random.default_rng(7)
    for n in (1, 2, 5, 40):
        for _ in range(10):
            A = rng.normal(size=(n, n)) * (rng.random((n, n)) < 0.4) + np.diag(rng.normal(size=n))
            ref = np.sign(np.linalg.det(A))
            for dense, K in ((True, A), (False, sp.csc_matrix(A))):
                sign = []
                try:
                    newton._solve(K, np.ones(n), dense, sign)
                except newton._Singular:
                    continue
                assert sign[0] == ref
    for n in (1, 3, 64, 1000):
        p = rng.permutation(n)
        cycles, seen = 0, np.zeros(n, bool)          # reference: explicit cycle count
        for i in range(n):
            if not seen[i]:
                cycles += 1
                j = i
                while not seen[j]:
                    seen[j] = True
                    j = p[j]
        assert newton._parity(p) == (-1.0 if (n - cycles) % 2 else 1.0)
