"""Compiled rod kernel (numba, optional extra ``fast``) against the NumPy reference (issue #14 goal 4).

Both paths evaluate the same formulas; on random 3D states with relative rotations up to near pi,
curved and pre-strained references, the end forces are bitwise equal (the loop repeats NumPy's
operations in NumPy's order and quaternion branch: a reference made stress free by NumPy arithmetic
stays exactly stress free, as tests/verification/test_buckling_imperfections.py requires) and the
tangents agree to 1e-14 relative (issue criterion 1e-12). Skipped when numba is not installed;
``BENDACT_NO_NUMBA=1`` forces the NumPy path.
"""

import numpy as np
import pytest

from bendact_cli.mechanics.elements import _rod_kernel
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers.newton import solve_newton

from tests.unit.test_beam_gem_tangent import random_elements

numba = pytest.importorskip("numba")

#: tangent: compiled vs NumPy (matrix products in another association; measured <= 2e-16)
AGREEMENT = 1e-14


def _numpy_reference(g, state):
    strains = g._strains(*state)
    return g._forces(strains), g._tangent_from(state[2], strains)


@pytest.fixture
def compiled(monkeypatch):
    monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
    fn = _rod_kernel.kernel()
    assert fn is not None, "numba imports but the kernel did not build"
    return fn


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("rotation_scale, strain", [(1e-9, 1e-3), (0.05, 0.01), (1.0, 0.1), (3.1, 0.3)])
@pytest.mark.parametrize("curved, pre_strained", [(False, False), (True, True)])
def test_compiled_kernel_matches_numpy(compiled, seed, rotation_scale, strain, curved, pre_strained):
    rng = np.random.default_rng(100 + seed)
    g, state = random_elements(rng, 25, rotation_scale, strain, curved, pre_strained)
    f_ref, K_ref = _numpy_reference(g, state)
    f, K = _rod_kernel.rod_forces_tangent(compiled, *state, g.rest_length, g.rest_curvature, g.rest_strain,
                                          g._CG, g._CK, True)
    assert np.array_equal(f, f_ref)
    scale = np.abs(K_ref).max(axis=(0, 1))
    assert np.all(np.abs(K - K_ref).max(axis=(0, 1)) <= AGREEMENT * scale)
    # the public methods (fused memo included) give the same on both paths
    assert np.array_equal(g.end_forces(*state), f_ref)
    assert np.all(np.abs(g.tangent(*state) - K_ref).max(axis=(0, 1)) <= AGREEMENT * scale)


def test_trace_branch_and_shepperd_branch_agree_across_pi(compiled):
    """Relative rotations just below and above 120 deg (trace 0: a batch with one trace <= 0 takes
    Shepperd's largest pivot for every element, the trace among the pivots) and close to pi."""
    rng = np.random.default_rng(7)
    g, (xa, xb, Ra, Rb) = random_elements(rng, 40, 1e-9, 0.05, True, False)
    from bendact_cli.mechanics import rotations as rot
    axis = rng.normal(size=(3, 40))
    axis /= np.linalg.norm(axis, axis=0)
    angles = np.concatenate([np.linspace(2.0, 2.2, 20), np.linspace(3.0, np.pi - 1e-6, 20)])
    Rb = rot.compose(Ra, rot.expm_so3(axis * angles))
    f_ref, K_ref = _numpy_reference(g, (xa, xb, Ra, Rb))
    f, K = _rod_kernel.rod_forces_tangent(compiled, xa, xb, Ra, Rb, g.rest_length, g.rest_curvature,
                                          g.rest_strain, g._CG, g._CK, True)
    assert np.array_equal(f, f_ref)
    assert np.all(np.abs(K - K_ref).max(axis=(0, 1)) <= AGREEMENT * np.abs(K_ref).max(axis=(0, 1)))


def test_fused_memo_is_not_reused_for_another_state_or_reference(compiled):
    """tangent() after end_forces() at a different state (or after the rest length changed) is
    evaluated afresh, not taken from the memo."""
    rng = np.random.default_rng(3)
    g, state = random_elements(rng, 10, 1.0, 0.1, True, True)
    g.end_forces(*state)
    moved = (state[0], state[1] + 1e-3, state[2], state[3])
    assert np.allclose(g.tangent(*moved), _numpy_reference(g, moved)[1], rtol=0, atol=1e-12 * np.abs(
        _numpy_reference(g, moved)[1]).max())
    g.end_forces(*state)
    object.__setattr__(g, "rest_length", g.rest_length * 1.01)
    K_ref = _numpy_reference(g, state)[1]
    assert np.abs(g.tangent(*state) - K_ref).max() <= AGREEMENT * np.abs(K_ref).max()


@pytest.mark.parametrize("n_elements, tip", [(8, (-300.0, 800.0, 150.0)), (20, (0.0, -2e3, 500.0))])
def test_newton_same_equilibrium_on_both_paths(monkeypatch, compiled, n_elements, tip):
    """A 3D cantilever under a tip force and moment: the Newton equilibria of both kernels agree."""
    def solve():
        x, F = straight_rod((0, 0, 0), (2.0, 0, 0), n_elements)
        from bendact_cli.mechanics.elements.beam_gem import BeamGEM
        sec = BeamSection(EA=1e7, GA2=4e6, GA3=4e6, GJ=2e4, EI2=1e4, EI3=3e4)
        b = ModelBuilder()
        idx = b.add_nodes(x, F)
        b.add_group(BeamGEM.chain(int(idx[0]), n_elements, sec, 2.0 / n_elements))
        b.hold(int(idx[0]), "all")
        b.add_load(int(idx[-1]), force=tip, moment=(500.0, 0.0, -800.0))
        return solve_newton(b.build(), load_steps=4, tol=1e-12)

    fast = solve()
    monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    assert _rod_kernel.kernel() is None
    slow = solve()
    assert fast.success and slow.success
    assert fast.iterations == slow.iterations
    assert np.abs(fast.x - slow.x).max() <= 1e-12 * np.abs(slow.x).max()
    assert np.abs(fast.frames - slow.frames).max() <= 1e-12
