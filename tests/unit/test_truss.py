"""Unit tests of the truss (strut) element: forces, analytic tangent, equilibrium."""

import numpy as np
import pytest

from bendact_cli.mechanics.solvers.newton import element_tangent_fd
from bendact_cli.mechanics.elements.truss import Truss

RNG = np.random.default_rng(7)
FD_TOL = 1e-6  # relative error of the analytic tangent against central differences


TRANSLATIONS = [0, 1, 2, 6, 7, 8]  # element DoFs of a translational (truss / cable) element


def _fd_tangent(group, xa, xb):
    """Central-difference tangent (the solver's own, on the translational DoFs only)."""
    eye = np.broadcast_to(np.eye(3)[:, :, None], (3, 3, xa.shape[1]))
    return element_tangent_fd(group, xa, xb, eye, eye, active=TRANSLATIONS)


def test_truss_force_and_balance():
    t = Truss(np.array([[0], [1]]), EA=1e6, rest_length=[1.0])
    xa, xb = np.zeros((3, 1)), np.array([[1.001], [0.0], [0.0]])
    assert t.axial_force(xa, xb)[0] == pytest.approx(1e3, rel=1e-9)
    f = t.end_forces(xa, xb)
    assert np.allclose(f[0:3] + f[6:9], 0.0) and np.allclose(f[3:6], 0) and np.allclose(f[9:12], 0)
    assert f[6, 0] == pytest.approx(1e3, rel=1e-9)  # internal force on j points along +e under tension


def test_truss_tangent_matches_finite_differences():
    n = 5
    xa = RNG.normal(size=(3, n))
    xb = xa + RNG.normal(size=(3, n))
    t = Truss(np.vstack([np.arange(n), np.arange(n) + n]), EA=RNG.uniform(1e3, 1e4, n),
              rest_length=RNG.uniform(0.5, 2.0, n))
    K = t.tangent(xa, xb)
    Kfd = _fd_tangent(t, xa, xb)
    assert np.max(np.abs(K - Kfd)) <= FD_TOL * np.max(np.abs(K))
    assert np.allclose(K, np.transpose(K, (1, 0, 2)))


def test_truss_from_positions_is_unstressed():
    x = RNG.normal(size=(3, 4))
    t = Truss.from_positions([[0, 1], [2, 3]], x, EA=5.0)
    assert np.allclose(t.axial_force(x[:, [0, 1]], x[:, [2, 3]]), 0.0)
    assert np.allclose(t.energy(x[:, [0, 1]], x[:, [2, 3]]), 0.0)
