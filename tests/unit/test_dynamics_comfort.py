"""design/dynamics.py: ψ, equivalent pedestrians, resonant peak, comfort rows, spec validation — hand numbers."""

import numpy as np
import pytest

from bendact_cli.design.dynamics import (ACCELERATION_LIMITS, DynamicsSpec, comfort_assessment, crowd_load_amplitude,
                                         equivalent_pedestrians, footbridge_modes, psi, resonant_peak_acceleration)
from bendact_cli.errors import DesignError
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod


@pytest.mark.parametrize("f, expected", [(1.0, 0.0), (1.25, 0.0), (1.475, 0.5), (1.7, 1.0), (2.0, 1.0), (2.1, 1.0),
                                         (2.2, 0.5), (2.3, 0.0), (2.4, 0.0), (5.0, 0.0)])
def test_psi_vertical_first_harmonic(f, expected):
    assert psi(f, "vertical", 1) == pytest.approx(expected)


@pytest.mark.parametrize("f, expected", [(2.5, 0.0), (2.95, 0.5), (3.4, 1.0), (4.0, 1.0), (4.4, 0.5), (4.6, 0.0)])
def test_psi_vertical_second_harmonic(f, expected):
    assert psi(f, "vertical", 2) == pytest.approx(expected)


@pytest.mark.parametrize("f, expected", [(0.4, 0.0), (0.6, 0.5), (0.7, 1.0), (0.9, 1.0), (1.1, 0.5), (1.2, 0.0), (2.0, 0.0)])
def test_psi_lateral(f, expected):
    assert psi(f, "lateral", 1) == pytest.approx(expected)
    assert psi(f, "lateral", 2) == 0.0            # not modelled


def test_equivalent_pedestrians_and_load_hand_numbers():
    # class II, 60 m2: n = 48, n' = 10.8 sqrt(0.01 * 48) = 7.4824; p = 0.8 * 280 * 7.4824 / 48 = 34.918 N/m2
    assert equivalent_pedestrians(48.0, 0.01, 0.8) == pytest.approx(10.8 * np.sqrt(0.48))
    assert crowd_load_amplitude(2.0, "vertical", 0.8, 60.0, 0.01) == pytest.approx(34.918, rel=1e-4)
    # class I, 60 m2: n = 60, n' = 1.85 sqrt(60) = 14.330; lateral p = 1.0 * 35 * 14.330 / 60 = 8.3593 N/m2
    assert crowd_load_amplitude(0.8, "lateral", 1.0, 60.0, 0.01) == pytest.approx(8.3593, rel=1e-4)
    # half the ψ plateau: 1.475 Hz -> half the load
    assert crowd_load_amplitude(1.475, "vertical", 0.8, 60.0, 0.01) == pytest.approx(34.918 / 2, rel=1e-4)


def test_resonant_peak_single_dof():
    # F = 1000 N, m* = 5000 kg, zeta = 2 %: a = 1000 / (2 * 0.02 * 5000) = 5 m/s2
    assert resonant_peak_acceleration(1000.0, 5000.0, 0.02) == pytest.approx(5.0)


def ss_beam(f1=2.0, L=20.0, mu=500.0, n=60):
    EI = (2 * L**2 * f1 / np.pi) ** 2 * mu
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]),
                                    BeamSection(1e6 * EI, 1e6 * EI, 1e6 * EI, EI, EI, EI, mass_per_length=mu), x, F))
    b.hold(idx[0], ["ux", "uy"])
    b.hold(idx[-1], ["uy"])
    return b.build().planar(), x, F, idx


@pytest.mark.parametrize("zeta, cls", [(0.01, "II"), (0.02, "III"), (0.015, "I")])
def test_uniform_beam_resonance_against_the_hand_formula(zeta, cls):
    """Simply supported uniform deck, mode 1 (sin): m* = μ L / 2, F* = p w ∫|sin| = p w 2L/π, so
    a = F*/(2ζ m*) = 2 p w / (π ζ μ)."""
    L, mu, w = 20.0, 500.0, 3.0
    m, x, F, idx = ss_beam(2.0, L, mu)
    spec = DynamicsSpec(modes=2, mass="lumped", damping_ratio=zeta, pedestrian_class=cls, deck_width=w)
    md = footbridge_modes(m, x, F, spec, axes=(0, 1))
    h = np.diff(x[0])
    trib = np.zeros(x.shape[1])
    trib[:-1] += h / 2
    trib[1:] += h / 2
    rows = comfort_assessment(md, idx, trib * w, (0, 1), spec)
    r = rows[0]
    assert r.label == "vertical" and r.required and r.frequency == pytest.approx(2.0, rel=1e-3)
    p = crowd_load_amplitude(r.frequency, "vertical", spec.crowd_density, L * w, zeta)
    assert r.load == pytest.approx(float(p))
    assert r.modal_mass == pytest.approx(mu * L / 2, rel=2e-3)
    assert r.acceleration == pytest.approx(2 * p * w / (np.pi * zeta * mu), rel=3e-3)
    assert r.passed == (r.acceleration <= ACCELERATION_LIMITS["vertical"])


def test_second_harmonic_of_the_second_mode():
    """f1 = 1 Hz (ψ = 0: no first-harmonic load), f2 = 4 Hz on the second-harmonic plateau (70 N per
    pedestrian): antisymmetric sin(2πx/L) has ∫|φ| = 2L/π as well, m* = μL/2."""
    L, mu, w, zeta = 20.0, 500.0, 3.0, 0.01
    m, x, F, idx = ss_beam(1.0, L, mu)
    spec = DynamicsSpec(modes=2, mass="lumped", damping_ratio=zeta, pedestrian_class="II", deck_width=w)
    md = footbridge_modes(m, x, F, spec, axes=(0, 1))
    trib = np.zeros(x.shape[1])
    trib[:-1] += np.diff(x[0]) / 2
    trib[1:] += np.diff(x[0]) / 2
    r1, r2 = comfort_assessment(md, idx, trib * w, (0, 1), spec)
    assert r1.acceleration == 0.0 and r1.passed
    assert r2.frequency == pytest.approx(4.0, rel=5e-3) and r2.harmonic == 2 and r2.psi == pytest.approx(1.0)
    p2 = 0.8 * 70.0 * 10.8 * np.sqrt(zeta * 0.8 * L * w) / (0.8 * L * w)
    assert r2.load == pytest.approx(p2)
    assert r2.acceleration == pytest.approx(2 * p2 * w / (np.pi * zeta * mu), rel=5e-3)


def test_stiff_modes_need_no_check():
    m, x, F, idx = ss_beam(8.0)
    spec = DynamicsSpec(modes=1)
    md = footbridge_modes(m, x, F, spec, axes=(0, 1))
    r = comfort_assessment(md, idx, np.ones(idx.size), (0, 1), spec)[0]
    assert not r.required and r.passed


@pytest.mark.parametrize("kw, key", [(dict(damping_ratio=0.0), "dynamics.damping_ratio"),
                                     (dict(damping_ratio=0.5), "dynamics.damping_ratio"),
                                     (dict(mass="diagonal"), "dynamics.mass"),
                                     (dict(modes=0), "dynamics.modes"),
                                     (dict(pedestrian_class="V"), "dynamics.pedestrian_class"),
                                     (dict(deck_mass=-1.0), "dynamics.deck_mass")])
def test_bad_dynamics_input_names_the_key(kw, key):
    with pytest.raises(DesignError) as e:
        DynamicsSpec(**kw)
    assert e.value.key == key


def test_unknown_member_in_line_mass():
    m, x, F, idx = ss_beam()
    with pytest.raises(DesignError) as e:
        footbridge_modes(m, x, F, DynamicsSpec(line_mass={"hangers": 1.0}))
    assert e.value.key == "dynamics.line_mass.hangers"
