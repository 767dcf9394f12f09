"""Modal analysis against closed forms (issue #15, bendact_cli/mechanics/modal.py).

* simply supported Euler-Bernoulli beam: f_n = n² π / (2 L²) √(EI / μ) (e.g. Clough & Penzien,
  Dynamics of Structures, eq. 18-34), converging as O(h²) on 8 ... 64 elements, consistent and lumped;
* taut string: f_n = n / (2 L) √(T / μ); and the exact frequencies of the *discrete* string,
  lumped ω_n = 2 √(T / (μ h²)) sin(n π / 2N) and consistent ω_n² = 6 T / (μ h²) (1 - cos θ) / (2 + cos θ),
  θ = n π / N (the linear element's mass matrix), which the engine must reproduce to rounding;
* axially loaded simply supported beam: ω_n² = (n π / L)⁴ EI / μ + (n π / L)² P / μ, i.e.
  f₁² ∝ 1 + P / P_cr (tension P > 0 and compression P < 0), the prestress entering through the
  geometric stiffness of the tangent;
* consistent vs lumped mass: two discretisations of one continuum converge to the same frequencies;
* the tied arch's first frequency converges with the mesh at the O(h²) of the element.
"""

import numpy as np
import pytest

from bendact_cli.design.tied_arch import TiedArchParams, analyse_tied_arch
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.modal import modal_analysis
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod
from bendact_cli.mechanics.solvers.newton import solve_newton

#: relative error of the first three beam frequencies on 64 elements (both lumpings; measured 2.9e-4 .. 2.6e-3)
BEAM_TOL_64 = 3e-3
#: O(h²): the error ratio between meshes h and h/2 on the two finest pairs (16/32, 32/64; measured
#: 3.97 .. 4.15); the coarse pair 8/16 is pre-asymptotic for mode 3 (up to 4.56) and only bounded
ORDER_BAND = (3.7, 4.3)
COARSE_ORDER_BAND = (3.5, 4.8)
#: discrete string: the engine against the exact discrete solution (rounding only)
DISCRETE_TOL = 1e-9
#: axially loaded beam, 32 elements: |(f / f0)² - (1 + P/(n² P_cr))| <= AXIAL_TOL (1 + |P/P_cr|)
#: (the discretisation errors of the bending and geometric parts; measured <= 1.4e-3 (1 + |P/P_cr|))
AXIAL_TOL = 1.5e-3


def beam(n, L=4.0, EI=23.72e3, mu=5.0, EA=1e9, axial=0.0, a2=(0, 0, 1)):
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n, a2=a2)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    sec = BeamSection(EA, EA, EA, EI, EI, EI, mass_per_length=mu)
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]), sec, x, F))
    b.hold(idx[0], ["ux", "uy"])
    b.hold(idx[-1], ["uy"])
    if axial:
        b.add_load(idx[-1], force=(axial, 0, 0))
    return b.build().planar(), x, F


def beam_exact(k, L=4.0, EI=23.72e3, mu=5.0):
    """Euler-Bernoulli: f_n = n² π / (2 L²) √(EI / μ) [Hz]."""
    k = np.asarray(k, float)
    return k**2 * np.pi / (2 * L**2) * np.sqrt(EI / mu)


def timoshenko_exact(k, L, EI, mu, GA, EA):
    """Simply supported Timoshenko beam, mode sin(nπx/L), rotary inertia μ r² with r² = EI/EA (the
    engine's homogeneous section): the lower root of
    (μ r²)(μ/GA) ω⁴ - [μ + μ r² q² + μ EI q²/GA] ω² + EI q⁴ = 0, q = nπ/L (Timoshenko, Young & Weaver,
    Vibration Problems in Engineering, §5.12) [Hz]. Shear and rotary inertia lower the EB value by
    O((q r)²) — 1e-4 on the stockier beam below, above the 64-element discretisation error."""
    q = np.asarray(k, float) * np.pi / L
    r2 = EI / EA
    a = mu * r2 * mu / GA
    b = mu + mu * r2 * q**2 + mu * EI * q**2 / GA
    c = EI * q**4
    w2 = (b - np.sqrt(b**2 - 4 * a * c)) / (2 * a)
    return np.sqrt(w2) / (2 * np.pi)


@pytest.mark.parametrize("lumping", ["consistent", "lumped"])
@pytest.mark.parametrize("L, EI, mu", [(4.0, 23.72e3, 5.0), (12.0, 2.0e6, 60.0)])
def test_simply_supported_beam_converges_at_second_order(lumping, L, EI, mu):
    """Error against the Timoshenko beam of the same section converges as O(h²); against
    Euler-Bernoulli the 64-element result is within BEAM_TOL_64."""
    EA = 1e9
    errors = []
    for n in (8, 16, 32, 64):
        m, x, F = beam(n, L, EI, mu, EA=EA)
        r = modal_analysis(m, x, F, n_modes=3, lumping=lumping, axes=(0, 1))
        assert r.labels == ["vertical"] * 3
        errors.append(np.abs(r.frequency / timoshenko_exact([1, 2, 3], L, EI, mu, EA, EA) - 1.0))
    errors = np.array(errors)                     # (mesh, mode)
    eb = np.abs(r.frequency / beam_exact([1, 2, 3], L, EI, mu) - 1.0)
    assert np.all(eb < BEAM_TOL_64), eb
    ratios = errors[:-1] / errors[1:]
    assert np.all((ratios[1:] > ORDER_BAND[0]) & (ratios[1:] < ORDER_BAND[1])), ratios
    assert np.all((ratios[0] > COARSE_ORDER_BAND[0]) & (ratios[0] < COARSE_ORDER_BAND[1])), ratios


def test_consistent_and_lumped_converge_to_each_other():
    """The two mass matrices are different discretisations: their gap closes as O(h²) too."""
    gaps = []
    for n in (8, 16, 32):
        m, x, F = beam(n)
        fc = modal_analysis(m, x, F, n_modes=3, lumping="consistent").frequency
        fl = modal_analysis(m, x, F, n_modes=3, lumping="lumped").frequency
        gaps.append(np.abs(fc / fl - 1.0))
    gaps = np.array(gaps)
    assert np.all(gaps[1:] < gaps[:-1] / 3.5), gaps


def string(n, L=10.0, T=5e3, mu=1.2, EA=2e7):
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    h = L / n
    b.add_group(Cable.cut(np.vstack([idx[:-1], idx[1:]]), EA, np.full(n, h / (1 + T / EA))))
    b.hold(idx[0])
    b.hold(idx[-1])
    return b.build().planar(), x, F


@pytest.mark.parametrize("n", [8, 16, 32])
@pytest.mark.parametrize("T, mu", [(5e3, 1.2), (40e3, 0.4)])
def test_taut_string(n, T, mu):
    L = 10.0
    m, x, F = string(n, L, T, mu)
    h, k = L / n, np.arange(1, 4)
    theta = k * np.pi / n
    for lumping in ("consistent", "lumped"):
        r = modal_analysis(m, x, F, n_modes=8, lumping=lumping, line_mass={"cables": mu}, axes=(0, 1))
        assert set(r.labels) == {"cable-local"}            # every mode lives in the cables
        transverse = r.frequency[r.shares["vertical"] > 0.5][:3]
        if lumping == "lumped":
            w = 2 * np.sqrt(T / (mu * h**2)) * np.sin(theta / 2)
        else:
            w = np.sqrt(6 * T / (mu * h**2) * (1 - np.cos(theta)) / (2 + np.cos(theta)))
        np.testing.assert_allclose(transverse, w / (2 * np.pi), rtol=DISCRETE_TOL)
        # and the continuum string, within the O(h²) discretisation error (both sides of it)
        cont = k / (2 * L) * np.sqrt(T / mu)
        err = transverse / cont - 1.0
        assert np.all(np.abs(err) < 0.7 * (k * np.pi / n) ** 2 / 12 + 1e-12)
        assert np.all(err > 0) if lumping == "consistent" else np.all(err < 0)


@pytest.mark.parametrize("ratio", [-0.9, -0.5, 0.5, 2.0])
def test_axially_loaded_beam_frequency_follows_the_axial_force(ratio):
    """Prestress through the geometric stiffness: f_n² ∝ 1 + P/(n² P_cr) (compression softens)."""
    L, EI, mu = 4.0, 23.72e3, 5.0
    Pcr = np.pi**2 * EI / L**2
    m0, x0, F0 = beam(32, L, EI, mu)
    f0 = modal_analysis(m0, x0, F0, n_modes=2).frequency
    m, x, F = beam(32, L, EI, mu, axial=ratio * Pcr)
    s = solve_newton(m, x, F)
    assert s.success
    f = modal_analysis(m, s.x, s.frames, n_modes=2).frequency
    expected = 1 + ratio / np.array([1.0, 4.0])
    np.testing.assert_allclose((f / f0) ** 2, expected, atol=AXIAL_TOL * (1 + abs(ratio)))


def test_sparse_shift_invert_matches_dense():
    m, x, F = beam(64)
    d = modal_analysis(m, x, F, n_modes=5, dense=True)
    s = modal_analysis(m, x, F, n_modes=5, dense=False)
    assert d.method == "dense" and s.method == "eigsh"
    np.testing.assert_allclose(s.frequency, d.frequency, rtol=1e-6)
    # same shapes (sign fixed by the convention of the largest entry positive)
    np.testing.assert_allclose(np.abs(np.einsum("ik,ik->k", s.phi, d.M @ d.phi)), 1.0, atol=1e-6)


def tied_arch(eps):
    p = TiedArchParams(rod_length=4.0, EI=23.72e3, EA=3.06e7, GA=5.9e6, deviator_positions=(1.0, 2.0, 3.0),
                       deviator_lengths=(0.3, 0.4, 0.3), cable_EA=8.6e6, cable_forces=(8000.0, 8000.0),
                       elements_per_segment=eps, rod_mass_per_length=2.0)
    r = analyse_tied_arch(p)
    assert r.success, r.message
    return r


def test_tied_arch_first_frequency_converges_with_the_mesh():
    """Activated (prestressed) tied arch of tests/unit/test_tied_arch.py with rod, deviator and cable
    masses: f₁ on 2, 4, 8, 16 elements per deviator spacing (measured 42.78, 40.39, 39.83, 39.69 Hz)
    converges monotonically with successive differences shrinking by ~4 (O(h²))."""
    f1 = []
    for eps in (2, 4, 8, 16):
        r = tied_arch(eps)
        md = modal_analysis(r.arch.model, r.activation.x, r.activation.frames, n_modes=3,
                            line_mass={"cables": 0.1, "deviators": 0.5}, axes=(0, 1))
        assert md.labels[0] == "vertical"
        f1.append(md.frequency[0])
    d = -np.diff(f1)
    assert np.all(d > 0)
    ratios = d[:-1] / d[1:]
    assert np.all((ratios > 3.4) & (ratios < 4.6)), (f1, ratios)
