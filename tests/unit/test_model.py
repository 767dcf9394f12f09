"""Unit tests of mechanics/model.py: builder, supports, automatic holds, stages, geometry helpers."""

import numpy as np
import pytest

from bendact_cli.errors import DesignError
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.model import (
    BeamSection, Model, ModelBuilder, arc_rod, planar_arc_through, rod_from_points, straight_rod,
)


class Spring:
    """A minimal translational element group (no rotations) for testing the model generically."""

    name = "spring"
    uses_rotations = False

    def __init__(self, nodes, k=1.0, L0=1.0):
        self.nodes = np.asarray(nodes, int).reshape(2, -1)
        self.k, self.L0 = k, L0

    def end_forces(self, xa, xb, Ra, Rb):
        d = xb - xa
        L = np.linalg.norm(d, axis=0)
        N = self.k * (L - self.L0)
        f = np.zeros((12, d.shape[1]))
        f[0:3] = -N * d / L
        f[6:9] = N * d / L
        return f

    def nodal_stiffness(self):
        s = np.zeros((12, self.nodes.shape[1]))
        s[[0, 1, 2, 6, 7, 8]] = self.k
        return s

    def energy(self, xa, xb, Ra, Rb):
        L = np.linalg.norm(xb - xa, axis=0)
        return 0.5 * self.k * (L - self.L0) ** 2


def two_spring_model():
    b = ModelBuilder()
    idx = b.add_nodes(np.array([[0.0, 1.0, 2.0], [0, 0, 0], [0, 0, 0]]))
    b.add_group(Spring([[0, 1], [1, 2]], k=10.0, L0=1.0))
    b.hold(idx[0], "translations")
    b.hold(idx[2], "translations", position=(2.5, 0, 0))
    b.add_load(idx[1], force=(1.0, 2.0, 0.0))
    return b.build()


def test_builder_assembles_supports_loads_and_auto_holds_rotations():
    m = two_spring_model()
    assert m.n_nodes == 3
    held = m.held_dofs()
    # rotations of spring-only nodes are held automatically
    assert held[3:].all()
    assert held[:3, 0].all() and held[:3, 2].all() and not held[:3, 1].any()
    assert np.allclose(m.nodal_loads[:, 1], [1, 2, 0, 0, 0, 0])
    xt = m.target_positions(m.positions)
    assert np.allclose(xt[:, 2], [2.5, 0, 0]) and np.allclose(xt[:, 0], 0)


def test_residual_and_reactions_balance():
    m = two_spring_model()
    x = m.target_positions(m.positions)
    x[:, 1] = [1.2, 0.1, 0.0]
    F = m.frames
    r = m.residual(x, F)
    R = m.reactions(x, F)
    # global equilibrium: loads + reactions... internal forces of each element sum to zero
    assert np.allclose(m.internal_forces(x, F).sum(axis=1), 0.0)
    assert np.allclose(r[:, [0, 2]], 0.0) and np.allclose(R[:, 1], 0.0)
    assert np.allclose(r.sum(axis=1) - R.sum(axis=1), m.nodal_loads.sum(axis=1))


def test_unconnected_node_is_rejected():
    b = ModelBuilder()
    b.add_nodes(np.zeros((3, 3)) + np.arange(3)[None, :])
    b.add_group(Spring([[0], [1]]))
    with pytest.raises(DesignError, match="node 2"):
        b.build()


def test_bad_frames_and_dofs_are_rejected():
    b = ModelBuilder()
    with pytest.raises(DesignError):
        b.hold(0, ["ux", "spin"])
    with pytest.raises(DesignError):
        b.hold(0, "rotations", frame=2 * np.eye(3))
    with pytest.raises(DesignError):
        b.hold(0, "translations", frame=np.eye(3))
    x = np.zeros((3, 2)); x[0, 1] = 1
    F = np.repeat(np.eye(3)[:, :, None], 2, axis=2)
    F[:, :, 1] = np.diag([1, 1, -1.0])
    b.add_nodes(x, F)
    b.add_group(Spring([[0], [1]]))
    with pytest.raises(DesignError, match="frame of node 1"):
        b.build()


def test_section_validation():
    s = BeamSection(EA=1.0, GA2=1.0, GA3=1.0, GJ=1.0, EI2=0.0, EI3=1.0)
    with pytest.raises(DesignError, match="EI2"):
        s.arrays(3)
    s = BeamSection.from_properties(E=1e10, G=4e9, A=1e-4, AQ2=0.8333e-4, AQ3=0.8333e-4, J=0.4621e-8,
                                    I2=0.0208e-8, I3=0.3333e-8)
    assert np.isclose(s.EI2, 2.08) and s.arrays(4)["GA3"].shape == (4,)


def test_stage_copies_and_planar_option():
    m = two_spring_model()
    m2 = m.with_prescribed(positions={2: (3.0, 0.0, 0.0)})
    assert np.allclose(m2.target_positions(m2.positions)[:, 2], [3, 0, 0])
    assert np.allclose(m.target_positions(m.positions)[:, 2], [2.5, 0, 0])
    p = m.planar()
    assert p.held_dofs()[[2, 3, 4]].all()
    m3 = m.with_loads(np.zeros((6, 3)))
    assert np.all(m3.nodal_loads == 0)


def test_geometry_helpers():
    x, F = straight_rod((0, 0, 0), (10, 0, 0), 10)
    assert x.shape == (3, 11) and rot.is_rotation(F)
    assert np.allclose(F[:, 0], [[1], [0], [0]]) and np.allclose(F[:, 1], [[0], [0], [1]])
    x, F = arc_rod((100, 0, 0), 100.0, np.pi, 0.75 * np.pi, 8)
    assert np.allclose(x[:, 0], 0, atol=1e-12)
    assert np.allclose(F[:, 0, 0], [0, 1, 0], atol=1e-12)  # tangent to y at the origin
    x, F = planar_arc_through((0, 0, 0), (10, 0, 0), np.radians(30), 10)
    assert np.isclose(x[1, 5], 10 * (1 - np.cos(np.radians(30))))
    assert np.allclose(np.degrees(np.arctan2(F[1, 0, [0, -1]], F[0, 0, [0, -1]])), [30, -30])
    # parallel transport on a helix keeps the frames orthonormal and a1 tangent
    s = np.linspace(0, 4 * np.pi, 60)
    pts = np.array([np.cos(s), np.sin(s), 0.2 * s])
    x, F = rod_from_points(pts)
    assert rot.is_rotation(F)
    d = np.gradient(pts, axis=1)
    assert np.all(np.einsum("in,in->n", F[:, 0, 1:-1], d[:, 1:-1] / np.linalg.norm(d[:, 1:-1], axis=0)) > 0.99)


def test_dataclasses_replace_gives_a_fresh_cache():
    from dataclasses import replace

    m = two_spring_model()
    assert not m.held_dofs()[:3, 1].any()
    fixed = m.fixed.copy()
    fixed[:3, 1] = True
    m2 = replace(m, fixed=fixed)
    assert m2.held_dofs()[:3, 1].all() and not m.held_dofs()[:3, 1].any()
