"""Compiled kinematics loops (mechanics/_kinematics_kernel.py, numba, optional extra ``fast``) against
the NumPy path of mechanics/rotations.py and model.py, and both against closed forms.

* closed forms (each test runs on both paths): exp against scipy's rotation-vector conversion and
  the Rodrigues formula written out, log against the angle and axis the rotation was built from,
  the quaternion against the half-angle formula, over random large rotations and near 0 and pi
  (and at pi exactly, where the log is determined up to sign);
* the compiled loops give bitwise the NumPy path's arrays (same operations in the same order; the
  C library's sqrt, sin and atan2 on both), for single items, one and two batch axes,
  non-contiguous inputs and empty batches, in batches that take each quaternion branch;
* the model methods that use them (curve_length, internal_forces, strain_energy) and the cached,
  read-only DoF masks.
"""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from bendact_cli.mechanics import _kinematics_kernel as _kk
from bendact_cli.mechanics import rotations as rot
from bendact_cli.mechanics.elements.beam_gem import BeamGEM
from bendact_cli.mechanics.model import BeamSection, ModelBuilder, arc_rod

numba = pytest.importorskip("numba")

#: |error| of a rotation matrix entry (entries <= 1): a few ulps
ULPS = 1e-15

ANGLE_FAMILIES = {
    "large": lambda rng, n: rng.uniform(0.0, np.pi, n),
    "tiny": lambda rng, n: 10.0 ** rng.uniform(-12, -3, n),
    "series switch 1e-4": lambda rng, n: 1e-4 * (1.0 + rng.uniform(-1e-6, 1e-6, n)),
    "near pi": lambda rng, n: np.pi - 10.0 ** rng.uniform(-12, -2, n),
}


@pytest.fixture(params=["compiled", "numpy"])
def path(request, monkeypatch):
    if request.param == "numpy":
        monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
        assert _kk.kernels() is None
    else:
        monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
        assert _kk.kernels() is not None, "numba imports but the kinematics loops did not build"
    return request.param


def rotation_vectors(rng, n, family):
    axis = rng.normal(size=(3, n))
    axis /= np.linalg.norm(axis, axis=0)
    angle = ANGLE_FAMILIES[family](rng, n)
    return axis, angle, axis * angle


def rodrigues(axis, angle):
    """R = cos t 1 + sin t a^ + (1 - cos t) a aᵀ, per column (written out independently)."""
    n = axis.shape[1]
    out = np.empty((3, 3, n))
    for k in range(n):
        a, t = axis[:, k], angle[k]
        A = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        out[:, :, k] = np.cos(t) * np.eye(3) + np.sin(t) * A + (1.0 - np.cos(t)) * np.outer(a, a)
    return out


@pytest.mark.parametrize("family", list(ANGLE_FAMILIES))
def test_exp_matches_closed_forms(path, family):
    rng = np.random.default_rng(11)
    axis, angle, v = rotation_vectors(rng, 300, family)
    R = rot.expm_so3(v)
    scipy_R = Rotation.from_rotvec(v.T).as_matrix().transpose(1, 2, 0)
    assert np.abs(R - scipy_R).max() <= 2 * ULPS
    assert np.abs(R - rodrigues(axis, angle)).max() <= 2 * ULPS


@pytest.mark.parametrize("family", list(ANGLE_FAMILIES))
def test_log_recovers_angle_and_axis(path, family):
    rng = np.random.default_rng(12)
    axis, angle, v = rotation_vectors(rng, 300, family)
    R = Rotation.from_rotvec(v.T).as_matrix().transpose(1, 2, 0)   # built independently of rot
    w = rot.logm_so3(R)
    theta, half = rot.log_and_half(R)
    for u in (w, theta):
        # the log of a matrix rounded to 1e-16 is determined to ~1e-16 absolute, except that near pi
        # the axis is ill-conditioned in the skew part: compare the rotations there
        if family == "near pi":
            assert np.abs(Rotation.from_rotvec(u.T).as_matrix().transpose(1, 2, 0) - R).max() <= 4 * ULPS
            assert np.allclose(np.linalg.norm(u, axis=0), angle, rtol=0, atol=1e-8)
        else:
            assert np.all(np.abs(u - v) <= 2e-16 + ULPS * angle)
    # half: exp(log(R)/2), against scipy at half the angle
    assert np.abs(half - Rotation.from_rotvec(0.5 * theta.T).as_matrix().transpose(1, 2, 0)).max() <= 4 * ULPS


def test_log_at_pi_exactly(path):
    """At pi the log is ±axis·pi: either sign, the exact angle, and exp(log R) = R."""
    axes = np.eye(3)
    axes = np.concatenate([axes, np.array([[1.0, 1.0, 0.0], [0.0, 1.0, -1.0], [1.0, 1.0, 1.0]]).T], axis=1)
    axes /= np.linalg.norm(axes, axis=0)
    R = rodrigues(axes, np.full(axes.shape[1], np.pi))
    w = rot.logm_so3(R)
    assert np.allclose(np.linalg.norm(w, axis=0), np.pi, rtol=0, atol=1e-15 * np.pi)
    assert np.allclose(np.abs(np.sum(w * axes, axis=0)), np.pi, rtol=0, atol=1e-14)
    assert np.abs(rot.expm_so3(w) - R).max() <= 4 * ULPS


@pytest.mark.parametrize("family", list(ANGLE_FAMILIES))
def test_quaternion_is_the_half_angle_formula(path, family):
    rng = np.random.default_rng(13)
    axis, angle, v = rotation_vectors(rng, 300, family)
    q = rot.quaternion_from_matrix(rodrigues(axis, angle))
    expected = np.vstack([np.cos(0.5 * angle), np.sin(0.5 * angle) * axis])
    assert np.abs(q - expected).max() <= 4 * ULPS


def test_rotate_frames_is_the_spin_update(path):
    rng = np.random.default_rng(14)
    _, _, v = rotation_vectors(rng, 200, "large")
    _, _, w = rotation_vectors(rng, 200, "large")
    F = rot.expm_so3(w)
    expected = np.einsum("ijn,jkn->ikn", rodrigues(*_split(v)), F)
    assert np.abs(rot.rotate_frames(v, F) - expected).max() <= 4 * ULPS


def _split(v):
    angle = np.linalg.norm(v, axis=0)
    return v / np.where(angle > 0, angle, 1.0), angle


# ----------------------------------------------------------------------------- compiled == NumPy
def _both(monkeypatch, fn):
    monkeypatch.delenv("BENDACT_NO_NUMBA", raising=False)
    assert _kk.kernels() is not None
    compiled = fn()
    monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    reference = fn()
    monkeypatch.delenv("BENDACT_NO_NUMBA")
    return compiled, reference


def _assert_identical(a, b, single=False):
    """Bitwise equal; for a batch of ONE rotation (``single``) within 1e-15: NumPy's einsum sums
    the squares of one quaternion by its contiguous dot-product loop, in another order than the
    row-by-row sum it uses for a batch (and the loops repeat)."""
    if isinstance(a, tuple):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _assert_identical(x, y, single)
        return
    assert a.shape == b.shape
    if single:
        assert np.abs(a - b).max(initial=0.0) <= ULPS * max(1.0, np.abs(b).max())
    else:
        assert np.array_equal(a, b), f"largest difference {np.abs(a - b).max():.3e}"


def _mixed_batch(rng, n):
    """Rotation vectors of every family, and matrices mixing traces > 0 and <= 0 (Shepperd's pivots)."""
    parts = [rotation_vectors(rng, n, f)[2] for f in ANGLE_FAMILIES]
    return np.concatenate(parts, axis=1)


@pytest.mark.parametrize("shape", [(), (1,), (37,), (6, 5), (0,)])
def test_compiled_loops_are_bitwise_the_numpy_path(monkeypatch, shape):
    rng = np.random.default_rng(15)
    m = int(np.prod(shape)) if shape else 1
    v = _mixed_batch(rng, max(m, 1))[:, rng.permutation(4 * max(m, 1))[:m]].reshape((3,) + shape)
    w = (0.3 * rng.normal(size=(3,) + shape))
    F = rot._expm_so3_numpy(w)
    R = rot._expm_so3_numpy(v)
    small = rot._expm_so3_numpy(0.5 * w)    # every trace > 0: the trace branch of log_and_half
    for fn in (lambda: rot.expm_so3(v), lambda: rot.rotate_frames(v, F), lambda: rot.logm_so3(R),
               lambda: rot.log_and_half(R), lambda: rot.log_and_half(small),
               lambda: rot.quaternion_from_matrix(R)):
        _assert_identical(*_both(monkeypatch, fn), single=m == 1)
    # rotate_frames is the product the Newton loop forms
    _assert_identical(rot.rotate_frames(v, F), np.einsum("ij...,jk...->ik...", rot.expm_so3(v), F))


def test_non_contiguous_and_integer_inputs(monkeypatch):
    rng = np.random.default_rng(16)
    D = _mixed_batch(rng, 10)                       # (3, 40)
    big = np.concatenate([D, D], axis=0)            # (6, 40); rows 3: are a strided view below
    F = rot._expm_so3_numpy(0.2 * D)
    Ft = np.ascontiguousarray(F.transpose(1, 0, 2)).transpose(1, 0, 2)   # F's values, Fortran-like strides
    R = rot._expm_so3_numpy(D)
    for fn in (lambda: rot.expm_so3(big[3:, ::2]), lambda: rot.rotate_frames(D[:, ::3], Ft[:, :, ::3]),
               lambda: rot.logm_so3(R[:, :, ::2]), lambda: rot.log_and_half(R[:, :, 1::2])):
        _assert_identical(*_both(monkeypatch, fn))
    for fn in (lambda: rot.expm_so3([0, 0, 1]), lambda: rot.expm_so3(np.array([[1], [2], [0]])),
               lambda: rot.logm_so3(R[:, :, 3]), lambda: rot.rotate_frames(D[:, 5], F[:, :, 7])):
        _assert_identical(*_both(monkeypatch, fn), single=True)


def test_switch_follows_the_environment(monkeypatch):
    monkeypatch.setenv("BENDACT_NO_NUMBA", "1")
    assert _kk.kernels() is None
    monkeypatch.setenv("BENDACT_NO_NUMBA", "0")
    assert _kk.kernels() is not None
    monkeypatch.delenv("BENDACT_NO_NUMBA")
    assert _kk.kernels() is not None


# ----------------------------------------------------------------------------- model methods
class Spring:
    """A translational two-node group without rotations (a second group kind in the model)."""

    name = "spring"
    uses_rotations = False

    def __init__(self, nodes, k=1.0e3):
        self.nodes = np.asarray(nodes, int).reshape(2, -1)
        self.k = k

    def end_forces(self, xa, xb, Ra, Rb):
        d = xb - xa
        f = np.zeros((12, d.shape[1]))
        f[0:3] = -self.k * d
        f[6:9] = self.k * d
        return f

    def nodal_stiffness(self):
        return np.full((12, self.nodes.shape[1]), self.k)

    def energy(self, xa, xb, Ra, Rb):
        d = xb - xa
        return 0.5 * self.k * np.sum(d * d, axis=0)


def two_group_model(n, rng):
    """Two rods (arcs of n elements, different radii) and springs between them, in a disturbed state."""
    section = BeamSection.from_properties(2.1e11, 8.1e10, 1e-3, 8e-4, 8e-4, 2e-7, 1e-7, 1e-7)
    b = ModelBuilder()
    ids, xs, Fs = [], [], []
    for radius in (10.0, 12.0):
        x, F = arc_rod((0, 0, 0), radius, 0.0, np.pi / 2, n)
        ids.append(b.add_nodes(x, F))
        xs.append(x)
        Fs.append(F)
    x, F = np.concatenate(xs, axis=1), np.concatenate(Fs, axis=2)
    for i in ids:
        b.add_group(BeamGEM.stress_free(np.array([i[:-1], i[1:]]), section, x, F))
    b.add_group(Spring(np.array([ids[0][1:], ids[1][1:]])))
    b.add_group(Spring(np.zeros((2, 0), int)))     # an empty group is skipped
    b.hold(ids[0][0], "all")
    b.hold(ids[1][0], "all")
    m = b.build()
    x = m.positions + 1e-2 * rng.normal(size=m.positions.shape)
    F = rot.rotate_frames(1e-2 * rng.normal(size=(3, m.n_nodes)), m.frames)
    return m, x, F


@pytest.mark.parametrize("n", [1, 10, 300])
def test_model_methods_against_direct_sums(monkeypatch, n):
    rng = np.random.default_rng(17 + n)
    m, x, F = two_group_model(n, rng)
    # curve length: the rods' chords only (the springs have no rotational stiffness)
    chords = sum(np.sum(np.linalg.norm(x[:, g.nodes[1]] - x[:, g.nodes[0]], axis=0))
                 for g in m.groups if g.uses_rotations)
    assert m.curve_length(x) == pytest.approx(chords, rel=1e-15)
    # internal forces: each group's end forces added at its nodes one element at a time
    total = np.zeros((6, m.n_nodes))
    fmax = mmax = 0.0
    for g in m.groups:
        if g.nodes.shape[1] == 0:
            continue
        f = g.end_forces(x[:, g.nodes[0]], x[:, g.nodes[1]], F[:, :, g.nodes[0]], F[:, :, g.nodes[1]])
        for e in range(g.nodes.shape[1]):
            total[:, g.nodes[0, e]] += f[0:6, e]
            total[:, g.nodes[1, e]] += f[6:12, e]
        fmax = max(fmax, np.abs(f[[0, 1, 2, 6, 7, 8]]).max())
        mmax = max(mmax, np.abs(f[[3, 4, 5, 9, 10, 11]]).max())
    got, (sf, sm) = m.internal_forces(x, F, return_scale=True)
    assert np.allclose(got, total, rtol=0, atol=1e-12 * np.abs(total).max())
    if _kk.kernels() is not None:   # (the compiled pass: the same bits as the element's own end forces)
        assert (sf, sm) == (fmax, mmax)
    else:   # (the NumPy group pass of a run with BENDACT_NO_NUMBA=1 may round the largest one by an ulp)
        assert (sf, sm) == pytest.approx((fmax, mmax), rel=4 * np.finfo(float).eps, abs=0.0)
    assert np.array_equal(m.internal_forces(x, F), got)
    energy = sum(float(np.sum(g.energy(x[:, g.nodes[0]], x[:, g.nodes[1]], F[:, :, g.nodes[0]],
                                       F[:, :, g.nodes[1]]))) for g in m.groups if g.nodes.shape[1])
    assert m.strain_energy(x, F) == pytest.approx(energy, rel=1e-14)
    # and the compiled path gives exactly the NumPy path's numbers
    for fn in (lambda: np.array(m.curve_length(x)), lambda: m.internal_forces(x, F),
               lambda: np.array(m.strain_energy(x, F))):
        _assert_identical(*_both(monkeypatch, fn), single=n == 1)


def test_dof_masks_are_cached_and_read_only():
    m, _, _ = two_group_model(4, np.random.default_rng(0))
    assert m.free_dofs() is m.free_dofs() and m.held_dofs() is m.held_dofs()
    assert np.array_equal(m.free_dofs(), ~m.held_dofs())
    assert np.array_equal(m.frame_held_nodes(), np.all(m.fixed[3:], axis=0))
    for mask in (m.free_dofs(), m.held_dofs(), m.frame_held_nodes()):
        with pytest.raises(ValueError):
            mask[...] = True
    # a stage copy has its own masks
    m2 = m.with_fixed(np.ones_like(m.fixed))
    assert not m2.free_dofs().any() and m.free_dofs().any()


def test_is_rotation_both_paths(path):
    """Rotations pass (batches, single, empty); scaled, reflected, non-orthogonal, non-finite fail,
    either side of the tolerance."""
    rng = np.random.default_rng(18)
    R = rot.expm_so3(_mixed_batch(rng, 10))
    assert rot.is_rotation(R) and rot.is_rotation(R[:, :, 3]) and rot.is_rotation(R[:, :, :0])
    assert rot.is_rotation(R.reshape(3, 3, 4, 10))
    assert rot.is_rotation(R * (1 + 2e-7), tol=1e-6) and not rot.is_rotation(R * (1 + 4e-6), tol=1e-6)
    shear = R.copy()
    shear[0, 1, 7] += 1e-5                           # one matrix not orthogonal
    assert not rot.is_rotation(shear, tol=1e-6) and rot.is_rotation(shear, tol=1e-4)
    assert not rot.is_rotation(R[:, ::-1])           # a reflection: orthogonal, det -1
    bad = R.copy()
    bad[2, 2, 5] = np.nan
    assert not rot.is_rotation(bad)
    bad[2, 2, 5] = np.inf
    assert not rot.is_rotation(bad)
    assert not rot.is_rotation(np.eye(4))


class Scripted(Spring):
    """End forces given as they are (to put NaN in chosen rows)."""

    def __init__(self, nodes, f):
        super().__init__(nodes)
        self.f = f

    def end_forces(self, xa, xb, Ra, Rb):
        return self.f.copy()


@pytest.mark.parametrize("row", [None, 1, 4, 7, 10])
def test_force_scale_with_non_finite_forces_is_the_numpy_paths(monkeypatch, row):
    """The peak end force / moment of ``internal_forces(return_scale=True)`` on both paths, also when
    one row triple holds a NaN (the residual measure then sees a non-finite scale or not, the same)."""
    rng = np.random.default_rng(19)
    f1, f2 = rng.normal(size=(12, 5)), 10.0 * rng.normal(size=(12, 3))
    if row is not None:
        f2[row, 1] = np.nan
    b = ModelBuilder()
    b.add_nodes(np.vstack([np.arange(6.0), np.zeros((2, 6))]))
    b.add_group(Scripted(np.array([np.arange(5), np.arange(1, 6)]), f1))
    b.add_group(Scripted(np.array([[0, 2, 4], [5, 3, 1]]), f2))
    m = b.build()
    (ta, sa), (tb, sb) = _both(monkeypatch, lambda: m.internal_forces(m.positions, m.frames, return_scale=True))
    assert np.array_equal(ta, tb, equal_nan=True)
    assert np.array_equal(np.array(sa), np.array(sb), equal_nan=True)
    if row is None:
        rows = lambda k: np.r_[k:k + 3, k + 6:k + 9]  # noqa: E731
        assert sa == (max(np.abs(f1[rows(0)]).max(), np.abs(f2[rows(0)]).max()),
                      max(np.abs(f1[rows(3)]).max(), np.abs(f2[rows(3)]).max()))
