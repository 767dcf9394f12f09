"""Analytic consistent tangent of the Reissner-Simo element (issue #14, goal 1).

The oracle is the central-difference tangent ``newton.element_tangent_fd`` of the same end forces
(perturbations x + h e_k and exp(h e_k^) Λ, the parameterisation of eq. 47), and a Richardson-
extrapolated directional derivative for a second, independent check.
"""

import numpy as np
import pytest

from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers.newton import _Pattern, assemble_tangent, element_tangent_fd, solve_newton
from tests.conftest import FDOnly

#: agreement analytic vs central differences (h ~ 6e-6: truncation ~h^2 |f'''|, rounding ~eps/h);
#: the issue's criterion
FD_AGREEMENT = 1e-6


def random_elements(rng, m, rotation_scale, strain, curved, pre_strained):
    """m elements in random 3D states: absolute frames anywhere, relative rotations of size
    ``rotation_scale`` rad (up to near pi), chords off the tangent by ``strain``."""
    section = BeamSection(EA=rng.uniform(1e5, 1e7), GA2=rng.uniform(1e5, 1e6), GA3=rng.uniform(1e5, 1e6),
                          GJ=rng.uniform(1e2, 1e4), EI2=rng.uniform(1e2, 1e4), EI3=rng.uniform(1e2, 1e4))
    K0 = rng.normal(scale=0.3, size=(3, m)) if curved else None
    G0 = (np.array([[1.0], [0.0], [0.0]]) + rng.normal(scale=0.05, size=(3, m))) if pre_strained else None
    g = BeamGEM(nodes=np.array([np.arange(m), np.arange(m) + m]), section=section,
                rest_length=rng.uniform(0.2, 2.0, m), rest_curvature=K0, rest_strain=G0)
    xa = rng.normal(size=(3, m))
    Ra = rot.expm_so3(rng.normal(scale=2.0, size=(3, m)))
    axis = rng.normal(size=(3, m))
    axis /= np.linalg.norm(axis, axis=0)
    rel = rot.expm_so3(axis * rng.uniform(0.0, rotation_scale, m))
    Rb = rot.compose(Ra, rel)
    chord = rot.matvec(Ra, np.array([1.0, 0.0, 0.0])[:, None] + strain * rng.normal(size=(3, m)))
    xb = xa + chord * g.rest_length
    return g, (xa, xb, Ra, Rb)


def relative_error(K, K_ref):
    """Per element: max |K - K_ref| over max |K_ref| (12 x 12 blocks)."""
    return np.abs(K - K_ref).max(axis=(0, 1)) / np.abs(K_ref).max(axis=(0, 1))


@pytest.mark.parametrize("seed", range(4))
@pytest.mark.parametrize("rotation_scale, strain", [(1e-9, 1e-3), (0.05, 0.01), (1.0, 0.1), (3.0, 0.3)])
@pytest.mark.parametrize("curved, pre_strained", [(False, False), (True, False), (True, True)])
def test_analytic_tangent_equals_central_differences(seed, rotation_scale, strain, curved, pre_strained):
    rng = np.random.default_rng(100 * seed + int(10 * rotation_scale))
    g, state = random_elements(rng, 40, rotation_scale, strain, curved, pre_strained)
    K = g.tangent(*state)
    assert K.shape == (12, 12, 40) and np.all(np.isfinite(K))
    assert relative_error(K, element_tangent_fd(g, *state)).max() < FD_AGREEMENT


def test_analytic_tangent_at_zero_relative_rotation():
    """Θ = 0 exactly (the series branches of T and T⁻¹): a straight element, stressed and not."""
    x, F = straight_rod((0.0, 0.0, 0.0), (1.0, 0.4, -0.3), 1)
    section = BeamSection(EA=2e6, GA2=8e5, GA3=7e5, GJ=300.0, EI2=500.0, EI3=900.0)
    for L0 in (np.linalg.norm(x[:, 1] - x[:, 0]), 0.9):
        g = BeamGEM(nodes=np.array([[0], [1]]), section=section, rest_length=L0)
        state = (x[:, [0]], x[:, [1]], F[:, :, [0]], F[:, :, [1]])
        K, K_fd = g.tangent(*state), element_tangent_fd(g, *state)
        assert relative_error(K, K_fd).max() < FD_AGREEMENT


def test_analytic_tangent_along_a_combined_motion():
    """K dq against a Richardson-extrapolated directional derivative of the end forces along a
    random combined motion of both ends (an oracle independent of the per-column differences)."""
    rng = np.random.default_rng(5)
    g, (xa, xb, Ra, Rb) = random_elements(rng, 12, 2.0, 0.1, True, True)
    dq = rng.normal(size=(12, 12))

    def moved(h):
        return g.end_forces(xa + h * dq[0:3], xb + h * dq[6:9],
                            np.einsum("ijn,jkn->ikn", rot.expm_so3(h * dq[3:6]), Ra),
                            np.einsum("ijn,jkn->ikn", rot.expm_so3(h * dq[9:12]), Rb))

    def cd(h):
        return (moved(h) - moved(-h)) / (2.0 * h)

    ref = (4.0 * cd(1e-4) - cd(2e-4)) / 3.0
    got = np.einsum("ijn,jn->in", g.tangent(xa, xb, Ra, Rb), dq)
    assert np.abs(got - ref).max() < FD_AGREEMENT * np.abs(ref).max()


def _cantilever(n_elements, tip_load, EA=1e5):
    """Straight cantilever along x (2 m), clamped at x = 0, a transverse + axial tip force and a
    tip moment (large rotations: the tip turns by more than 1 rad)."""
    x, F = straight_rod((0.0, 0.0, 0.0), (2.0, 0.0, 0.0), n_elements)
    section = BeamSection(EA=EA, GA2=EA / 2.5, GA3=EA / 2.5, GJ=800.0, EI2=1000.0, EI3=1000.0)
    b = ModelBuilder()
    b.add_nodes(x, F)
    b.add_group(BeamGEM.chain(0, n_elements, section, 2.0 / n_elements))
    b.hold(0, "all")
    b.add_load(n_elements, force=tip_load, moment=(0.0, 0.0, 200.0))
    return b.build()


def _newton_step(model, pattern, x, F, K=None):
    """One full Newton step (spatial spin update, eq. 47); returns the new state."""
    r = pattern.reduce(model.residual(x, F, 1.0))
    K = assemble_tangent(model, x, F, pattern) if K is None else K
    D = pattern.expand(np.linalg.solve(K, r))
    return x + D[:3], np.einsum("ijn,jkn->ikn", rot.expm_so3(D[3:]), F)


def _residual(model, pattern, x, F):
    return float(np.abs(pattern.reduce(model.residual(x, F, 1.0))).max())


@pytest.mark.parametrize("n_elements", [4, 8, 16])
@pytest.mark.parametrize("tip_load", [(-300.0, 800.0, 150.0), (100.0, 300.0, -400.0)])
def test_newton_converges_quadratically_with_the_analytic_tangent(n_elements, tip_load):
    """From the equilibrium perturbed by ε δ (random δ over all free DoFs), one Newton step leaves
    a residual r1 = C r0²: the log-log slope of r1 against r0 over ε = 3e-5 .. 3e-6 is 2.
    A tangent frozen at the unloaded start (a modified Newton) gives slope 1 on the same states,
    so the test can tell the two apart."""
    SLOPE_TOL = 0.1
    model = _cantilever(n_elements, tip_load)
    sol = solve_newton(model, load_steps=4, tol=1e-13)
    assert sol.success, sol.message
    pattern = _Pattern(model, model.free_dofs())
    delta = pattern.expand(np.random.default_rng(n_elements).normal(size=pattern.nf))
    K_start = assemble_tangent(model, model.positions, model.frames, pattern)

    def residuals(eps, K=None):
        x = sol.x + eps * delta[:3]
        F = np.einsum("ijn,jkn->ikn", rot.expm_so3(eps * delta[3:]), sol.frames)
        return _residual(model, pattern, x, F), _residual(model, pattern, *_newton_step(model, pattern, x, F, K))

    eps = np.array([3e-5, 1e-5, 3e-6])
    r0, r1 = np.array([residuals(e) for e in eps]).T
    slope = np.diff(np.log(r1)) / np.diff(np.log(r0))
    assert np.all(np.abs(slope - 2.0) < SLOPE_TOL), (slope, r0, r1)
    r0m, r1m = np.array([residuals(e, K_start) for e in eps]).T
    slope_modified = np.diff(np.log(r1m)) / np.diff(np.log(r0m))
    assert np.all(np.abs(slope_modified - 1.0) < SLOPE_TOL), slope_modified


def test_newton_uses_the_analytic_tangent_and_matches_the_fd_solution():
    """Same equilibrium whether the tangent is analytic or numerical (only the path to it differs)."""

    model = _cantilever(8, (-300.0, 800.0, 150.0))
    a = solve_newton(model, load_steps=2, tol=1e-11)
    model_fd = model.with_groups(tuple(FDOnly(g) for g in model.groups))
    assert not hasattr(model_fd.groups[0], "tangent")
    b = solve_newton(model_fd, load_steps=2, tol=1e-11)
    assert a.success and b.success
    assert np.abs(a.x - b.x).max() < 1e-9 * 2.0
    # a tangent exact to 1e-10 instead of 1e-6..1e-10 changes the iterates only below tolerance
    assert abs(a.iterations - b.iterations) <= 2


@pytest.mark.parametrize("compiled", [False, True])
def test_residual_then_tangent_memo_is_exact_and_state_checked(monkeypatch, compiled):
    """The fused memo (end_forces keeps what tangent needs at that state, NumPy path) gives the tangent
    of a fresh evaluation, and is not used at another state, after the reference changed, or twice."""
    if compiled:
        pytest.importorskip("numba")
        monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
    else:
        monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    rng = np.random.default_rng(11)
    g, state = random_elements(rng, 12, 2.0, 0.1, True, True)
    fresh = np.array(g.tangent(*state))
    g.end_forces(*state)
    # the NumPy path keeps its strains for the tangent; the compiled path keeps nothing (it recomputes)
    assert (g._memo[0] is not None) == (not compiled)
    assert np.array_equal(g.tangent(*state), fresh)
    assert g._memo[0] is None                       # used once
    other = (state[0], state[1] + 1e-3, state[2], state[3])
    g.end_forces(*state)
    K_other = g.tangent(*other)
    assert np.array_equal(K_other, np.array(BeamGEM(g.nodes, g.section, g.rest_length, g.rest_curvature,
                                                    g.rest_strain).tangent(*other)))
    g.end_forces(*state)
    object.__setattr__(g, "rest_length", g.rest_length * 1.01)   # what a stage does to a shortened member
    g2 = BeamGEM(g.nodes, g.section, g.rest_length, g.rest_curvature, g.rest_strain)
    assert np.array_equal(g.tangent(*state), np.array(g2.tangent(*state)))
