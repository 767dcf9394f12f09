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


def _reference_constants(section, n):
    """C_Γ, C_K as the constructor built them before the scalar fast path (BeamSection.arrays)."""
    s = section.arrays(n)
    return np.array([s["EA"], s["GA2"], s["GA3"]]), np.array([s["GJ"], s["EI2"], s["EI3"]])


@pytest.mark.parametrize("section", [
    BeamSection(EA=1e7, GA2=4e6, GA3=4e6, GJ=2e4, EI2=1e4, EI3=3e4),
    BeamSection(EA=3, GA2=1.5, GA3=np.float64(1.25), GJ=0.1, EI2=1e-3, EI3=7),        # ints, NumPy scalar
    BeamSection(EA=np.linspace(1e6, 2e6, 6), GA2=4e6, GA3=4e6, GJ=2e4, EI2=np.arange(1.0, 7.0), EI3=3e4),
])
def test_constructor_section_constants_equal_the_checked_arrays(section):
    for n in (0, 1, 6):
        if np.ndim(section.EA) and n != 6:            # per-element arrays: their own length only
            continue
        g = BeamGEM.chain(0, n, section, 0.25)
        CG, CK = _reference_constants(section, n)
        assert g._CG.shape == (3, n) and g._CK.shape == (3, n)
        assert np.array_equal(g._CG, CG) and np.array_equal(g._CK, CK)
        assert g._CG.dtype == float and g._CG.flags.c_contiguous and g._CK.flags.c_contiguous


@pytest.mark.parametrize("key, value", [("EA", 0.0), ("GA3", -1.0), ("EI2", np.nan), ("GJ", np.inf),
                                        ("EI3", np.array([1.0, -2.0, 3.0]))])
def test_constructor_rejects_bad_stiffness_naming_the_key(key, value):
    from bendact_cli.errors import DesignError
    kw = dict(EA=1e7, GA2=4e6, GA3=4e6, GJ=2e4, EI2=1e4, EI3=3e4)
    kw[key] = value
    with pytest.raises(DesignError) as e:
        BeamGEM.chain(0, 3, BeamSection(**kw), 0.5)
    assert e.value.key == f"section.{key}"


@pytest.mark.parametrize("L0", [0.0, -0.1, np.nan, np.inf, [0.5, 0.5, np.nan]])
def test_constructor_rejects_bad_rest_length(L0):
    from bendact_cli.errors import DesignError
    sec = BeamSection(EA=1e7, GA2=4e6, GA3=4e6, GJ=2e4, EI2=1e4, EI3=3e4)
    with pytest.raises(DesignError, match="rest .target. element lengths must be positive"):
        BeamGEM.chain(0, 3, sec, L0)
    with pytest.raises(DesignError, match="joins a node to itself"):
        BeamGEM(np.array([[0, 1], [1, 1]]), sec, 0.5)


def test_compiled_strains_on_strided_inputs_within_one_ulp_of_the_stretch(monkeypatch):
    """Element states gathered by fancy indexing (x[:, nodes]: the element axis is not the fastest in
    memory) make NumPy's einsum pick another summation order for Λrᵀ d; the kernel always sums in the
    fixed order. The strains then differ by at most an ulp of the stretch Λrᵀ d / L0 (~1), everything
    else (curvature, moment, frame, midpoint) stays bitwise equal."""
    pytest.importorskip("numba")
    from bendact_cli.mechanics import rotations as rot
    rng = np.random.default_rng(21)
    for n in (7, 40, 63):
        s = np.linspace(0.0, 1.0, n + 1)
        x = np.array([4.0 * s, 0.6 * np.sin(np.pi * s), 0.05 * s]) + 1e-3 * rng.normal(size=(3, n + 1))
        F = rot.expm_so3(np.array([0.1 * np.sin(2 * np.pi * s), 0.05 * s, 0.8 * np.cos(np.pi * s)]))
        sec = BeamSection(EA=2e7, GA2=8e6, GA3=8e6, GJ=900.0, EI2=1200.0, EI3=1200.0)
        g = BeamGEM.chain(0, n, sec, 4.0 / n)
        a, b = g.nodes
        state = (x[:, a], x[:, b], F[:, :, a], F[:, :, b])
        monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
        sr_c = g.section_resultants(*state)
        monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
        sr_n = g.section_resultants(*state)
        stretch = np.abs(sr_n["strain"] + g.rest_strain)
        assert np.all(np.abs(sr_c["strain"] - sr_n["strain"]) <= np.spacing(np.maximum(stretch, 1.0)))
        for k in ("curvature", "moment", "frame", "midpoint"):
            assert np.array_equal(sr_c[k], sr_n[k]), k
