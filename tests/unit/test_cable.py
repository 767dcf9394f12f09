"""Unit tests of the tension-only cable element: activation mode, lock, slack, tangent."""

import numpy as np
import pytest

from bendact_cli.errors import DesignError
from bendact_cli.mechanics.solvers.newton import element_tangent_fd
from bendact_cli.mechanics.elements.cable import Cable

RNG = np.random.default_rng(11)
FD_TOL = 1e-6  # relative error of the analytic tangent against central differences


TRANSLATIONS = [0, 1, 2, 6, 7, 8]  # element DoFs of a translational (truss / cable) element


def _fd_tangent(group, xa, xb):
    """Central-difference tangent (the solver's own, on the translational DoFs only)."""
    eye = np.broadcast_to(np.eye(3)[:, :, None], (3, 3, xa.shape[1]))
    return element_tangent_fd(group, xa, xb, eye, eye, active=TRANSLATIONS)


def _pair(n=4):
    xa = RNG.normal(size=(3, n))
    xb = xa + RNG.normal(size=(3, n))
    return xa, xb, np.vstack([np.arange(n), np.arange(n) + n])


def test_force_mode_is_constant_tension():
    xa, xb, nodes = _pair()
    c = Cable.activated(nodes, EA=1e6, force=[1.0, 2.0, 3.0, 4.0])
    assert np.allclose(c.axial_force(xa, xb), [1, 2, 3, 4])
    assert np.allclose(c.axial_force(xa, 2 * xb - xa), [1, 2, 3, 4])  # independent of length
    f = c.end_forces(xa, xb)
    assert np.allclose(f[0:3] + f[6:9], 0.0)


def test_lock_keeps_force_continuous():
    """L0 = L / (1 + T / EA): after locking the tension is still T at the same length."""
    xa, xb, nodes = _pair()
    T = np.array([10.0, 20.0, 30.0, 40.0])
    c = Cable.activated(nodes, EA=1e3, force=T)
    locked = c.lock(xa, xb)
    assert not np.any(locked.force_mode)
    assert np.allclose(locked.axial_force(xa, xb), T, rtol=1e-12)
    L = np.linalg.norm(xb - xa, axis=0)
    assert np.allclose(locked.rest_length, L / (1 + T / 1e3))


def test_slack_cable_carries_nothing():
    xa = np.zeros((3, 2))
    xb = np.array([[0.9, 1.1], [0, 0], [0, 0]])
    c = Cable.cut([[0, 1], [2, 3]], EA=1e4, rest_length=[1.0, 1.0])
    N = c.axial_force(xa, xb)
    assert N[0] == 0.0 and N[1] == pytest.approx(1e4 * 0.1, rel=1e-9)
    assert list(c.is_slack(xa, xb)) == [True, False]
    assert np.all(c.end_forces(xa, xb)[:, 0] == 0.0)


@pytest.mark.parametrize("mode", ["force", "taut"])
def test_cable_tangent_matches_finite_differences(mode):
    xa, xb, nodes = _pair()
    L = np.linalg.norm(xb - xa, axis=0)
    if mode == "force":
        c = Cable.activated(nodes, EA=1e3, force=RNG.uniform(1, 5, 4))
    else:
        c = Cable.cut(nodes, EA=1e3, rest_length=0.9 * L)
    K = c.tangent(xa, xb)
    Kfd = _fd_tangent(c, xa, xb)
    assert np.max(np.abs(K - Kfd)) <= FD_TOL * np.max(np.abs(K))


def test_force_sensitivity():
    xa, xb, nodes = _pair()
    T = RNG.uniform(1, 5, 4)
    c = Cable.activated(nodes, EA=1e3, force=T)
    assert np.allclose(c.force_sensitivity(xa, xb) * T, c.end_forces(xa, xb))


def test_cable_cannot_push():
    with pytest.raises(DesignError, match="cannot push"):
        Cable.activated([[0], [1]], EA=1.0, force=[-1.0])
