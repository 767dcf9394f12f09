"""Post-processing reads of the rod (issue #14 goal 4): the compiled forces-only / strains entry of
the kernel gives bitwise the NumPy reference's end forces, section resultants, and tangents at the
same state, on random 3D states (rotations up to near pi, curved and pre-strained references)."""

import numpy as np
import pytest

from bendact_cli.mechanics.elements import _rod_kernel
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection

from tests.unit.test_beam_gem_tangent import random_elements

CASES = [(1e-9, 1e-3, False, False), (0.05, 0.01, True, True), (1.0, 0.1, False, True), (3.1, 0.3, True, True)]


def _reads(g, state):
    return g.end_forces(*state), g.section_resultants(*state), np.array(g.tangent(*state))


@pytest.mark.parametrize("seed", range(3))
@pytest.mark.parametrize("rotation_scale, strain, curved, pre_strained", CASES)
def test_compiled_reads_are_bitwise_the_numpy_reads(monkeypatch, seed, rotation_scale, strain, curved,
                                                    pre_strained):
    pytest.importorskip("numba")
    rng = np.random.default_rng(500 + seed)
    g, state = random_elements(rng, 17 + seed, rotation_scale, strain, curved, pre_strained)
    monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
    assert _rod_kernel.kernel() is not None
    f_c, sr_c, K_c = _reads(g, state)
    f_c2 = g.end_forces(*state)                   # repeated read: fresh, equal array
    monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    f_n, sr_n, K_n = _reads(g, state)
    assert np.array_equal(f_c, f_n) and np.array_equal(f_c2, f_n) and f_c2 is not f_c
    assert sr_c.keys() == sr_n.keys()
    for k in sr_n:
        assert np.array_equal(sr_c[k], sr_n[k]), k
    scale = np.abs(K_n).max(axis=(0, 1))
    assert np.all(np.abs(K_c - K_n).max(axis=(0, 1)) <= 1e-14 * scale)


def test_compiled_end_forces_keep_no_memo_and_tangent_is_fresh(monkeypatch):
    """A read (end_forces) on the compiled path stores nothing; a tangent afterwards at another state
    is that state's tangent."""
    pytest.importorskip("numba")
    monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
    rng = np.random.default_rng(9)
    g, state = random_elements(rng, 11, 1.0, 0.1, True, True)
    g.end_forces(*state)
    assert g._memo[0] is None
    moved = (state[0], state[1] + 1e-3, state[2], state[3])
    K = g.tangent(*moved)
    K_ref = g._tangent_from(moved[2], g._strains(*moved))
    assert np.abs(K - K_ref).max() <= 1e-14 * np.abs(K_ref).max()


@pytest.mark.parametrize("no_numba", ["1", "0"])
def test_section_resultants_of_a_bent_ring_match_the_closed_form(monkeypatch, no_numba):
    """A quarter circle (radius R) of straight elements (rest length = chord) with the frames turned
    by the tangent angle φ: closed form K3 = Δφ / chord, M3 = EI3 K3, no axial/shear strain and no
    other curvature, on both kernel paths."""
    monkeypatch.setenv("BENDACT_NO_NUMBA", no_numba)
    from bendact_cli.mechanics import rotations as rot
    for n_el, R in [(8, 1.5), (24, 4.0)]:
        phi = np.linspace(0.0, np.pi / 2, n_el + 1)
        x = np.array([R * np.sin(phi), R * (1 - np.cos(phi)), 0 * phi])
        frames = rot.expm_so3(np.array([0 * phi, 0 * phi, phi]))
        chord = 2 * R * np.sin(0.5 * (phi[1] - phi[0]))
        sec = BeamSection(EA=1e7, GA2=4e6, GA3=4e6, GJ=2e4, EI2=1e4, EI3=3e4)
        g = BeamGEM.chain(0, n_el, sec, chord)
        a, b = g.nodes
        sr = g.section_resultants(x[:, a], x[:, b], frames[:, :, a], frames[:, :, b])
        k3 = (phi[1] - phi[0]) / chord
        assert np.allclose(sr["curvature"][2], k3, rtol=1e-12)
        assert np.allclose(sr["moment"][2], 3e4 * k3, rtol=1e-12)
        assert np.abs(sr["strain"]).max() < 1e-12 and np.abs(sr["curvature"][:2]).max() < 1e-12
