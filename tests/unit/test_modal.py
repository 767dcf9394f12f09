"""Unit tests of mechanics/modal.py: mass assembly, slack cables, bad input, invariance, participation."""

import numpy as np
import pytest

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.elements.cable import Cable
from bendact_cli.mechanics.modal import mass_matrix, modal_analysis
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, straight_rod


def rod_model(n=10, mu=3.0, L=2.0, a2=(0, 0, 1), hold_all=False, R=np.eye(3)):
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n, a2=a2)
    x = R @ x
    F = np.einsum("ij,jkn->ikn", R, F)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    sec = BeamSection(1e8, 4e7, 4e7, 3e3, 4e3, 5e3, mass_per_length=mu)
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]), sec, x, F))
    b.hold(idx[0], "all")
    if hold_all:
        b.hold(idx[-1], "all")
    return b.build(), x, F


@pytest.mark.parametrize("lumping", ["consistent", "lumped"])
def test_total_mass_and_rotary_inertia(lumping):
    """Rigid translation: rᵀ M r = μ L + point masses in every direction; rigid rotation about the rod axis:
    the polar inertia μ L (I2 + I3)/A with I/A = EI/EA."""
    m, x, F = rod_model(mu=3.0, L=2.0)
    nodal = np.zeros(x.shape[1])
    nodal[4] = 7.0
    M = mass_matrix(m, x, F, nodal_mass=nodal, lumping=lumping, full=True)
    n = x.shape[1]
    for d in range(3):
        r = np.zeros((6, n))
        r[d] = 1.0
        v = r.T.ravel()
        assert v @ (M @ v) == pytest.approx(3.0 * 2.0 + 7.0, rel=1e-12)
    r = np.zeros((6, n))
    r[3] = 1.0                                   # spin about the rod axis x (no translation: axis on the rod)
    v = r.T.ravel()
    assert v @ (M @ v) == pytest.approx(3.0 * 2.0 * (4e3 + 5e3) / 1e8, rel=1e-12)


def test_rotated_structure_has_the_same_frequencies():
    R = rot.rotation_about_axis(np.array([1.0, 2.0, 0.5]), 0.7)
    m0, x0, F0 = rod_model()
    m1, x1, F1 = rod_model(R=R)
    f0 = modal_analysis(m0, x0, F0, n_modes=6).frequency
    f1 = modal_analysis(m1, x1, F1, n_modes=6).frequency
    np.testing.assert_allclose(f1, f0, rtol=1e-7)   # rounding of the rotated tangent (measured 2e-8)


def test_effective_masses_sum_to_the_total_mass_over_all_modes():
    """Σ over all modes of Γ_d² = rᵀ M r (completeness of the mass-normalised modes)."""
    m, x, F = rod_model(n=4)
    nf = int(m.free_dofs().sum())
    r = modal_analysis(m, x, F, n_modes=nf, dense=True)
    np.testing.assert_allclose(r.effective_mass[:3].sum(axis=1), r.total_mass, rtol=1e-9)
    np.testing.assert_allclose(r.phi.T @ (r.M @ r.phi), np.eye(nf), atol=1e-9)


def test_slack_cable_adds_no_stiffness():
    """A beam hung on a slack cable vibrates as the bare cantilever; taut, the cable stiffens it."""
    x, F = straight_rod((0, 0, 0), (2.0, 0, 0), 8)
    anchor = np.array([[2.0], [-1.0], [0.0]])

    def build(rest):
        b = ModelBuilder()
        idx = b.add_nodes(x, F)
        a = b.add_nodes(anchor, np.eye(3)[:, :, None])
        sec = BeamSection(1e8, 4e7, 4e7, 3e3, 4e3, 5e3, mass_per_length=3.0)
        b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]), sec, x, F))
        b.add_group(Cable.cut(np.array([[idx[-1]], [a[0]]]), 1e6, [rest]))
        b.hold(idx[0], "all")
        b.hold(a, "all")
        return b.build().planar(), np.hstack([x, anchor]), np.concatenate([F, np.eye(3)[:, :, None]], axis=2)

    bare_b = ModelBuilder()
    idx = bare_b.add_nodes(x, F)
    bare_b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]),
                                         BeamSection(1e8, 4e7, 4e7, 3e3, 4e3, 5e3, mass_per_length=3.0), x, F))
    bare_b.hold(idx[0], "all")
    bare = bare_b.build().planar()
    f_bare = modal_analysis(bare, x, F, n_modes=2).frequency
    ms, xs, Fs = build(1.2)                       # longer than the 1 m gap: slack
    r = modal_analysis(ms, xs, Fs, n_modes=2)
    assert r.slack_cables == 1
    np.testing.assert_allclose(r.frequency, f_bare, rtol=1e-10)
    mt, xt, Ft = build(1.0)                       # exactly the gap: counts as slack (zero force)
    mt2, _, _ = build(0.999)                      # taut
    assert modal_analysis(mt2, xt, Ft, n_modes=1).frequency[0] > 1.5 * f_bare[0]


def test_no_mass_and_too_many_modes_name_the_key():
    m, x, F = rod_model(mu=0.0)
    with pytest.raises(DesignError) as e:
        modal_analysis(m, x, F)
    assert e.value.key == "dynamics.mass"
    m, x, F = rod_model(n=2)
    with pytest.raises(DesignError) as e:
        modal_analysis(m, x, F, n_modes=50)
    assert e.value.key == "dynamics.modes"
    with pytest.raises(DesignError) as e:
        mass_matrix(m, x, F, lumping="diagonal")
    assert e.value.key == "dynamics.mass"


def test_modal_mass_of_a_unit_peak_shape():
    """Simply supported uniform beam, mode 1 scaled to a unit peak: m* = μ L / 2 (∫ sin² = L/2)."""
    x, F = straight_rod((0, 0, 0), (6.0, 0, 0), 60)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]),
                                    BeamSection(1e10, 4e9, 4e9, 3e5, 4e5, 5e5, mass_per_length=50.0), x, F))
    b.hold(idx[0], ["ux", "uy"])
    b.hold(idx[-1], ["uy"])
    m = b.build().planar()
    r = modal_analysis(m, x, F, n_modes=1, lumping="lumped")
    assert r.modal_mass(1)[0] == pytest.approx(50.0 * 6.0 / 2, rel=2e-3)


def test_labels_and_frequencies_of_a_3d_beam():
    """One simply supported 3D beam: vertical bending (EI2, in the x-y plane), lateral bending (EI3) and free
    torsion (GJ, ends held in twist) have closed forms f_b = π/(2L²) √(EI/μ), f_t = 1/(2L) √(GJ/(μ r_p²)),
    r_p² = (EI2 + EI3)/EA, and must be labelled vertical, lateral and torsional."""
    L, n, mu, EA = 6.0, 48, 10.0, 1e9
    EI2, EI3, GJ = 2e4, 5e4, 0.6
    x, F = straight_rod((0, 0, 0), (L, 0, 0), n)
    b = ModelBuilder()
    idx = b.add_nodes(x, F)
    b.add_group(BeamGEM.stress_free(np.vstack([idx[:-1], idx[1:]]),
                                    BeamSection(EA, 4e8, 4e8, GJ=GJ, EI2=EI2, EI3=EI3, mass_per_length=mu), x, F))
    b.hold(idx[0], ["ux", "uy", "uz", "wx"])
    b.hold(idx[-1], ["uy", "uz", "wx"])
    r = modal_analysis(b.build(), x, F, n_modes=3, axes=(0, 1))
    fb = lambda EI: np.pi / (2 * L**2) * np.sqrt(EI / mu)           # noqa: E731
    ft = 1 / (2 * L) * np.sqrt(GJ / (mu * (EI2 + EI3) / EA))
    expected = sorted([(fb(EI2), "vertical"), (fb(EI3), "lateral"), (ft, "torsional")])
    assert r.labels == [lab for _, lab in expected]
    np.testing.assert_allclose(r.frequency, [f for f, _ in expected], rtol=2e-3)


def test_antiphase_girders_are_torsional():
    """Two parallel girders 1.2 m apart joined by stiff cross beams: the in-phase bending mode is vertical,
    the antiphase one (the deck twisting about the span axis: here the 5th mode) torsional."""
    L, n = 6.0, 12
    xs, Fs = [], []
    for z in (-0.6, 0.6):
        x, F = straight_rod((0, 0, z), (L, 0, z), n)
        xs.append(x)
        Fs.append(F)
    x, F = np.hstack(xs), np.concatenate(Fs, axis=2)
    left, right = np.arange(n + 1), np.arange(n + 1) + n + 1
    b = ModelBuilder()
    b.add_nodes(x, F)
    girder = BeamSection(1e9, 4e8, 4e8, GJ=5e2, EI2=2e4, EI3=2e4, mass_per_length=10.0)
    for side in (left, right):
        b.add_group(BeamGEM.stress_free(np.vstack([side[:-1], side[1:]]), girder, x, F, name=f"g{side[0]}"))
    cross = BeamSection(1e10, 4e9, 4e9, GJ=1e6, EI2=1e6, EI3=1e6)
    b.add_group(BeamGEM.stress_free(np.vstack([left, right]), cross, x, F, name="cross"))
    for k in (left[0], right[0]):
        b.hold(int(k), ["ux", "uy", "uz"])
    for k in (left[-1], right[-1]):
        b.hold(int(k), ["uy", "uz"])
    r = modal_analysis(b.build(), x, F, n_modes=5, axes=(0, 1))
    uy = r.shapes[1]
    j_t = r.labels.index("torsional")
    assert np.sign(uy[left[n // 2], j_t]) == -np.sign(uy[right[n // 2], j_t])      # antiphase
    j_v = r.labels.index("vertical")
    assert np.sign(uy[left[n // 2], j_v]) == np.sign(uy[right[n // 2], j_v])       # in phase
    assert r.shares["torsional"][j_t] > 0.9 and r.shares["torsional"][j_v] < 0.05
