"""Unit tests of the Reissner-Simo element (thesis section 3.4, eqs. 29-38)."""

import numpy as np
import pytest

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, arc_rod, straight_rod
from bendact_cli.mechanics.solvers.newton import element_tangent_fd

RNG = np.random.default_rng(7)
SECTION = BeamSection(EA=2.0e6, GA2=8.0e5, GA3=7.0e5, GJ=300.0, EI2=500.0, EI3=900.0)
ROUND_OFF = 1e-9  # relative, for quantities of size ~EA * strain
FD_REL = 1e-6     # central differences with h ~ 6e-6: truncation ~h^2, rounding ~eps/h


def random_state(m=6, strain=0.05):
    """m elements in random, strained configurations (lengths ~1, rotations ~0.5 rad)."""
    xa = RNG.normal(size=(3, m))
    Ra = rot.expm_so3(RNG.normal(size=(3, m)))
    rel = rot.expm_so3(RNG.normal(scale=0.5, size=(3, m)))
    Rb = rot.compose(Ra, rel)
    d = rot.matvec(Ra, np.array([1.0, 0.0, 0.0])[:, None] + strain * RNG.normal(size=(3, m)))
    return xa, xa + d, Ra, Rb


def element(m=6, curved=False):
    K0 = RNG.normal(scale=0.2, size=(3, m)) if curved else None
    return BeamGEM(nodes=np.array([np.arange(m), np.arange(m) + m]), section=SECTION,
                   rest_length=RNG.uniform(0.8, 1.2, m), rest_curvature=K0)


@pytest.mark.parametrize("curved", [False, True])
def test_rigid_body_translation_and_rotation(curved):
    g = element(curved=curved)
    xa, xb, Ra, Rb = random_state()
    f = g.end_forces(xa, xb, Ra, Rb)
    shift = np.array([3.0, -2.0, 5.0])[:, None]
    assert np.allclose(g.end_forces(xa + shift, xb + shift, Ra, Rb), f, rtol=ROUND_OFF, atol=ROUND_OFF * abs(f).max())
    Q = rot.expm_so3(np.array([0.3, -1.2, 2.0]))
    fr = g.end_forces(Q @ xa, Q @ xb, np.einsum("ij,jkn->ikn", Q, Ra), np.einsum("ij,jkn->ikn", Q, Rb))
    expected = np.concatenate([Q @ f[3 * k:3 * k + 3] for k in range(4)])
    assert np.allclose(fr, expected, atol=ROUND_OFF * abs(f).max())


def test_end_forces_are_self_equilibrated():
    """Force balance f_i + f_j = 0 and moment balance x_i×f_i + x_j×f_j + m_i + m_j = 0 (eq. 29)."""
    g = element(curved=True)
    xa, xb, Ra, Rb = random_state()
    f = g.end_forces(xa, xb, Ra, Rb)
    scale = abs(f).max()
    assert np.allclose(f[0:3] + f[6:9], 0.0, atol=ROUND_OFF * scale)
    moment = np.cross(xa, f[0:3], axis=0) + np.cross(xb, f[6:9], axis=0) + f[3:6] + f[9:12]
    assert np.allclose(moment, 0.0, atol=ROUND_OFF * scale * 10)


def test_tangent_matches_directional_derivative():
    """The 12-column numerical tangent reproduces the derivative along a random combined motion
    (translations + spins of both ends), computed independently with a Richardson-extrapolated
    central difference."""
    g = element(curved=True)
    xa, xb, Ra, Rb = random_state()
    K = element_tangent_fd(g, xa, xb, Ra, Rb)
    dq = RNG.normal(size=(12, xa.shape[1]))

    def moved(h):
        return g.end_forces(xa + h * dq[0:3], xb + h * dq[6:9],
                            np.einsum("ijn,jkn->ikn", rot.expm_so3(h * dq[3:6]), Ra),
                            np.einsum("ijn,jkn->ikn", rot.expm_so3(h * dq[9:12]), Rb))

    def cd(h):
        return (moved(h) - moved(-h)) / (2 * h)

    ref = (4 * cd(1e-4) - cd(2e-4)) / 3
    got = np.einsum("ijn,jn->in", K, dq)
    assert np.allclose(got, ref, atol=FD_REL * abs(ref).max())


def test_tangent_has_six_rigid_body_modes_and_is_symmetric_when_straight():
    """Zero-stiffness modes of one element = the 6 rigid-body motions. The tangent of a straight
    stress-free element is symmetric; for a curved one it is not (eq. 29 is the virtual work with
    linearly interpolated spins, not the exact variation of the strains of eqs. 30-38, which differ
    at O(Θ)); Newton uses the non-symmetric tangent as it is."""
    for x, F in (arc_rod((0, 0, 0), 5.0, 0.0, 0.4, 1), straight_rod((0, 0, 0), (1.0, 0.5, 0.2), 1)):
        g = BeamGEM.stress_free(np.array([[0], [1]]), SECTION, x, F)
        K = element_tangent_fd(g, x[:, [0]], x[:, [1]], F[:, :, [0]], F[:, :, [1]])[:, :, 0]
        s = np.linalg.svd(K, compute_uv=False)
        assert np.sum(s < 1e-7 * s[0]) == 6
    assert np.allclose(K, K.T, atol=FD_REL * abs(K).max())


def test_stress_free_reference_gives_zero_forces():
    x, F = arc_rod((100, 0, 0), 100.0, np.pi, 0.75 * np.pi, 8)
    nodes = np.array([np.arange(8), np.arange(1, 9)])
    g = BeamGEM.stress_free(nodes, SECTION, x, F)
    f = g.end_forces(x[:, nodes[0]], x[:, nodes[1]], F[:, :, nodes[0]], F[:, :, nodes[1]])
    assert abs(f).max() < 1e-6
    # the rest curvature of the arc (R = 100, 8 elements of 45/8 deg) is about a2 = ez:
    # Θ/L0 = phi / (2 R sin(phi/2))
    phi = np.pi / 4 / 8
    assert np.allclose(np.abs(g.rest_curvature[1]), phi / (2 * 100 * np.sin(phi / 2)))
    assert np.allclose(g.rest_curvature[[0, 2]], 0.0, atol=1e-12)


def test_patch_uniform_stretch():
    """Straight rod stretched uniformly: N = EA eps in every element, interior nodes balanced."""
    n = 5
    x, F = straight_rod((0, 0, 0), (5, 0, 0), n)
    g = BeamGEM.chain(0, n, SECTION, 0.9)
    nodes = g.nodes
    f = g.end_forces(x[:, nodes[0]], x[:, nodes[1]], F[:, :, nodes[0]], F[:, :, nodes[1]])
    res = g.section_resultants(x[:, nodes[0]], x[:, nodes[1]], F[:, :, nodes[0]], F[:, :, nodes[1]])
    assert np.allclose(res["force"][0], SECTION.EA * (1 / 0.9 - 1))
    assert np.allclose(res["force"][1:], 0) and np.allclose(res["moment"], 0)
    # interior node j: f_j of element j-1 plus f_i of element j
    assert np.allclose(f[6:9, :-1] + f[0:3, 1:], 0.0, atol=1e-6)


def test_patch_constant_curvature_and_twist():
    """Nodes on a regular polygon with frames turning uniformly: constant curvature, zero shear,
    interior nodes balanced (pure bending); uniform twist about a1: constant torque."""
    n, R = 8, 3.0
    x, F = arc_rod((0, 0, 0), R, 0.0, np.pi / 2, n)
    L0 = np.linalg.norm(np.diff(x, axis=1), axis=0)
    g = BeamGEM(nodes=np.array([np.arange(n), np.arange(1, n + 1)]), section=SECTION, rest_length=L0)
    st = (x[:, :-1], x[:, 1:], F[:, :, :-1], F[:, :, 1:])
    res = g.section_resultants(*st)
    theta = np.pi / 2 / n
    assert np.allclose(np.abs(res["curvature"][1]), theta / L0)
    assert np.allclose(res["strain"], 0.0, atol=1e-12)
    f = g.end_forces(*st)
    assert np.allclose(f[6:12, :-1] + f[0:6, 1:], 0.0, atol=1e-9)
    # twist: straight rod, frames rotated progressively about the axis
    xs, Fs = straight_rod((0, 0, 0), (4, 0, 0), 4)
    phi = np.linspace(0, 0.8, 5)
    Ft = np.einsum("ijn,jkn->ikn", rot.expm_so3(np.array([1.0, 0, 0])[:, None] * phi), Fs)
    gt = BeamGEM.chain(0, 4, SECTION, 1.0)
    rt = gt.section_resultants(xs[:, :-1], xs[:, 1:], Ft[:, :, :-1], Ft[:, :, 1:])
    assert np.allclose(rt["moment"][0], SECTION.GJ * 0.2) and np.allclose(rt["moment"][1:], 0, atol=1e-9)


def test_energy_is_quadratic_in_strains():
    g = element()
    xa, xb, Ra, Rb = random_state()
    res = g.section_resultants(xa, xb, Ra, Rb)
    e = g.energy(xa, xb, Ra, Rb)
    expected = 0.5 * g.rest_length * (np.sum(res["force"] * res["strain"], axis=0)
                                      + np.sum(res["moment"] * res["curvature"], axis=0))
    assert np.allclose(e, expected)


def test_bad_input_is_rejected():
    with pytest.raises(DesignError, match="rest"):
        BeamGEM.chain(0, 3, SECTION, -1.0)
    with pytest.raises(DesignError, match="itself"):
        BeamGEM(nodes=np.array([[0], [0]]), section=SECTION, rest_length=1.0)
    with pytest.raises(DesignError, match="GJ"):
        BeamGEM.chain(0, 2, BeamSection(EA=1, GA2=1, GA3=1, GJ=-1, EI2=1, EI3=1), 1.0)


def test_material_stiffness_is_symmetric_psd_with_the_rigid_body_null_space():
    """K_m = Bᵀ C B / L0 (the coupled DR mass): symmetric and positive semi-definite in any state,
    zero on the 6 rigid-body motions (translation; rotation δx = ε × x, spins ε) and non-zero on
    everything else."""
    g = element(curved=True)
    xa, xb, Ra, Rb = random_state()
    K = g.material_stiffness(xa, xb, Ra, Rb)
    for k in range(K.shape[2]):
        Ke = K[:, :, k]
        assert np.allclose(Ke, Ke.T, atol=ROUND_OFF * abs(Ke).max())
        w = np.linalg.eigvalsh(Ke)
        assert w.min() > -ROUND_OFF * w.max()
        assert np.sum(w < 1e-9 * w.max()) == 6
        eps = RNG.normal(size=3)
        rigid = np.concatenate([np.cross(eps, xa[:, k]), eps, np.cross(eps, xb[:, k]), eps])
        shift = np.tile(np.concatenate([RNG.normal(size=3), np.zeros(3)]), 2)
        for q in (rigid, shift):
            assert np.allclose(Ke @ q, 0.0, atol=ROUND_OFF * abs(Ke).max() * np.abs(q).max())


def test_material_stiffness_is_the_tangent_of_the_unstressed_straight_element():
    """With no stress (no geometric stiffness) and no relative rotation (T(Θ) = 1), K_m equals
    the numerical tangent of the end forces."""
    x, F = straight_rod((0, 0, 0), (1.0, 0.5, 0.2), 1)
    g = BeamGEM.stress_free(np.array([[0], [1]]), SECTION, x, F)
    states = (x[:, [0]], x[:, [1]], F[:, :, [0]], F[:, :, [1]])
    K_fd = element_tangent_fd(g, *states)
    assert np.allclose(g.material_stiffness(*states), K_fd, atol=FD_REL * abs(K_fd).max())
